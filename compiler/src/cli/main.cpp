// The epc command line. Each subcommand lives in its own file; this one wires them.
#include <CLI/CLI.hpp>

#include <cstdio>
#include <exception>

#include "commands.hpp"
#include "epc/compiler/config_error.hpp"

int main(int argc, char** argv) {
  CLI::App app{"epc: compile and check Experience-driven Predictive Control databases"};
  app.require_subcommand(1);
  app.set_version_flag("--version", EPC_VERSION_STRING);
  epc::cli::register_simulate(app);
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
