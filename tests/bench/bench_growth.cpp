// Growth in flight timed per tick, as the report's tables 3.4 and 3.5 time it: a database
// grown from empty while it flies (Alg. 1, LearningController), each tick's query ("PE
// query"), the intermediate QP of a miss (eq. 2.37), the time until the miss's controller is
// in the database ("PE add": the worker's exact QP of eq. 2.30 and the new snapshot, measured
// as the hand-over the control thread waits for here, so that every run grows the same
// database), and the whole tick; against the plain MPC that solves its QP on every tick.
//
//   cached      the compact law of the stored M_a (the report's cached matrices)
//   non-cached  LawForm::kUncached: the E matrices formed at every check (the report's
//               regular EPC); both under the Alg. 1 order (last use) and, cached, the Markov one
//
// Flights (outer loop, 100 Hz, the default problem's weights; the plant is the MPC's own
// model at the control period and the noise seeded, so every flight is the same on every
// machine):
//   line    the aggressive back-and-forth of table 3.4: 4 m rest-to-rest quintic legs of
//           1.2 s (peak 16 m/s^2, past the 14.6 m/s^2 input bound), velocity unbounded
//           (datasets/problems/outer_loop_unbounded_velocity.yaml), 360 s
//   circle  table 3.5: 2 m at 2.5 m/s against the default problem's 1.65 m/s bound, 75 s
// Both from the reference's start at rest, the controller seeing a noisy estimate.
//
// Counters per run: n_*, mean_*_us, std_*_us, p99_*_us for query (every tick's query call),
// iqp (the miss ticks' query calls: the scan and the intermediate QP), add (the hand-over per
// miss) and total (query plus, on a miss, the hand-over); controllers at the end, tracking
// RMS and the largest |vx|, |vy| (table 3.3), the misses in each fifth of the flight (the QP
// callback frequency over time, figs. 3.7c and 3.8); the QP runs time the warm-started exact solve
// of every tick (h, gamma and the solve). Input feedforward on. One iteration is one flight.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "epc/compiler/config.hpp"
#include "epc/control/outer_loop_parameters.hpp"
#include "epc/db/builder.hpp"
#include "epc/db/learning.hpp"
#include "epc/dynamics/discretize.hpp"
#include "epc/dynamics/outer_loop.hpp"
#include "epc/mpc/condensed.hpp"
#include "epc/qp/dual_active_set.hpp"

