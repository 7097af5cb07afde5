#pragma once
// The compiler's simulate entry point, what `epc simulate CONFIG.yaml` does: one closed-loop
// flight along a circle or a back-and-forth line (or any reference a front end provides),
// under the exact MPC (the project's QP solver every tick) or under a database (the runtime's
// query, as onboard), through the config's plant. With `grow` the database grows while it
// flies (report Alg. 1): it starts empty (or as `database`), misses fly the intermediate soft
// QP (eq. 2.37) while the worker solves the full QP (eq. 2.30) and adds the controller
// (replay_growing); `save_grown` writes the result as an artifact.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "epc/compiler/explore/evaluate.hpp"
#include "epc/compiler/explore/flight.hpp"
#include "epc/compiler/explore/replay.hpp"
#include "epc/compiler/trajectory.hpp"
#include "epc/db/database.hpp"

namespace epc::compiler {

struct SimulateOptions {
  std::string config;  ///< build config (vehicle, problem, simulator)
  /// The reference: "circle" (radius [m], speed [m/s]) or "line" (length [m], segment_time
  /// [s] per leg), flown for `duration` [s]; or `reference` when set, for its own duration,
  /// described as `reference_name`.
  std::string trajectory = "circle";
  double radius = 2.0, speed = 2.5, length = 4.0, segment_time = 1.2, duration = 20.0;
  std::shared_ptr<const Trajectory> reference;
  std::string reference_name;
  std::string plant;     ///< rigid_body | double_integrator; empty: the config's
  std::string database;  ///< fly under this artifact's first database; empty: the exact MPC
  /// Fly under this database instead of loading `database` (not with `grow`).
  std::shared_ptr<const Database> flown;
  std::uint64_t seed = 0;  ///< the estimate noise
  bool grow = false;
  long max_controllers = 0;  ///< grow: most entries per table (0: unbounded)
  double add_latency = 0.0;  ///< grow: flight time [s] from a miss until its controller answers
  /// grow: anticipation after each miss beyond Alg. 1 (set_anticipation, replay.hpp): prediction
  /// steps along the plan, solves per step, estimate errors and their standard deviations.
  int anticipate = 0, anticipate_substeps = 1, perturb = 0;
  std::vector<double> perturb_sigma;
  std::string save_grown;                     ///< grow: write the grown database here
  std::string order = "last-use";             ///< grow: last-use (Alg. 1), markov or scan
  double latency = 0.0, latency_scale = 0.0;  ///< the compute-latency model (replay.hpp)
};

enum class SimulateMode { kExact, kDatabase, kGrowth };

/// What a flight did. `exit_code` is the command line's: 0 flown, 1 an exact flight with QP
/// failures or a grown database that could not be written, 2 input that cannot be used;
/// `error` says why (the CLI prints it after "epc simulate: ") and `usage` marks a refused
/// option value rather than a file. `started` is set once the plant is made: `plant`,
/// `period` and the mode describe the flight from then on, also when it is refused later.
struct SimulateResult {
  int exit_code = 0;
  std::string error;
  bool usage = false;
  bool started = false;
  SimulateMode mode = SimulateMode::kExact;
  std::string plant;  ///< PlantFactory::describe()
  double period = 0;  ///< control period [s]
  /// kExact: the flight of the exact MPC and its distinct active sets (per block, mirrored
  /// folded).
  FlightExperience exact;
  long active_sets = 0;
  /// kDatabase and kGrowth: the flight's figures and tick log.
  EvaluationResult evaluation;
  std::vector<TrajectoryLog> logs;
  /// kGrowth: the worker's counters, the oriented controllers after the flight, the ticks of
  /// the flight's second half and how many of them the database answered, and whether the
  /// grown database was written to `save_grown`.
  LearningStatistics statistics;
  std::vector<long> controllers_after;
  long second_half_ticks = 0, second_half_hits = 0;
  bool saved = false;
};

/// Flies `options` (see the top of this header). Throws ConfigError for a config that does
/// not load; every other problem is in the result. Allocates.
SimulateResult simulate(const SimulateOptions& options);

}  // namespace epc::compiler
