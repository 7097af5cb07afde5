// The epc command line. Each subcommand lives in its own file; this one wires them.
#include <CLI/CLI.hpp>

#include <cstdio>
#include <exception>
#include <functional>
#include <utility>

#include "commands.hpp"
#include "epc/compiler/config_error.hpp"

namespace epc::cli {
namespace {
std::function<int()> g_run;
}
void set_command(std::function<int()> run) {
  g_run = std::move(run);
}
int run_selected(CLI::App& /*app*/) {
  return g_run ? g_run() : 2;
}
}  // namespace epc::cli

int main(int argc, char** argv) {
  CLI::App app{"epc: compile and check Experience-driven Predictive Control databases"};
  app.require_subcommand(1);
  app.set_version_flag("--version", EPC_VERSION_STRING);
  epc::cli::register_build(app);
  epc::cli::register_merge(app);
  epc::cli::register_report(app);
  epc::cli::register_simulate(app);
  epc::cli::register_validate(app);
  epc::cli::register_inspect(app);
  epc::cli::register_export(app);
  epc::cli::register_experiment(app);
  epc::cli::register_tune(app);
  epc::cli::register_wind_field(app);
  epc::cli::register_mission(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  try {
    return epc::cli::run_selected(app);
  } catch (const epc::compiler::ConfigError& e) {
    std::fprintf(stderr, "epc: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "epc: error: %s\n", e.what());
    return 1;
  }
}
