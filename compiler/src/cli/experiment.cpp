// `epc experiment FILE.yaml`: fly an experiment (references x controllers) in the simulator
// and print its tables; optionally write every flight's time series as CSV.
#include <cstdio>
#include <string>

#include "commands.hpp"
#include "epc/compiler/experiment/experiment.hpp"

namespace epc::cli {
namespace {

compiler::ExperimentOptions g_exp;

int run_experiment_command(const compiler::ExperimentOptions& o) {
  const compiler::ExperimentResult r = compiler::run_experiment(o);
  // A CSV file that cannot be written comes after the flights: their tables are printed.
  std::fputs(r.table.c_str(), stdout);
  if (r.exit_code != 0) std::fprintf(stderr, "epc experiment: %s\n", r.error.c_str());
  return r.exit_code;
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
