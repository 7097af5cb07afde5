#pragma once
#include <CLI/CLI.hpp>

namespace epc::cli {

/// `epc simulate CONFIG.yaml`: fly the exact outer-loop MPC along a reference.
void register_simulate(CLI::App& app);

/// Runs whichever registered subcommand was parsed; returns the process exit code.
int run_selected(CLI::App& app);

}  // namespace epc::cli
