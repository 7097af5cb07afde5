#pragma once
// Replay of an evaluation set under a frozen database (or one that grows in flight,
// replay_growing), logging every tick: what `epc report` summarizes and plots. Each trajectory
// is flown through a plant under the runtime's query; the log keeps per tick the query's status,
// candidates and latency, the controller of every block, the true state, the reference, the command
// and the constraint excess of the applied command and the state; with explain_misses, every tick
// the database did not answer is explained (miss_analysis.hpp).
#include <cstdint>
#include <string>
#include <vector>

#include "epc/compiler/explore/exploration.hpp"
#include "epc/compiler/explore/miss_analysis.hpp"
#include "epc/db/learning.hpp"
#include "epc/db/query.hpp"

namespace epc::compiler {

struct TrajectoryLog {
  std::string name;
  std::vector<double> t;        ///< s
  std::vector<int> status;      ///< QueryStatus as int
  std::vector<int> candidates;  ///< candidates checked
  /// Blocks that found no candidate within the budget (answered by the solve or the soft
  /// fallback, QueryResult::solves + blocks_soft), and of them the blocks whose solve found a
  /// stored controller (QueryResult::blocks_found_by_solve): the ticks a miss cost was paid on.
  std::vector<int> budget_misses, found_by_solve;
  std::vector<double> latency_us;            ///< wall time of the query call
  std::vector<std::vector<int>> controller;  ///< [block][tick], -1 = fallback
  std::vector<Vec3> position, reference, velocity, command;
  /// The command the plant held over the tick (ReplayOptions::latency): `command` of an earlier
  /// tick when compute time delays it, `command` itself without the latency model.
  std::vector<Vec3> applied;
  /// Control periods between the tick and the arrival of its command (0 without the model).
  std::vector<int> delay_ticks;
  std::vector<double> reference_acceleration;  ///< |a_ref| [m/s^2]
  /// Largest excess over the first-step constraint rows (the true state against the state
  /// rows, the applied command against the input rows), 0 when every row holds.
  std::vector<double> violation;
  /// The true velocity against its first-step bound and the reference acceleration against the
  /// input bound (MissAnalysis::velocity_use, acceleration_use): 1 on the bound; NaN where
  /// nothing bounds it.
  std::vector<double> velocity_ratio, acceleration_ratio;
  /// With ReplayOptions::explain_misses: one record per tick whose status is not kDatabase,
  /// in tick order. Empty otherwise.
  std::vector<MissRecord> misses;
  std::size_t ticks() const { return t.size(); }
};

/// The compute-latency model of a simulated flight (docs/growth.md, "Compute latency"): tick
/// k's command reaches the plant `fixed_s + scale * (measured wall time of tick k's query and
/// command)` after the tick, rounded to the nearest control period; until then the plant holds
/// the newest command that has arrived. The defaults (0, 0) turn it off: every command acts at
/// its own tick, as a computer far faster than the loop would. `scale` stands for a slower
/// flight computer (the report's TX2 against this machine); with scale > 0 the flight depends
/// on the timing of the run, with fixed_s alone it is deterministic.
struct LatencyModel {
  double fixed_s = 0.0;
  double scale = 0.0;
  bool enabled() const { return fixed_s > 0.0 || scale > 0.0; }
};

struct ReplayOptions {
  FlightOptions flight;
  LatencyModel latency;
  std::uint64_t seed = 0;
  QueryOptions query;
  int threads = 1;  ///< latency is measured per call: 1 keeps the timings undisturbed
  /// Explain every miss (TrajectoryLog::misses): the nearest stored controller of each block
  /// that missed, against query.tolerances. Offline work after the timed query call, so the
  /// latency figures are unaffected; it costs one pass over the block's table per miss.
  bool explain_misses = false;
};

/// Flies every trajectory of `source` under `db`; logs in trajectory order. Allocates.
std::vector<TrajectoryLog> replay(const Database& db, const TrajectorySource& source,
                                  const PlantFactory& plants, const ReplayOptions& options);

/// Growth in flight (report Alg. 1): the database grows while the set is flown.
struct GrowthOptions {
  /// Most entries per table (LearningOptions::max_table_entries); 0 = unbounded.
  std::size_t max_controllers = 0;
  /// Which entries go beyond it: Alg. 1's least recently used by default.
  LearningOptions::Eviction eviction = LearningOptions::Eviction::kLeastRecentlyUsed;
  /// Flight time [s] from a miss until the worker's controller for it can answer: the worker
  /// (exact QP, eq. 2.30, and the new snapshot) is handed the flight's records and its result is
  /// adopted at the first tick at least this long after the miss; the ticks in between fly the
  /// query's miss answer (the intermediate soft QP of eq. 2.37 under MissPolicy::kSoftFallback).
  /// 0: from the tick after the miss.
  double add_latency = 0.0;
  /// Flight time [s] between hand-overs without a miss (visits and transitions, the order).
  double sync_period = 0.25;
  /// Anticipation after each miss (LearningOptions: anticipation_steps prediction steps along
  /// the plan in anticipation_substeps solves each, perturbations estimate errors of
  /// perturbation_sigma); all 0: Alg. 1 alone.
  int anticipation_steps = 0;
  int anticipation_substeps = 1;
  int perturbations = 0;
  Vec perturbation_sigma;
};

/// The anticipation of a command line (--anticipate STEPS, --anticipate-substeps M, --perturb K,
/// --perturb-sigma S[,S...]) into `g` for a problem of nx states: `sigma` holds one standard
/// deviation for every state, or nx of them. Empty if they are valid, otherwise what is wrong
/// (naming the option).
std::string set_anticipation(int steps, int substeps, int perturbations,
                             const std::vector<double>& sigma, int nx, GrowthOptions& g);

struct GrowthReplay {
  std::vector<TrajectoryLog> logs;  ///< in trajectory order; controller ids of each tick's snapshot
  DatabaseData grown;               ///< the database after the last flight (an artifact's content)
  LearningStatistics statistics;
  std::vector<long> controllers_after;  ///< oriented controllers stored after each flight
};

/// Flies the trajectories of `source` in order, one after another, under one database that
/// starts as `initial` (empty tables: growth from nothing; an artifact's: growth of it) and grows
/// from every miss (LearningController). Deterministic: the worker runs only at the hand-overs
/// (GrowthOptions::add_latency), between ticks. options.threads is ignored (one flight at a
/// time: each flies what the ones before it learned); explain_misses must be false. Throws
/// std::invalid_argument on bad options or an initial database that does not build. Allocates.
GrowthReplay replay_growing(DatabaseData initial, const TrajectorySource& source,
                            const PlantFactory& plants, const ReplayOptions& options,
                            const GrowthOptions& growth);

}  // namespace epc::compiler
