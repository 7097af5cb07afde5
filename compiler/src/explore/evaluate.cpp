#include "epc/compiler/explore/evaluate.hpp"

#include <algorithm>
#include <cmath>

#include "epc/compiler/closed_loop.hpp"
#include "epc/compiler/report/replay.hpp"
#include "epc/compiler/trajectory_family.hpp"

namespace epc::compiler {

double EvaluationResult::mean_candidates() const {
  if (candidates_per_hit.empty()) return 0.0;
  double s = 0;
  for (int c : candidates_per_hit) s += c;
  return s / static_cast<double>(candidates_per_hit.size());
}

double EvaluationResult::candidates_quantile(double q) const {
  std::vector<double> v(candidates_per_hit.begin(), candidates_per_hit.end());
  return quantile(std::move(v), q);
}

CoverageInterval coverage_interval(const EvaluationResult& r, int resamples, double level,
                                   std::uint64_t seed) {
  CoverageInterval out;
  out.trajectories = static_cast<int>(r.trajectories.size());
  out.resamples = resamples;
  out.level = level;
  if (r.trajectories.empty() || resamples < 1) return out;
  const int n = out.trajectories;
  SplitMix64 rng(seed);
  std::vector<double> scores;
  scores.reserve(static_cast<std::size_t>(resamples));
  for (int b = 0; b < resamples; ++b) {
    long hits = 0, queries = 0;
    for (int k = 0; k < n; ++k) {
      const TrajectoryEvaluation& t =
          r.trajectories[static_cast<std::size_t>(rng.uniform_int(0, n - 1))];
      hits += t.hits;
      queries += t.queries;
    }
    scores.push_back(queries ? static_cast<double>(hits) / static_cast<double>(queries) : 0.0);
  }
  out.low = quantile(scores, (1.0 - level) / 2.0);
  out.high = quantile(std::move(scores), (1.0 + level) / 2.0);
  return out;
}

EvaluationResult evaluate_database(const Database& db, const TrajectorySource& source,
                                   const PlantFactory& plants, const EvaluationOptions& options,
                                   std::vector<TrajectoryLog>* logs) {
  ReplayOptions ro;
  ro.flight = options.flight;
  ro.seed = options.seed;
  ro.query = options.query;
  ro.threads = options.threads;
  std::vector<TrajectoryLog> flown = replay(db, source, plants, ro);
  EvaluationResult out = evaluation_of(flown);
  if (logs) *logs = std::move(flown);
  return out;
}

EvaluationResult evaluation_of(const std::vector<TrajectoryLog>& logs) {
  EvaluationResult out;
  double sq = 0;
  for (const TrajectoryLog& log : logs) {
    TrajectoryEvaluation e;
    e.name = log.name;
    double traj_sq = 0;
    for (std::size_t k = 0; k < log.ticks(); ++k) {
      ++e.queries;
      switch (static_cast<QueryStatus>(log.status[k])) {
        case QueryStatus::kDatabase:
          ++e.hits;
          out.candidates_per_hit.push_back(log.candidates[k]);
          break;
        case QueryStatus::kFallback:
          ++e.fallbacks;
          break;
        case QueryStatus::kLastResort:
          ++e.last_resort;
          break;
        case QueryStatus::kRejectedInput:
          ++e.rejected;
          break;
      }
      traj_sq += (log.position[k] - log.reference[k]).squaredNorm();
      e.max_abs_velocity = e.max_abs_velocity.cwiseMax(log.velocity[k].cwiseAbs());
    }
    e.tracking_rms = std::sqrt(traj_sq / static_cast<double>(std::max<long>(1, e.queries)));
    out.queries += e.queries;
    out.hits += e.hits;
    out.fallbacks += e.fallbacks;
    out.last_resort += e.last_resort;
    out.rejected += e.rejected;
    sq += traj_sq;
    out.max_abs_velocity = out.max_abs_velocity.cwiseMax(e.max_abs_velocity);
    out.trajectories.push_back(std::move(e));
  }
  out.tracking_rms = std::sqrt(sq / static_cast<double>(std::max(1L, out.queries)));
  return out;
}

}  // namespace epc::compiler
