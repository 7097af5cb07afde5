// Foundation benchmarks on the fixed benchmark problem (datasets/problems/
// benchmark_double_integrator.yaml, N = 10 and 20) along the two fixed closed loops:
//   circle: radius 2 m at 2 m/s in z = 1, from (2, 0, 1) at rest, 2000 ticks of 0.02 s;
//   line:   7th-order rest-to-rest 0 -> 4 m in 1.2 s along x and back, repeated, from the
//           origin at z = 1, 2000 ticks.
// Every benchmark walks the recorded ticks in order and reports, besides Google
// Benchmark's mean, the per-call median, p99 and max in microseconds (counters).
#include <benchmark/benchmark.h>

#include <Eigen/Cholesky>

#include <chrono>
#include <map>
#include <memory>

#include "epc/compiler/closed_loop.hpp"
#include "epc/compiler/config.hpp"
#include "epc/control/affine_law.hpp"
#include "epc/qp/dual_active_set.hpp"

namespace {

using namespace epc;
using namespace epc::compiler;
using Clock = std::chrono::steady_clock;

struct Loop {
  MpcProblem problem;
  std::unique_ptr<CondensedMpc> mpc;
  std::unique_ptr<ParametricQp> qp;
  ClosedLoopResult run;
  std::vector<Vec> h, gamma;        // per tick
  std::vector<CompactLaw> compact;  // law of each tick's own optimal active set
  std::vector<EFormLaw> eform;
};

const Loop& loop(int N, bool circle) {
  static std::map<std::pair<int, bool>, std::unique_ptr<Loop>> cache;
  auto& slot = cache[{N, circle}];
  if (slot) return *slot;
  slot = std::make_unique<Loop>();
  Loop& l = *slot;
  const VehicleConfig v = load_vehicle_config(EPC_SOURCE_DIR "/datasets/vehicles/hexarotor.yaml");
  const ProblemConfig c =
      load_problem_config(EPC_SOURCE_DIR "/datasets/problems/benchmark_double_integrator.yaml");
  l.problem = build_problem(c, v.params, N);
  const int steps = 2000;
  Vec x0(6);
  std::unique_ptr<Trajectory> traj;
  if (circle) {
    traj = std::make_unique<CircleTrajectory>(2.0, 2.0, 1.0, steps * c.dt);
    x0 << 2, 0, 1, 0, 0, 0;
  } else {
    traj = std::make_unique<BackAndForthLine>(Vec3(0, 0, 1), Vec3(4, 0, 0), 1.2, steps * c.dt);
    x0 << 0, 0, 1, 0, 0, 0;
  }
  ClosedLoopOptions opt;
  opt.steps = steps;
  l.run = run_outer_loop_mpc(l.problem, *traj, x0, opt);
  l.mpc = std::make_unique<CondensedMpc>(l.problem);
  l.qp = std::make_unique<ParametricQp>(*l.mpc);
  const CondensedMpc& mpc = *l.mpc;
  for (const MpcParameters& th : l.run.parameters) {
    l.h.emplace_back(mpc.n());
    l.gamma.emplace_back(mpc.m());
    mpc.linear_term(th, l.h.back());
    mpc.bounds(th, l.gamma.back());
  }
  for (const auto& a : l.run.active_sets) {
    l.compact.emplace_back();
    l.compact.back().build(*l.qp, a);
    l.eform.emplace_back();
    l.eform.back().build(*l.qp, a);
  }
  return l;
}

void report(benchmark::State& state, std::vector<double>& us, double extra_per_call = 0) {
  if (us.empty()) return;
  state.counters["median_us"] = quantile(us, 0.5) + extra_per_call;
  state.counters["p99_us"] = quantile(us, 0.99) + extra_per_call;
  state.counters["max_us"] = quantile(us, 1.0) + extra_per_call;
}

// ---- QP solves -----------------------------------------------------------------------

void BM_QpSolve(benchmark::State& state) {
  const int N = static_cast<int>(state.range(0));
  const bool circle = state.range(1) == 0;
  const bool warm = state.range(2) == 1;
  const Loop& l = loop(N, circle);
  const CondensedMpc& mpc = *l.mpc;
  DualActiveSetQp solver(mpc.n(), mpc.m());
  solver.setup(mpc.H(), mpc.Gamma());
  std::vector<double> us;
  us.reserve(1 << 16);
  std::size_t i = 0;
  double iters = 0;
  for (auto _ : state) {
    const std::size_t prev = i == 0 ? l.h.size() - 1 : i - 1;
    const auto& ws = l.run.active_sets[prev];
    const IndexSpan span{ws.data(), static_cast<int>(ws.size())};
    const auto t0 = Clock::now();
    const QpStatus st = solver.solve(l.h[i], l.gamma[i], warm ? span : IndexSpan{});
    const auto t1 = Clock::now();
    benchmark::DoNotOptimize(st);
    if (us.size() < us.capacity())
      us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
    iters += solver.iterations();
    i = (i + 1) % l.h.size();
  }
  state.counters["iterations"] = benchmark::Counter(iters, benchmark::Counter::kAvgIterations);
  state.counters["n"] = mpc.n();
  state.counters["m"] = mpc.m();
  report(state, us);
}
// args: N, trajectory (0 circle, 1 line), warm (0 cold, 1 warm)
BENCHMARK(BM_QpSolve)
    ->ArgsProduct({{10, 20}, {0, 1}, {0, 1}})
    ->ArgNames({"N", "line", "warm"})
    ->MinTime(0.5);

// ---- One controller: per-query quantities, check, command -------------------------------

// The per-query part of the compact form: U_unc and s for the tick (shared by all
// candidates of one query).
void BM_CompactPerQuery(benchmark::State& state) {
  const Loop& l = loop(static_cast<int>(state.range(0)), state.range(1) == 0);
  LawWorkspace ws(*l.qp);
  std::size_t i = 0;
  for (auto _ : state) {
    l.qp->prepare(l.run.parameters[i], ws);
    benchmark::DoNotOptimize(ws.s.data());
    i = (i + 1) % l.h.size();
  }
}
BENCHMARK(BM_CompactPerQuery)->ArgsProduct({{10, 20}, {0, 1}})->ArgNames({"N", "line"});

// A one-candidate hit in the compact form: the per-query U_unc and s, then the check of
// the tick's own law (which passes) and its first input.
void BM_CompactCheckAndCommand(benchmark::State& state) {
  const Loop& l = loop(static_cast<int>(state.range(0)), state.range(1) == 0);
  LawWorkspace ws(*l.qp);
  const KktTolerances tol;
  Vec u0(3);
  std::size_t i = 0;
  long applied = 0;
  for (auto _ : state) {
    l.qp->prepare(l.run.parameters[i], ws);
    const LawCheck ck = l.compact[i].check(*l.qp, tol, ws);
    l.compact[i].first_input(*l.qp, ws, u0);
    benchmark::DoNotOptimize(u0.data());
    applied += ck.applies;
    i = (i + 1) % l.h.size();
  }
  state.counters["applied_fraction"] =
      benchmark::Counter(static_cast<double>(applied), benchmark::Counter::kAvgIterations);
}
BENCHMARK(BM_CompactCheckAndCommand)->ArgsProduct({{10, 20}, {0, 1}})->ArgNames({"N", "line"});

// A one-candidate hit in the E form (eq. 2.33/2.35 from the parameters: lambda, the full
// plan U, the primal rows), which also yields the command.
void BM_EFormCheckAndCommand(benchmark::State& state) {
  const Loop& l = loop(static_cast<int>(state.range(0)), state.range(1) == 0);
  LawWorkspace ws(*l.qp);
  const KktTolerances tol;
  std::size_t i = 0;
  long applied = 0;
  for (auto _ : state) {
    l.qp->layout().stack(l.run.parameters[i], ws.theta, ws.g);
    l.qp->gather(ws.theta, ws.g, ws);
    const LawCheck ck = l.eform[i].check(*l.qp, tol, ws);
    benchmark::DoNotOptimize(ws.U.data());
    applied += ck.applies;
    i = (i + 1) % l.h.size();
  }
  state.counters["applied_fraction"] =
      benchmark::Counter(static_cast<double>(applied), benchmark::Counter::kAvgIterations);
}
BENCHMARK(BM_EFormCheckAndCommand)->ArgsProduct({{10, 20}, {0, 1}})->ArgNames({"N", "line"});

// A one-candidate hit in the report's non-cached form: E1, E2 formed at the check.
void BM_UncachedCheckAndCommand(benchmark::State& state) {
  const Loop& l = loop(static_cast<int>(state.range(0)), state.range(1) == 0);
  LawWorkspace ws(*l.qp);
  const KktTolerances tol;
  std::size_t i = 0;
  long applied = 0;
  for (auto _ : state) {
    l.qp->layout().stack(l.run.parameters[i], ws.theta, ws.g);
    l.qp->gather(ws.theta, ws.g, ws);
    const auto& a = l.run.active_sets[i];
    const LawCheck ck =
        uncached_check(*l.qp, IndexSpan{a.data(), static_cast<int>(a.size())}, tol, ws);
    benchmark::DoNotOptimize(ws.U.data());
    applied += ck.applies;
    i = (i + 1) % l.h.size();
  }
  state.counters["applied_fraction"] =
      benchmark::Counter(static_cast<double>(applied), benchmark::Counter::kAvgIterations);
}
BENCHMARK(BM_UncachedCheckAndCommand)->ArgsProduct({{10, 20}, {0, 1}})->ArgNames({"N", "line"});

// ---- The floor: the unconstrained MPC law as one dense mat-vec ---------------------------

void BM_UnconstrainedLawMatVec(benchmark::State& state) {
  const Loop& l = loop(static_cast<int>(state.range(0)), true);
  const CondensedMpc& mpc = *l.mpc;
  // U = K theta with K = -H^-1 [h_r h_c h_u], dense over all of theta.
  const Index pr = mpc.h_r().cols(), pc = mpc.h_c().cols(), pu = mpc.h_u().cols();
  Mat Hth(mpc.n(), pr + pc + pu);
  Hth << mpc.h_r(), mpc.h_c(), mpc.h_u();
  const Mat K = -(mpc.H().llt().solve(Hth));
  std::vector<Vec> theta;
  for (const MpcParameters& th : l.run.parameters) {
    theta.emplace_back(pr + pc + pu);
    theta.back() << th.r, th.c, th.uref;
  }
  Vec U(mpc.n());
  std::size_t i = 0;
  for (auto _ : state) {
    U.noalias() = K * theta[i];
    benchmark::DoNotOptimize(U.data());
    i = (i + 1) % theta.size();
  }
  state.counters["rows"] = static_cast<double>(K.rows());
  state.counters["cols"] = static_cast<double>(K.cols());
}
BENCHMARK(BM_UnconstrainedLawMatVec)->Arg(10)->Arg(20)->ArgName("N");

}  // namespace

BENCHMARK_MAIN();
