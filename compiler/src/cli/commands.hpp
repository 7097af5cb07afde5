#pragma once
#include <CLI/CLI.hpp>
#include <functional>

namespace epc::cli {

/// `epc simulate CONFIG.yaml`: fly the exact outer-loop MPC along a reference.
void register_simulate(CLI::App& app);
/// `epc build CONFIG.yaml -o DB.h5`: explore and compile a database.
void register_build(CLI::App& app);
/// `epc merge A.h5 B.h5 ... -o OUT.h5`: merge databases of the same problem.
void register_merge(CLI::App& app);
/// `epc report DB.h5 --eval EVAL -o DIR`: replay an evaluation set, write a coverage report.
void register_report(CLI::App& app);
/// `epc validate DB.h5`: check an artifact (exit 0 valid, 1 invalid, 2 unusable).
void register_validate(CLI::App& app);
/// `epc inspect DB.h5`: show what an artifact holds.
void register_inspect(CLI::App& app);
/// `epc export DB.h5 -o DIR`: one database as dependency-free C99 (docs/export.md).
void register_export(CLI::App& app);

/// `epc experiment FILE.yaml`: fly references with several controllers, print the tables.
void register_experiment(CLI::App& app);
/// `epc tune CONFIG.yaml --kp KP --kd KD`: fit the MPC weights to PD gains (eq. 2.45).
void register_tune(CLI::App& app);
/// `epc wind-field --config FILE.yaml`: the row-of-fans wind field (section 4.3) as CSV.
void register_wind_field(CLI::App& app);

/// `epc mission MISSION.yaml -o DIR`: fly a whole mission with the onboard flight stack.
void register_mission(CLI::App& app);

/// Called by a subcommand's parse callback: the work to run once parsing succeeded.
void set_command(std::function<int()> run);

/// Runs whichever registered subcommand was parsed; returns the process exit code.
int run_selected(CLI::App& app);

}  // namespace epc::cli
