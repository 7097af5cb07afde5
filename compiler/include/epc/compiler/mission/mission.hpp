#pragma once
// `epc mission`: a whole mission of report chapter 5 (fig. 5.1) flown in the rigid-body
// simulator by the runtime's flight stack. The vehicle starts on the ground; a planner sends
// events to the runtime's MotionManager at the times the mission file gives (takeoff, holds,
// polynomial pieces, waypoints, steps, land, emergency, reset, and faults such as an estimate
// that stops arriving); the manager drives the trajectory manager and a runtime controller
// (EPC on a database, or the plain MPC of the build config's problem without one) every
// control tick, and the simulator flies its commands. What comes out is what the manager did:
// the modes entered and when, every event's answer, tracking per mode segment, the landings,
// and how each tick was answered (mission.json, docs/mission.md).
#include <cstdint>
#include <string>
#include <vector>

#include "epc/flight/motion_manager.hpp"
#include "epc/types.hpp"

namespace epc::compiler {

/// One entry of the mission's `events:` list.
struct MissionEvent {
  double at = 0.0;   ///< [s] when the planner sends it
  std::string kind;  ///< as written: takeoff, hold, trajectory, waypoints, step, land,
                     ///< emergency, reset, estimate_dropout
  /// "accepted", "refused" or "" (no expectation): a refusal the mission asks for on purpose.
  std::string expect;
  /// What is posted to the manager (one event, or one trajectory event per waypoint leg and
  /// dwell); empty for estimate_dropout.
  std::vector<flight::MotionEvent> posts;
  double dropout = 0.0;  ///< estimate_dropout: [s] how long no new estimate arrives
};

struct MissionSpec {
  std::string file;
  std::string title;
  std::string config_file;  ///< the build config: vehicle, problem, plant (rates, noise)
  double duration = 0.0;    ///< [s] flown
  std::uint64_t seed = 0;   ///< estimate noise
  Vec3 start = Vec3::Zero();
  double start_yaw = 0.0;
  flight::MotionConfig motion;
  Vec3 blind_acceleration = Vec3(0.0, 0.0, -0.5);  ///< the emergency's blind command
  std::vector<MissionEvent> events;
};

/// Reads and checks a mission file; a ConfigError names the file, line and key (missing or
/// ill-typed fields, unknown kinds, times out of order or past the duration, a start off the
/// ground, waypoints the limits cannot join).
MissionSpec load_mission(const std::string& path);

/// Which code drives the EPC ticks (the bitwise bar of docs/mission.md): the runtime's
/// flight::EpcController, or the compiler's replay path (TickParameters, the workspace query,
/// the plan hand-over and the command mapping, as compiler::replay flies a database).
enum class EpcDriver { kRuntime, kCompiler };

struct MissionOptions {
  std::string mission;   ///< MISSION.yaml
  std::string database;  ///< optional artifact: EPC on its outer_loop database, else the MPC
  std::string out_dir;   ///< -o DIR (mission.json)
  EpcDriver driver = EpcDriver::kRuntime;
  /// Also write mission_ticks.csv's figures (scripts/mission_figures.py, matplotlib): the
  /// modes over the 3-D path and the tracking error over time.
  bool figures = true;
};

struct MissionResult {
  int exit_code = 0;  ///< 0 flown and written, 1 flown but not written, 2 refused before flight
  std::string error;  ///< for exit_code != 0
  std::string json;   ///< mission.json's text
  std::string summary;
  bool figures = false;  ///< drawn (a missing script or matplotlib is a note, not a failure)
  std::string note;      ///< why the figures were not drawn
};

/// Loads, checks (all of it before any flight: exit 2 and nothing written), flies, writes
/// DIR/mission.json and DIR/mission_ticks.csv, then the figures.
MissionResult run_mission(const MissionOptions& options);

}  // namespace epc::compiler
