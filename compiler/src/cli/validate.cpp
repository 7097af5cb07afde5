// `epc validate DB.h5 [--config CONFIG.yaml] [--samples K] [--seed S] [--json]`: the CI gate
// (docs/validate.md). Exit 0 valid, 1 invalid (a check failed), 2 unusable (bad arguments,
// missing file, not an epc artifact, unreadable config). The checks live in the compiler
// library (epc/compiler/validate); this file parses and prints.
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <exception>
#include <string>

#include "commands.hpp"
#include "epc/compiler/json.hpp"
#include "epc/compiler/validate/artifact.hpp"
#include "options.hpp"

namespace epc::cli {
namespace {

struct ValidateCliOptions {
  std::string file;
  std::string config;
  int samples = 200;
  std::uint64_t seed = 0;
  bool json = false;
};
ValidateCliOptions g_validate;

const char* verdict_word(compiler::Verdict v) {
  switch (v) {
    case compiler::Verdict::kValid:
      return "valid";
    case compiler::Verdict::kInvalid:
      return "invalid";
    default:
      return "unusable";
  }
}

std::string describe(const compiler::Offender& o) {
  if (!o.present) return {};
  std::string s;
  if (!o.database.empty()) s += "database '" + o.database + "'";
  if (o.table >= 0) s += (s.empty() ? "" : " ") + std::string("table ") + std::to_string(o.table);
  if (o.entry >= 0) s += (s.empty() ? "" : " ") + std::string("entry ") + std::to_string(o.entry);
  if (std::isfinite(o.value) && std::isfinite(o.limit) && o.limit != 0) {
    char buf[64];
    std::snprintf(buf, sizeof buf, " value %.3g (limit %.3g)", o.value, o.limit);
    s += buf;
  }
  if (!o.detail.empty()) s += (s.empty() ? "" : ": ") + o.detail;
  return s;
}

void print_human(std::FILE* out, const compiler::ValidationReport& r) {
  std::fprintf(out, "epc validate: %s: %s", r.file.c_str(), verdict_word(r.verdict));
  if (!r.databases.empty()) std::fprintf(out, " (databases: %zu)", r.databases.size());
  std::fprintf(out, "\n");
  if (!r.error.empty()) std::fprintf(out, "  %s\n", r.error.c_str());
  std::string skipped;
  for (const compiler::CheckResult& c : r.checks) {
    if (c.skipped) {
      skipped += (skipped.empty() ? "" : ", ") + c.name;
      continue;
    }
    std::fprintf(out, "  %s %-20s %6ld checked %4ld failed", c.passed ? "PASS" : "FAIL",
                 c.name.c_str(), c.checked, c.failed);
    if (!c.message.empty()) std::fprintf(out, "  %s", c.message.c_str());
    std::fprintf(out, "\n");
    if (c.worst.present) std::fprintf(out, "       worst: %s\n", describe(c.worst).c_str());
  }
  // Unusable: nothing was judged, the error says why.
  if (!skipped.empty() && r.verdict != compiler::Verdict::kUnusable)
    std::fprintf(out, "  SKIP %s (not evaluated: the loader stopped at the first problem)\n",
                 skipped.c_str());
}

std::string to_json(const compiler::ValidationReport& r) {
  compiler::JsonWriter w;
  w.begin_object();
  w.key("file").value(r.file);
  w.key("valid").value(r.valid());
  w.key("verdict").value(verdict_word(r.verdict));
  w.key("exit_code").value(r.exit_code());
  if (!r.error.empty()) w.key("error").value(r.error);
  w.key("checks").begin_array();
  for (const compiler::CheckResult& c : r.checks) {
    w.begin_object();
    w.key("name").value(c.name);
    w.key("passed").value(c.passed);
    w.key("skipped").value(c.skipped);
    w.key("checked").value(c.checked);
    w.key("failed").value(c.failed);
    w.key("worst");
    if (c.worst.present) {
      const compiler::Offender& o = c.worst;
      w.begin_object();
      w.key("database").value(o.database);
      w.key("table").value(o.table);
      w.key("entry").value(o.entry);
      w.key("value").value(o.value);
      w.key("limit").value(o.limit);
      w.key("detail").value(o.detail);
      w.end_object();
    } else {
      w.null();
    }
    w.key("message").value(c.message);
    w.end_object();
  }
  w.end_array();
  w.key("databases").begin_array();
  for (const compiler::DatabaseSummary& d : r.databases) {
    w.begin_object();
    w.key("name").value(d.name);
    w.key("model").value(d.model);
    w.key("vehicle").value(d.vehicle);
    w.key("problem_hash").value(d.hash);
    w.key("tables").value(d.tables);
    w.key("entries").value(d.entries);
    w.key("oriented").value(d.oriented);
    w.end_object();
  }
  w.end_array();
  w.end_object();
  return w.str();
}

int run_validate(const ValidateCliOptions& o) {
  compiler::ValidateOptions options;
  options.samples = o.samples;
  options.seed = o.seed;
  compiler::ValidationReport report;
  bool config_ok = true;
  if (!o.config.empty()) {
    try {
      options.expected_databases = compiler::config_databases(o.config);
      options.expected_hash_source = o.config;
    } catch (const std::exception& e) {  // ConfigError, or a file the config names
      report.file = o.file;
      report.verdict = compiler::Verdict::kUnusable;
      report.error = std::string("--config: ") + e.what();
      config_ok = false;
    }
  }
  if (config_ok) report = compiler::validate_artifact(o.file, options);
  if (o.json) {
    std::printf("%s\n", to_json(report).c_str());
    print_human(stderr, report);
  } else {
    print_human(stdout, report);
  }
  return report.exit_code();
}

}  // namespace

void register_validate(CLI::App& app) {
  CLI::App* sub = app.add_subcommand(
      "validate",
      "Check an artifact: loader checks, recomputed matrices, Ipopt at every witness, "
      "Omega vs Phi, random queries vs the QP (exit 0 valid, 1 invalid, 2 unusable)");
  sub->add_option("artifact", g_validate.file, "Artifact to check")->required();
  sub->add_option("--config", g_validate.config,
                  "Build or project config whose problem hash every database must have");
  sub->add_option("--samples", g_validate.samples,
                  "Random parameters near the witnesses compared against a fresh QP solve")
      ->check(IntegerIn(0, 100000000));
  sub->add_option("--seed", g_validate.seed, "Seed of the random samples")->check(Uint64Decimal());
  sub->add_flag("--json", g_validate.json, "Write a JSON document to stdout (summary to stderr)");
  sub->callback([] { set_command([] { return run_validate(g_validate); }); });
}

}  // namespace epc::cli
