#include "epc/compiler/explore/evaluate.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <exception>
#include <thread>

#include "epc/compiler/closed_loop.hpp"

namespace epc::compiler {
namespace {

struct FlightRecord {
  TrajectoryEvaluation eval;
  std::vector<int> candidates;
  double sq_sum = 0.0;
};

FlightRecord fly_under_database(const Database& db, const Trajectory& traj, OuterPlant& plant,
                                const EvaluationOptions& o, std::uint64_t stream) {
  FlightRecord rec;
  QueryWorkspace ws(db);
  const MpcProblem& p = db.data().problem;
  MpcParameters th = MpcParameters::nominal(p);
  Vec x(6), truth(6), u(db.data().problem.nu);
  Vec3 p0, v0;
  initial_state(traj, o.flight, stream, p0, v0);
  plant.reset(p0, v0, traj.sample(0.0).yaw);
  const double period = plant.period();
  const long ticks = flight_ticks(traj, o.flight, period);
  for (long k = 0; k < ticks; ++k) {
    const double t = static_cast<double>(k) * period;
    plant.estimate(x);
    outer_loop_parameters(p, x, traj, t, th);
    const QueryResult r = ws.query(th, o.query, u);
    ++rec.eval.queries;
    switch (r.status) {
      case QueryStatus::kDatabase:
        ++rec.eval.hits;
        rec.candidates.push_back(r.candidates_checked);
        break;
      case QueryStatus::kFallback:
        ++rec.eval.fallbacks;
        break;
      case QueryStatus::kLastResort:
        ++rec.eval.last_resort;
        break;
      case QueryStatus::kRejectedInput:
        ++rec.eval.rejected;
        break;
    }
    const ReferenceSample ref = traj.sample(t);
    plant.truth(truth);
    rec.sq_sum += (truth.head<3>() - ref.p).squaredNorm();
    rec.eval.max_abs_velocity = rec.eval.max_abs_velocity.cwiseMax(truth.tail<3>().cwiseAbs());
    plant.apply(u.head<3>(), ref.yaw, ref.yaw_rate);
  }
  rec.eval.tracking_rms = std::sqrt(rec.sq_sum / static_cast<double>(std::max(1L, ticks)));
  return rec;
}

}  // namespace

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

EvaluationResult evaluate_database(const Database& db, const TrajectorySource& source,
                                   const PlantFactory& plants, const EvaluationOptions& options) {
  const int n = source.count;
  std::vector<FlightRecord> records(static_cast<std::size_t>(n));
  const int workers = std::max(1, std::min(options.threads, n));
  std::vector<std::exception_ptr> errors(static_cast<std::size_t>(workers));
  std::atomic<int> next{0};
  auto work = [&](int w) {
    try {
      for (int i; (i = next.fetch_add(1)) < n;) {
        const auto traj = source.make(i);
        const std::uint64_t stream = mix_stream(options.seed, static_cast<std::uint64_t>(i));
        const auto plant = plants.make(stream);
        records[static_cast<std::size_t>(i)] =
            fly_under_database(db, *traj, *plant, options, stream);
        records[static_cast<std::size_t>(i)].eval.name =
            source.describe ? source.describe(i) : std::to_string(i);
      }
    } catch (...) {
      errors[static_cast<std::size_t>(w)] = std::current_exception();
    }
  };
  if (workers == 1) {
    work(0);
  } else {
    std::vector<std::thread> pool;
    for (int w = 0; w < workers; ++w) pool.emplace_back(work, w);
    for (auto& t : pool) t.join();
  }
  for (const auto& e : errors)
    if (e) std::rethrow_exception(e);
  EvaluationResult out;
  double sq = 0;
  for (FlightRecord& r : records) {
    out.queries += r.eval.queries;
    out.hits += r.eval.hits;
    out.fallbacks += r.eval.fallbacks;
    out.last_resort += r.eval.last_resort;
    out.rejected += r.eval.rejected;
    sq += r.sq_sum;
    out.max_abs_velocity = out.max_abs_velocity.cwiseMax(r.eval.max_abs_velocity);
    out.candidates_per_hit.insert(out.candidates_per_hit.end(), r.candidates.begin(),
                                  r.candidates.end());
    out.trajectories.push_back(std::move(r.eval));
  }
  out.tracking_rms = std::sqrt(sq / static_cast<double>(std::max(1L, out.queries)));
  return out;
}

}  // namespace epc::compiler
