// compiler::run_experiment(ExperimentOptions): the whole of `epc experiment`, from the file and
// the --database overrides to the tables and the CSV files, for every front end.
#include <cctype>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <string>
#include <system_error>
#include <utility>

#include "epc/compiler/config_error.hpp"
#include "epc/compiler/experiment/experiment.hpp"
#include "epc/io/artifact.hpp"
#include "epc/io/output_file.hpp"

namespace epc::compiler {
namespace {

std::string slug(const std::string& s) {
  std::string out;
  for (char c : s) out += std::isalnum(static_cast<unsigned char>(c)) ? c : '_';
  return out;
}

// Empty or "<file>: why".
std::string write_csv(const std::string& dir, const FlightRecord& r) {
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

ExperimentResult experiment_refused(ExperimentResult r, int code, std::string error,
                                    bool usage = false) {
  r.exit_code = code;
  r.error = std::move(error);
  r.usage = usage;
  return r;
}

}  // namespace

DatabaseLoader artifact_loader() {
  return
      [](const std::string& path, const std::string& model, DatabaseData& out, std::string& error) {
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
}

ExperimentResult run_experiment(const ExperimentOptions& o) {
  ExperimentResult r;
  if (!o.csv_dir.empty()) {
    // The folder before the flights: created now (a regular file of its name refused).
    std::error_code ec;
    std::filesystem::create_directories(o.csv_dir, ec);
    const std::string bad = io::check_output_path(o.csv_dir, {o.file}, io::OutputKind::kFolder);
    if (ec || !bad.empty())
      return experiment_refused(std::move(r), 2,
                                "--csv: " + (!bad.empty() ? bad : o.csv_dir + ": " + ec.message()));
  }
  try {
    r.spec = load_experiment(o.file);
  } catch (const ConfigError& e) {
    return experiment_refused(std::move(r), 2, e.what());
  }
  for (const std::string& d : o.databases) {
    const auto eq = d.find('=');
    if (eq == std::string::npos || eq == 0 || eq + 1 == d.size())
      return experiment_refused(std::move(r), 2, "--database: expected ID=PATH, got '" + d + "'",
                                true);
    const std::string id = d.substr(0, eq);
    bool found = false;
    for (ControllerSpec& c : r.spec.controllers)
      if (c.id == id) {
        if (c.kind != "epc")
          return experiment_refused(
              std::move(r), 2,
              "--database " + d + ": controller '" + id + "' is kind " + c.kind + ", not epc",
              true);
        c.database = d.substr(eq + 1);
        found = true;
      }
    if (!found)
      return experiment_refused(std::move(r), 2,
                                "--database: " + id + " names no controller of " + o.file, true);
  }
  try {
    r.records = run_experiment(r.spec, artifact_loader());
  } catch (const std::exception& e) {
    return experiment_refused(std::move(r), 2, o.file + ": " + e.what());
  }
  r.table = format_experiment(r.spec, r.records);
  if (!o.csv_dir.empty())
    for (const FlightRecord& f : r.records)
      if (const std::string e = write_csv(o.csv_dir, f); !e.empty())
        return experiment_refused(std::move(r), 1, "--csv: " + e);
  return r;
}

}  // namespace epc::compiler
