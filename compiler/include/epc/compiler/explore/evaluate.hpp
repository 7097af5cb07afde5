#pragma once
// Closed-loop evaluation of a database: every trajectory of a set flown through a plant
// under the runtime's query (the command the vehicle would get: a stored controller's
// exact MPC command, or the fallback QP's), recording coverage (ticks answered from the
// database), fallback calls, candidates checked and tracking. Flights run in parallel,
// each with its own QueryWorkspace on the shared read-only Database, and are aggregated in
// trajectory order, so the figures do not depend on the thread count.
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "epc/compiler/explore/exploration.hpp"
#include "epc/compiler/explore/replay.hpp"
#include "epc/db/query.hpp"

namespace epc::compiler {

struct TrajectoryEvaluation {
  std::string name;
  long queries = 0, hits = 0, fallbacks = 0, last_resort = 0, rejected = 0;
  double tracking_rms = 0.0;  ///< m
  Vec3 max_abs_velocity = Vec3::Zero();
  double coverage() const {
    return queries ? static_cast<double>(hits) / static_cast<double>(queries) : 0.0;
  }
};

struct EvaluationResult {
  std::vector<TrajectoryEvaluation> trajectories;
  long queries = 0, hits = 0, fallbacks = 0, last_resort = 0, rejected = 0;
  /// Candidates checked on each hit (Markov order by default), over all trajectories.
  std::vector<int> candidates_per_hit;
  double tracking_rms = 0.0;
  Vec3 max_abs_velocity = Vec3::Zero();
  double coverage() const {
    return queries ? static_cast<double>(hits) / static_cast<double>(queries) : 0.0;
  }
  double mean_candidates() const;
  double candidates_quantile(double q) const;
};

struct EvaluationOptions {
  FlightOptions flight;
  std::uint64_t seed = 0;  ///< flight streams (start offsets, estimate noise)
  QueryOptions query;
  int threads = 1;
  LatencyModel latency;  ///< the compute-latency model (replay.hpp); off by default
};

/// A confidence interval of the tick-weighted coverage that treats trajectories, not ticks,
/// as the independent samples (the ticks of one flight are strongly correlated).
struct CoverageInterval {
  double low = 0.0, high = 0.0;  ///< coverage fractions (0..1)
  int trajectories = 0;          ///< flights resampled
  int resamples = 0;
  double level = 0.95;
};

/// Percentile bootstrap over `r.trajectories`: `resamples` draws of as many trajectories with
/// replacement (SplitMix64 from `seed`, so the interval is reproducible), each scored by
/// its pooled hits / queries; the interval is the (1 - level) / 2 and (1 + level) / 2
/// quantiles of those scores. With no trajectory (or no query) both ends are 0.
CoverageInterval coverage_interval(const EvaluationResult& r, int resamples = 2000,
                                   double level = 0.95, std::uint64_t seed = 0);

/// Flies every trajectory of `source` under `db`. Allocates (not on the query path). `logs`
/// (optional) receives the per-tick logs of the flights (replay.hpp), in trajectory order.
EvaluationResult evaluate_database(const Database& db, const TrajectorySource& source,
                                   const PlantFactory& plants, const EvaluationOptions& options,
                                   std::vector<TrajectoryLog>* logs = nullptr);

/// The figures of flights already flown (replay()).
EvaluationResult evaluation_of(const std::vector<TrajectoryLog>& logs);

/// What a set's figures need of one flight, instead of its tick log (what the ranks of a
/// cluster build send back): its evaluation figures, the sum of squared tracking errors, the
/// hits by candidates checked, and the ticks a refinement restarts from.
struct FlightSummary {
  TrajectoryEvaluation evaluation;
  double tracking_sq = 0.0;              ///< sum over ticks of |p - p_ref|^2 [m^2]
  std::vector<std::int64_t> candidates;  ///< [c]: hits that checked c candidates
  /// The flight's missed ticks restart_points() takes (the first, then each at least the
  /// spacing after the previous one): time [s], position and velocity.
  std::vector<double> miss_t;
  std::vector<Vec3> miss_p, miss_v;
};

/// `log` summarized; with `miss_spacing` >= 0 its missed ticks at that spacing [s] too.
FlightSummary summarize_flight(const TrajectoryLog& log, double miss_spacing = -1.0);
/// Appends the missed ticks of `log` at `spacing` [s] to into.miss_* (reads t, status,
/// position and velocity only).
void collect_misses(const TrajectoryLog& log, double spacing, FlightSummary& into);

/// The figures of summarized flights: those evaluation_of() gives for their logs, except
/// that candidates_per_hit holds each trajectory's hits in increasing candidate order (its
/// mean and quantiles are the same).
EvaluationResult evaluation_of(const std::vector<FlightSummary>& flights);

/// A set of references flown under a database: what replay() takes besides the database,
/// and the miss spacing of the summaries (negative: no missed ticks).
struct ReplaySet {
  TrajectorySource source;
  const PlantFactory* plants = nullptr;
  ReplayOptions options;
  double miss_spacing = -1.0;
};

/// The evaluation of `source` as evaluate_database() flies it.
ReplaySet evaluation_set(const TrajectorySource& source, const PlantFactory& plants,
                         const EvaluationOptions& options);

/// Flies trajectories first .. first + count - 1 of `set` under `db` on `threads` threads and
/// summarizes them: the flights replay() of the whole set flies for those trajectories (the
/// same streams), so slices flown anywhere give the whole set's figures. Allocates.
std::vector<FlightSummary> fly_summaries(const Database& db, const ReplaySet& set, int first,
                                         int count, int threads);

/// Flies a whole set under a database elsewhere (a cluster's ranks) and returns one summary
/// per trajectory in order; false when cancelled or when the flights did not complete.
using RemoteReplay = std::function<bool(const DatabaseData&, std::vector<FlightSummary>&)>;

}  // namespace epc::compiler
