#include "epc/compiler/explore/evaluate.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "epc/compiler/closed_loop.hpp"
#include "epc/compiler/explore/replay.hpp"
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
  ro.latency = options.latency;
  std::vector<TrajectoryLog> flown = replay(db, source, plants, ro);
  EvaluationResult out = evaluation_of(flown);
  if (logs) *logs = std::move(flown);
  return out;
}

namespace {

// Adds one flight's figures to `out` (sq: the set's squared tracking errors so far).
void add_flight(EvaluationResult& out, double& sq, const TrajectoryEvaluation& e,
                double tracking_sq) {
  out.queries += e.queries;
  out.hits += e.hits;
  out.fallbacks += e.fallbacks;
  out.last_resort += e.last_resort;
  out.rejected += e.rejected;
  sq += tracking_sq;
  out.max_abs_velocity = out.max_abs_velocity.cwiseMax(e.max_abs_velocity);
  out.trajectories.push_back(e);
}

void finish(EvaluationResult& out, double sq) {
  out.tracking_rms = std::sqrt(sq / static_cast<double>(std::max(1L, out.queries)));
}

}  // namespace

FlightSummary summarize_flight(const TrajectoryLog& log, double miss_spacing) {
  FlightSummary s;
  TrajectoryEvaluation& e = s.evaluation;
  e.name = log.name;
  double traj_sq = 0;
  for (std::size_t k = 0; k < log.ticks(); ++k) {
    ++e.queries;
    const auto status = static_cast<QueryStatus>(log.status[k]);
    switch (status) {
      case QueryStatus::kDatabase: {
        ++e.hits;
        const auto c = static_cast<std::size_t>(std::max(0, log.candidates[k]));
        if (s.candidates.size() <= c) s.candidates.resize(c + 1, 0);
        ++s.candidates[c];
        break;
      }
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
  s.tracking_sq = traj_sq;
  if (miss_spacing >= 0) collect_misses(log, miss_spacing, s);
  return s;
}

void collect_misses(const TrajectoryLog& log, double spacing, FlightSummary& into) {
  bool any = false;
  double last = 0;
  for (std::size_t k = 0; k < log.ticks(); ++k) {
    if (static_cast<QueryStatus>(log.status[k]) == QueryStatus::kDatabase) continue;
    if (any && log.t[k] < last + spacing) continue;
    any = true;
    last = log.t[k];
    into.miss_t.push_back(log.t[k]);
    into.miss_p.push_back(log.position[k]);
    into.miss_v.push_back(log.velocity[k]);
  }
}

EvaluationResult evaluation_of(const std::vector<TrajectoryLog>& logs) {
  EvaluationResult out;
  double sq = 0;
  for (const TrajectoryLog& log : logs) {
    const FlightSummary s = summarize_flight(log);
    add_flight(out, sq, s.evaluation, s.tracking_sq);
    for (std::size_t k = 0; k < log.ticks(); ++k)
      if (static_cast<QueryStatus>(log.status[k]) == QueryStatus::kDatabase)
        out.candidates_per_hit.push_back(log.candidates[k]);
  }
  finish(out, sq);
  return out;
}

EvaluationResult evaluation_of(const std::vector<FlightSummary>& flights) {
  EvaluationResult out;
  double sq = 0;
  for (const FlightSummary& s : flights) {
    add_flight(out, sq, s.evaluation, s.tracking_sq);
    for (std::size_t c = 0; c < s.candidates.size(); ++c)
      out.candidates_per_hit.insert(out.candidates_per_hit.end(),
                                    static_cast<std::size_t>(s.candidates[c]), static_cast<int>(c));
  }
  finish(out, sq);
  return out;
}

ReplaySet evaluation_set(const TrajectorySource& source, const PlantFactory& plants,
                         const EvaluationOptions& options) {
  ReplaySet set;
  set.source = source;
  set.plants = &plants;
  set.options.flight = options.flight;
  set.options.seed = options.seed;
  set.options.query = options.query;
  set.options.threads = options.threads;
  return set;
}

std::vector<FlightSummary> fly_summaries(const Database& db, const ReplaySet& set, int first,
                                         int count, int threads) {
  if (first < 0 || count < 0 || first > set.source.count - count)
    throw std::invalid_argument("fly_summaries: trajectories " + std::to_string(first) + ".." +
                                std::to_string(first + count - 1) + " of a set of " +
                                std::to_string(set.source.count));
  // The slice as a set of its own whose streams are the whole set's (stream_offset).
  TrajectorySource slice;
  slice.count = count;
  const TrajectorySource& all = set.source;
  slice.make = [&all, first](int k) { return all.make(first + k); };
  slice.describe = [&all, first](int k) {
    return all.describe ? all.describe(first + k) : std::to_string(first + k);
  };
  if (all.adjust)
    slice.adjust = [&all, first](int k, FlightOptions& fo) { all.adjust(first + k, fo); };
  ReplayOptions ro = set.options;
  ro.seed = stream_offset(set.options.seed, static_cast<std::uint64_t>(first));
  ro.threads = threads;
  const std::vector<TrajectoryLog> logs = replay(db, slice, *set.plants, ro);
  std::vector<FlightSummary> out;
  out.reserve(logs.size());
  for (const TrajectoryLog& log : logs) out.push_back(summarize_flight(log, set.miss_spacing));
  return out;
}

}  // namespace epc::compiler
