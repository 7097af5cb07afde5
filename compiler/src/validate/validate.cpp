// validate_databases: the loaded databases through every recomputation check, in the order
// docs/validate.md lists them.
#include "epc/compiler/validate/validate.hpp"

#include <cstdio>
#include <memory>
#include <string>
#include <utility>

#include "epc/compiler/config.hpp"
#include "epc/compiler/config_error.hpp"
#include "epc/compiler/explore/build_config.hpp"
#include "epc/db/problem_hash.hpp"
#include "validate/checks.hpp"

namespace epc::compiler {
namespace detail {

void Tally::add(bool ok, double score, Offender o) {
  ++result_.checked;
  if (!ok) {
    ++result_.failed;
    result_.passed = false;
  }
  // NaN scores rank as the worst: they mean the measurement itself broke.
  const double s = score == score ? score : std::numeric_limits<double>::infinity();
  const bool worse = (!ok && !worst_failed_) || (ok == !worst_failed_ && s > worst_score_) ||
                     !result_.worst.present;
  if (worse) {
    worst_failed_ = !ok;
    worst_score_ = s;
    o.present = true;
    result_.worst = std::move(o);
  }
}

Offender offender(const Database& db, int table, long entry, double value, double limit,
                  std::string detail) {
  Offender o;
  o.present = true;
  o.database = db.data().name;
  o.table = table;
  o.entry = entry;
  o.value = value;
  o.limit = limit;
  o.detail = std::move(detail);
  return o;
}

std::string fmt(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", v);
  return buf;
}

std::vector<int> entry_rows(const ControllerTableData& table, long e) {
  const auto ue = static_cast<std::size_t>(e);
  return std::vector<int>(table.active_rows.begin() + table.active_offsets[ue],
                          table.active_rows.begin() + table.active_offsets[ue + 1]);
}

}  // namespace detail

namespace {

using detail::Tally;

CheckResult loader_check(const char* name, long databases) {
  CheckResult c;
  c.name = name;
  c.checked = databases;
  c.message = "verified by the loader";
  return c;
}

void summarize(Tally& tally, const std::string& what) {
  CheckResult& r = tally.result();
  r.message = std::to_string(r.checked) + " " + what + ", " + std::to_string(r.failed) + " failed";
}

}  // namespace

ValidationReport validate_databases(const std::string& file,
                                    const std::vector<DatabaseData>& databases,
                                    const ValidateOptions& options) {
  using namespace check_name;
  ValidationReport report;
  report.file = file;
  const auto n = static_cast<long>(databases.size());
  for (const char* name : {kSchema, kDimensions, kChecksums, kFinite})
    report.checks.push_back(loader_check(name, n));

  Tally hash(kProblemHash), hessian(kHessian), cached(kCachedMatrices), independent(kIndependence),
      witness(kWitness), ordering(kOrdering), samples(kSamples), model(kModel);
  std::vector<char> expected_found(options.expected_databases.size(), 0);
  Tally dims(kDimensions);
  long hits = 0, fallbacks = 0;
  const ValidationTolerances& tol = options.tolerances;
  for (std::size_t k = 0; k < databases.size(); ++k) {
    const DatabaseData& data = databases[k];
    DatabaseSummary s;
    s.name = data.name;
    s.model = data.model;
    s.vehicle = data.vehicle_name;
    const std::uint64_t h = problem_hash(data);
    s.hash = hash_hex(h);
    s.tables = static_cast<int>(data.tables.size());
    for (const auto& t : data.tables) {
      s.entries += static_cast<long>(t.entries());
      s.oriented += static_cast<long>(t.oriented());
    }
    report.databases.push_back(s);

    std::string error;
    const std::unique_ptr<Database> db = Database::create(data, &error);
    if (!db) {  // the loader applies the same rules; only hand-made data gets here
      Offender o;
      o.present = true;
      o.database = data.name;
      o.detail = error;
      dims.fail(o);
      continue;
    }
    dims.add(true, 0, detail::offender(*db, -1, -1, 0, 0, "database builds"));
    if (!options.expected_databases.empty()) {
      std::string expected;
      bool ok = false;
      for (std::size_t e = 0; e < options.expected_databases.size(); ++e) {
        const ExpectedDatabase& x = options.expected_databases[e];
        expected += (expected.empty() ? "" : ", ") + x.what + " " + hash_hex(x.hash);
        if (x.hash == h) {
          ok = true;
          expected_found[e] = 1;
        }
      }
      hash.add(ok, 0,
               detail::offender(*db, -1, -1, 0, 0,
                                "database hash " + s.hash + ", " + options.expected_hash_source +
                                    " builds " + expected));
    } else if (options.expected_hash) {
      const bool ok = h == *options.expected_hash;
      hash.add(ok, 0,
               detail::offender(*db, -1, -1, 0, 0,
                                "database hash " + s.hash + ", " +
                                    (options.expected_hash_source.empty()
                                         ? std::string("expected ")
                                         : options.expected_hash_source + " gives ") +
                                    hash_hex(*options.expected_hash)));
    } else {
      hash.add(
          true, 0,
          detail::offender(*db, -1, -1, 0, 0,
                           "stored hash " + s.hash + " matches the content (no config given)"));
    }
    detail::check_hessian(*db, tol, hessian);
    detail::check_cached_matrices(*db, tol, cached);
    detail::check_independence(*db, tol, independent);
    detail::check_witnesses(*db, tol, witness);
    detail::check_ordering(*db, ordering);
    detail::check_samples(*db, options, options.seed + k, samples, hits, fallbacks);
    detail::check_model(*db, tol, model);
    detail::check_parameter_limits(*db, model);
  }
  // A database the config builds and the artifact lacks (the cascaded inner one, say).
  for (std::size_t e = 0; e < options.expected_databases.size(); ++e) {
    if (expected_found[e]) continue;
    const ExpectedDatabase& x = options.expected_databases[e];
    Offender o;
    o.present = true;
    o.detail = "missing database: " + options.expected_hash_source + " builds " + x.what +
               " (problem hash " + hash_hex(x.hash) + "); the artifact holds no database with it";
    hash.fail(o);
  }
  // The dimension check also covers the database build (normally implied by the load).
  if (!dims.result().passed) {
    report.checks[1] = dims.result();
    report.checks[1].message = "a database does not build: " + dims.result().worst.detail;
  }
  summarize(hash, options.expected_databases.empty()
                      ? "databases"
                      : "problem hashes (the databases, and those the config builds)");
  summarize(hessian, "Hessians (condensed and per block)");
  summarize(cached, "cached matrices");
  summarize(independent, "active sets");
  summarize(witness, "witnesses re-solved by Ipopt");
  summarize(ordering, "Omega lists and cold orders");
  summarize(samples, "database answers compared");
  samples.result().message += " (" + std::to_string(hits + fallbacks) + " samples, " +
                              std::to_string(fallbacks) + " not answered by the database)";
  summarize(model, "model, vehicle and parameter-limit checks");
  for (Tally* t : {&hash, &hessian, &cached, &independent, &witness, &ordering, &samples, &model})
    report.checks.push_back(t->result());
  bool valid = true;
  for (const CheckResult& c : report.checks) valid = valid && c.passed;
  report.verdict = valid ? Verdict::kValid : Verdict::kInvalid;
  return report;
}

std::vector<ExpectedDatabase> config_databases(const std::string& path) {
  // A build config names an exploration as well; try it first, then a project config.
  try {
    const BuildConfig cfg = load_build_config(path);
    std::vector<ExpectedDatabase> out{
        {"the " + cfg.project.problem.model + " database (problem " + cfg.project.problem_file +
             ")",
         problem_hash(database_data(cfg.project.vehicle, cfg.project.problem))}};
    if (cfg.has_inner)
      out.push_back({"the inner_loop database (inner_problem " + cfg.inner_problem_file + ")",
                     problem_hash(database_data(cfg.project.vehicle, cfg.inner_problem))});
    return out;
  } catch (const ConfigError& build_error) {
    try {
      const ProjectConfig cfg = load_project_config(path);
      return {{"the " + cfg.problem.model + " database (problem " + cfg.problem_file + ")",
               problem_hash(database_data(cfg.vehicle, cfg.problem))}};
    } catch (const ConfigError&) {
      throw build_error;
    }
  }
}

std::uint64_t config_problem_hash(const std::string& path) {
  return config_databases(path).front().hash;
}

}  // namespace epc::compiler
