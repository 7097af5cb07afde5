// `epc mission MISSION.yaml [--database DB.h5] -o DIR`: a whole mission (report chapter 5)
// flown by the runtime's motion manager in the rigid-body simulator; compiler::run_mission
// does the work (docs/mission.md), this file parses and prints.
#include <cstdio>
#include <string>

#include "commands.hpp"
#include "epc/compiler/mission/mission.hpp"

namespace epc::cli {
namespace {

compiler::MissionOptions g_mission;
std::string g_mission_driver = "runtime";
bool g_mission_no_figures = false;

int run_mission_command() {
  compiler::MissionOptions o = g_mission;
  o.driver = g_mission_driver == "compiler" ? compiler::EpcDriver::kCompiler
                                            : compiler::EpcDriver::kRuntime;
  o.figures = !g_mission_no_figures;
  const compiler::MissionResult r = compiler::run_mission(o);
  if (r.exit_code != 0) {
    std::fprintf(stderr, "epc mission: %s\n", r.error.c_str());
    return r.exit_code;
  }
  std::fputs(r.summary.c_str(), stdout);
  if (!r.note.empty()) std::fprintf(stderr, "epc mission: note: %s\n", r.note.c_str());
  return 0;
}

}  // namespace

void register_mission(CLI::App& app) {
  CLI::App* sub = app.add_subcommand(
      "mission", "Fly a mission (takeoff, planner events, landing) with the onboard flight stack");
  sub->add_option("mission", g_mission.mission, "Mission file (datasets/missions/*.yaml)")
      ->required()
      ->check(CLI::ExistingFile);
  sub->add_option("--database", g_mission.database,
                  "Artifact whose outer_loop database EPC flies (default: the plain MPC)")
      ->check(CLI::ExistingFile);
  sub->add_option("-o,--output", g_mission.out_dir, "Output folder (mission.json)")->required();
  sub->add_option("--epc-driver", g_mission_driver,
                  "Who drives the EPC ticks: runtime (flight::EpcController) or compiler (the "
                  "replay path); the same ticks either way")
      ->check(CLI::IsMember({"runtime", "compiler"}));
  sub->add_flag("--no-figures", g_mission_no_figures,
                "Write mission.json and mission_ticks.csv only");
  sub->callback([] { set_command(run_mission_command); });
}

}  // namespace epc::cli
