// `epc experiment FILE.yaml`: fly an experiment (references x controllers) in the simulator
// and print its tables; optionally write every flight's time series as CSV.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include "commands.hpp"
#include "epc/compiler/config_error.hpp"
#include "epc/compiler/experiment/experiment.hpp"
#include "epc/io/artifact.hpp"
#include "epc/io/output_file.hpp"

namespace epc::cli {
namespace {

struct ExperimentOptions {
  std::string file;
  std::vector<std::string> databases;  // ID=PATH
  std::string csv_dir;
};
ExperimentOptions g_exp;

std::string slug(const std::string& s) {
  std::string out;
  for (char c : s) out += std::isalnum(static_cast<unsigned char>(c)) ? c : '_';
  return out;
}

// Empty or "<file>: why".
std::string write_csv(const std::string& dir, const compiler::FlightRecord& r) {
  namespace fs = std::filesystem;
  const fs::path path = fs::path(dir) / (slug(r.controller) + "__" + slug(r.reference) + ".csv");
  std::string text = "t,x,y,z,x_ref,y_ref,z_ref,roll,pitch,yaw\n";
  char line[256];
  for (std::size_t k = 0; k < r.t.size(); ++k) {
    std::snprintf(line, sizeof line, "%.4f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f\n", r.t[k],
                  r.p[k](0), r.p[k](1), r.p[k](2), r.p_ref[k](0), r.p_ref[k](1), r.p_ref[k](2),
                  r.roll[k], r.pitch[k], r.yaw[k]);
    text += line;
  }
  if (std::string bad = io::check_output_path(path.string(), {}); !bad.empty()) return bad;
  return io::write_output_file(path.string(), text);
}

int run_experiment_command(const ExperimentOptions& o) {
  using namespace epc::compiler;
  if (!o.csv_dir.empty()) {
    // The folder before the flights: created now (a regular file of its name refused).
    std::error_code ec;
    std::filesystem::create_directories(o.csv_dir, ec);
    const std::string bad = io::check_output_path(o.csv_dir, {o.file}, io::OutputKind::kFolder);
    if (ec || !bad.empty()) {
      std::fprintf(stderr, "epc experiment: --csv: %s\n",
                   !bad.empty() ? bad.c_str() : (o.csv_dir + ": " + ec.message()).c_str());
      return 2;
    }
  }
  ExperimentSpec spec;
  try {
    spec = load_experiment(o.file);
  } catch (const ConfigError& e) {
    std::fprintf(stderr, "epc experiment: %s\n", e.what());
    return 2;
  }
  for (const std::string& d : o.databases) {
    const auto eq = d.find('=');
    if (eq == std::string::npos || eq == 0 || eq + 1 == d.size()) {
      std::fprintf(stderr, "epc experiment: --database: expected ID=PATH, got '%s'\n", d.c_str());
      return 2;
    }
    const std::string id = d.substr(0, eq);
    bool found = false;
    for (ControllerSpec& c : spec.controllers)
      if (c.id == id) {
        if (c.kind != "epc") {
          std::fprintf(stderr,
                       "epc experiment: --database %s: controller '%s' is kind %s, not epc\n",
                       d.c_str(), id.c_str(), c.kind.c_str());
          return 2;
        }
        c.database = d.substr(eq + 1);
        found = true;
      }
    if (!found) {
      std::fprintf(stderr, "epc experiment: --database: %s names no controller of %s\n", id.c_str(),
                   o.file.c_str());
      return 2;
    }
  }
  const DatabaseLoader load = [](const std::string& path, const std::string& model,
                                 DatabaseData& out, std::string& error) {
    io::LoadResult r = io::read_artifact(path);
    if (!r.ok) {
      error = r.error;
      return false;
    }
    for (DatabaseData& d : r.databases)
      if (d.model == model) {
        out = std::move(d);
        return true;
      }
    error = "no " + model + " database in the artifact";
    return false;
  };
  std::vector<FlightRecord> records;
  try {
    records = run_experiment(spec, load);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "epc experiment: %s: %s\n", o.file.c_str(), e.what());
    return 2;
  }
  std::fputs(format_experiment(spec, records).c_str(), stdout);
  if (!o.csv_dir.empty())
    for (const FlightRecord& r : records)
      if (const std::string e = write_csv(o.csv_dir, r); !e.empty()) {
        std::fprintf(stderr, "epc experiment: --csv: %s\n", e.c_str());
        return 1;
      }
  return 0;
}

}  // namespace

void register_experiment(CLI::App& app) {
  CLI::App* sub = app.add_subcommand(
      "experiment", "Fly an experiment's references with its controllers and print its tables");
  sub->add_option("file", g_exp.file, "Experiment file (datasets/experiments/*.yaml)")
      ->required()
      ->check(CLI::ExistingFile);
  sub->add_option("--database", g_exp.databases,
                  "ID=PATH: the artifact an epc controller queries (repeatable)");
  sub->add_option("--csv", g_exp.csv_dir, "Write each flight's time series to this folder");
  sub->callback([] { set_command([] { return run_experiment_command(g_exp); }); });
}

}  // namespace epc::cli