namespace epc {
namespace {

using Clock = std::chrono::steady_clock;
constexpr double kTick = 0.01;
// The report's flights: 36 295 queries in table 3.4, 7 413 in table 3.5.
constexpr int kLineTicks = 36000;
constexpr int kCircleTicks = 7500;
// The estimate the controller sees: the plant's state plus seeded Gaussian noise (a vehicle's
// estimator; without it a periodic reference repeats the same few ticks after its first lap).
constexpr double kNoisePosition = 0.01, kNoiseVelocity = 0.02;

struct EstimateNoise {
  std::mt19937 rng{7};
  std::normal_distribution<double> normal{0.0, 1.0};
  Vec operator()(const Vec& x) {
    Vec e = x;
    for (int i = 0; i < 3; ++i) e(i) += kNoisePosition * normal(rng);
    for (int i = 3; i < 6; ++i) e(i) += kNoiseVelocity * normal(rng);
    return e;
  }
};

DatabaseData flight_data(const char* problem) {
  const compiler::VehicleConfig v =
      compiler::load_vehicle_config(EPC_SOURCE_DIR "/datasets/vehicles/hexarotor.yaml");
  return compiler::database_data(
      v, compiler::load_problem_config(std::string(EPC_SOURCE_DIR "/datasets/problems/") + problem +
                                       ".yaml"));
}

// The back-and-forth line: quintic rest-to-rest legs of `length` m in `leg` s along x.
TranslationalReference line_at(double t) {
  const double length = 4.0, leg = 1.2;
  const int k = static_cast<int>(std::floor(t / leg));
  const double s = t / leg - k, dir = (k % 2 == 0) ? 1.0 : -1.0;
  const double start = (k % 2 == 0) ? 0.0 : length;
  TranslationalReference r;
  const double s2 = s * s, s3 = s2 * s;
  r.p = Vec3(start + dir * length * s3 * (10 - 15 * s + 6 * s2), 0, 2);
  r.v = Vec3(dir * length / leg * 30 * s2 * (1 - 2 * s + s2), 0, 0);
  r.a = Vec3(dir * length / (leg * leg) * 60 * s * (1 - 3 * s + 2 * s2), 0, 0);
  return r;
}

TranslationalReference circle_at(double t) {
  const double radius = 2.0, speed = 2.5, w = speed / radius;
  TranslationalReference r;
  r.p = Vec3(radius * std::cos(w * t), radius * std::sin(w * t), 2);
  r.v = Vec3(-speed * std::sin(w * t), speed * std::cos(w * t), 0);
  r.a = Vec3(-speed * w * std::cos(w * t), -speed * w * std::sin(w * t), 0);
  return r;
}

struct Series {
  std::vector<double> us;
  void add(Clock::duration d) {
    us.push_back(std::chrono::duration<double, std::micro>(d).count());
  }
  void report(benchmark::State& state, const std::string& name) const {
    state.counters["n_" + name] = static_cast<double>(us.size());
    if (us.empty()) return;
    double mean = 0.0;
    for (double x : us) mean += x;
    mean /= static_cast<double>(us.size());
    double var = 0.0;
    for (double x : us) var += (x - mean) * (x - mean);
    std::vector<double> sorted = us;
    std::sort(sorted.begin(), sorted.end());
    const auto k = static_cast<std::size_t>(0.99 * static_cast<double>(sorted.size() - 1));
    state.counters["mean_" + name + "_us"] = mean;
    state.counters["std_" + name + "_us"] = std::sqrt(var / static_cast<double>(us.size()));
    state.counters["p99_" + name + "_us"] = sorted[k];
  }
};

// The MPC's own model at the control period: the plant every flight flies.
struct Plant {
  Mat A, B;
  explicit Plant(const VehicleParams& vehicle) {
    const OuterLoopModel model(vehicle);
    const DiscreteAffineModel d = discretize(model, Vec::Zero(6), model.hover_input(), kTick);
    A = d.A;
    B = d.B;
  }
  void step(Vec& x, const Vec& u) const { x = A * x + B * u; }
};

template <class Sample>
void grow_flight(benchmark::State& state, const char* problem, Sample sample, int ticks,
                 LawForm form, QueryOrder order) {
  const DatabaseData base = flight_data(problem);
  const DatabaseData empty = DatabaseBuilder(base).finish();  // tables of the block classes
  const Plant plant(base.vehicle);
  for (auto _ : state) {
    LearningOptions lo;
    lo.eviction = LearningOptions::Eviction::kLeastRecentlyUsed;
    lo.publish_interval = std::chrono::milliseconds(0);
    std::string err;
    auto learner = LearningController::create(empty, lo, &err);
    if (!learner) {
      state.SkipWithError(err.c_str());
      return;
    }
    QueryOptions qo;
    qo.order = order;
    qo.form = form;
    qo.candidate_budget = 0;  // a young database has no settled statistics (docs/growth.md)
    qo.cold_budget = 0;
    qo.miss = MissPolicy::kSoftFallback;  // Alg. 1 line 16: the intermediate control
    MpcParameters p = MpcParameters::nominal(base.problem);
    Vec x = Vec::Zero(6), u(3);
    x.head<3>() = sample(0.0).p;
    Series query, iqp, add, total;
    double err2 = 0.0;
    Vec3 vmax = Vec3::Zero();
    EstimateNoise noise;
    std::vector<int> misses_by_fifth(5, 0);  // the QP callbacks over time (figs. 3.7c, 3.8)
    for (int k = 0; k < ticks; ++k) {
      const double t = k * kTick;
      outer_loop_parameters(base.problem, noise(x), t, sample, true, p);
      const Clock::time_point t0 = Clock::now();
      const QueryResult r = learner->query(p, qo, u);
      const Clock::time_point t1 = Clock::now();
      query.add(t1 - t0);
      Clock::duration tick = t1 - t0;
      if (r.status != QueryStatus::kDatabase) {
        ++misses_by_fifth[static_cast<std::size_t>(5 * k / ticks)];
        iqp.add(t1 - t0);
        // The controller of this miss answers from the next tick on (--add-latency 0).
        learner->flush(std::chrono::milliseconds(10000));
        const Clock::time_point t2 = Clock::now();
        add.add(t2 - t1);
        tick += t2 - t1;
      }
      total.add(tick);
      plant.step(x, u);
      err2 += (x.head<3>() - sample(t + kTick).p).squaredNorm();
      vmax = vmax.cwiseMax(x.tail<3>().cwiseAbs());
    }
    query.report(state, "query");
    iqp.report(state, "iqp");
    add.report(state, "add");
    total.report(state, "total");
    long controllers = 0;
    for (const ControllerTableData& tb : learner->snapshot()->data().tables)
      controllers += static_cast<long>(tb.oriented());
    state.counters["controllers"] = static_cast<double>(controllers);
    for (std::size_t q = 0; q < misses_by_fifth.size(); ++q)
      state.counters["misses_fifth" + std::to_string(q + 1)] = misses_by_fifth[q];
    state.counters["tracking_rms_m"] = std::sqrt(err2 / ticks);
    state.counters["max_vx"] = vmax.x();
    state.counters["max_vy"] = vmax.y();
  }
}

// The plain MPC: the condensed QP warm-started from the previous tick's active set.
template <class Sample>
void qp_flight(benchmark::State& state, const char* problem, Sample sample, int ticks) {
  const DatabaseData base = flight_data(problem);
  const Plant plant(base.vehicle);
  const CondensedMpc mpc(base.problem);
  for (auto _ : state) {
    DualActiveSetQp solver(mpc.n(), mpc.m());
    if (!solver.setup(mpc.H(), mpc.Gamma())) {
      state.SkipWithError("the condensed QP is not convex");
      return;
    }
    MpcParameters p = MpcParameters::nominal(base.problem);
    Vec x = Vec::Zero(6), h(mpc.n()), gamma(mpc.m());
    x.head<3>() = sample(0.0).p;
    std::vector<int> warm;
    Series qp;
    double err2 = 0.0;
    Vec3 vmax = Vec3::Zero();
    EstimateNoise noise;
    for (int k = 0; k < ticks; ++k) {
      const double t = k * kTick;
      outer_loop_parameters(base.problem, noise(x), t, sample, true, p);
      const Clock::time_point t0 = Clock::now();
      mpc.linear_term(p, h);
      mpc.bounds(p, gamma);
      const QpStatus st =
          solver.solve(h, gamma, IndexSpan{warm.data(), static_cast<int>(warm.size())});
      const Clock::time_point t1 = Clock::now();
      qp.add(t1 - t0);
      if (st != QpStatus::kOptimal) {
        state.SkipWithError("the exact QP failed");
        return;
      }
      const IndexSpan a = solver.active_set();
      warm.assign(a.begin(), a.end());
      const Vec u = solver.solution().head(3);
      plant.step(x, u);
      err2 += (x.head<3>() - sample(t + kTick).p).squaredNorm();
      vmax = vmax.cwiseMax(x.tail<3>().cwiseAbs());
    }
    qp.report(state, "qp");
    state.counters["tracking_rms_m"] = std::sqrt(err2 / ticks);
    state.counters["max_vx"] = vmax.x();
    state.counters["max_vy"] = vmax.y();
  }
}

const char* const kLineProblem = "outer_loop_unbounded_velocity";
const char* const kCircleProblem = "outer_loop";

void BM_GrowthLine_Cached_LastUse(benchmark::State& s) {
  grow_flight(s, kLineProblem, line_at, kLineTicks, LawForm::kCompact, QueryOrder::kLastUse);
}
void BM_GrowthLine_NonCached_LastUse(benchmark::State& s) {
  grow_flight(s, kLineProblem, line_at, kLineTicks, LawForm::kUncached, QueryOrder::kLastUse);
}
void BM_GrowthLine_Cached_Markov(benchmark::State& s) {
  grow_flight(s, kLineProblem, line_at, kLineTicks, LawForm::kCompact, QueryOrder::kMarkov);
}
void BM_QpLine(benchmark::State& s) {
  qp_flight(s, kLineProblem, line_at, kLineTicks);
}
void BM_GrowthCircle_Cached_LastUse(benchmark::State& s) {
  grow_flight(s, kCircleProblem, circle_at, kCircleTicks, LawForm::kCompact, QueryOrder::kLastUse);
}
void BM_GrowthCircle_NonCached_LastUse(benchmark::State& s) {
  grow_flight(s, kCircleProblem, circle_at, kCircleTicks, LawForm::kUncached, QueryOrder::kLastUse);
}
void BM_GrowthCircle_Cached_Markov(benchmark::State& s) {
  grow_flight(s, kCircleProblem, circle_at, kCircleTicks, LawForm::kCompact, QueryOrder::kMarkov);
}
void BM_QpCircle(benchmark::State& s) {
  qp_flight(s, kCircleProblem, circle_at, kCircleTicks);
}

BENCHMARK(BM_GrowthLine_Cached_LastUse)->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK(BM_GrowthLine_NonCached_LastUse)->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK(BM_GrowthLine_Cached_Markov)->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK(BM_QpLine)->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK(BM_GrowthCircle_Cached_LastUse)->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK(BM_GrowthCircle_NonCached_LastUse)->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK(BM_GrowthCircle_Cached_Markov)->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK(BM_QpCircle)->Unit(benchmark::kMillisecond)->Iterations(1);

}  // namespace
}  // namespace epc

BENCHMARK_MAIN();
