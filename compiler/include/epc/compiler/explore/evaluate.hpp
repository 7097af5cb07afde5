#pragma once
// Closed-loop evaluation of a database: every trajectory of a set flown through a plant
// under the runtime's query (the command the vehicle would get: a stored controller's
// exact MPC command, or the fallback QP's), recording coverage (ticks answered from the
// database), fallback calls, candidates checked and tracking. Flights run in parallel,
// each with its own QueryWorkspace on the shared read-only Database, and are aggregated in
// trajectory order, so the figures do not depend on the thread count.
#include <cstdint>
#include <string>
#include <vector>

#include "epc/compiler/explore/exploration.hpp"
#include "epc/compiler/report/replay.hpp"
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

}  // namespace epc::compiler
