// Query benchmarks (report Alg. 1/4, section 3.3.3): per-tick latency of the database
// query for every strategy, against database size, and against a full QP solve and
// the unconstrained-law mat-vec on the same ticks. Every benchmark replays recorded
// closed-loop ticks in order (so the Markov state evolves as in flight) and reports
// per-call median, p99 and max (microseconds) and the candidates checked per query.
#include <benchmark/benchmark.h>

#include <Eigen/Cholesky>
#include <chrono>
#include <cstdio>
#include <map>
#include <memory>
#include <random>

#include "epc/compiler/closed_loop.hpp"
#include "epc/compiler/config.hpp"
#include "epc/db/builder.hpp"
#include "epc/db/query.hpp"
#include "epc/io/artifact.hpp"
#include "epc/qp/dual_active_set.hpp"

namespace {

using namespace epc;
using namespace epc::compiler;
using Clock = std::chrono::steady_clock;

DatabaseData base(const char* problem_file, int N) {
  const VehicleConfig v = load_vehicle_config(EPC_SOURCE_DIR "/datasets/vehicles/hexarotor.yaml");
  return database_data(v, load_problem_config(problem_file), N);
}

Vec at(double x, double y, double z) {
  Vec s = Vec::Zero(6);
  s << x, y, z, 0, 0, 0;
  return s;
}

ClosedLoopResult fly(const MpcProblem& p, const Trajectory& t, const Vec& x0, int steps,
                     double period) {
  ClosedLoopOptions o;
  o.steps = steps;
  o.control_period = period;
  return run_outer_loop_mpc(p, t, x0, o);
}

void observe_all(DatabaseBuilder& b, const ClosedLoopResult& r) {
  b.break_chain();
  for (std::size_t k = 0; k < r.parameters.size(); ++k)
    b.observe(r.parameters[k],
              IndexSpan{r.active_sets[k].data(), static_cast<int>(r.active_sets[k].size())});
}

struct Case {
  std::unique_ptr<Database> db;
  std::vector<MpcParameters> ticks;
  std::vector<std::vector<int>> active;  // exact active set of each tick (full QP)
};

void report(benchmark::State& state, std::vector<double>& us, double checks, long queries,
            long hits) {
  state.counters["median_us"] = quantile(us, 0.5);
  state.counters["p99_us"] = quantile(us, 0.99);
  state.counters["max_us"] = quantile(us, 1.0);
  state.counters["checks_per_query"] = queries ? checks / static_cast<double>(queries) : 0;
  state.counters["hit_rate"] =
      queries ? static_cast<double>(hits) / static_cast<double>(queries) : 0;
}

void run_queries(benchmark::State& state, const Case& c, const QueryOptions& q) {
  QueryWorkspace ws(*c.db);
  Vec u0(3);
  std::vector<double> us;
  us.reserve(1 << 18);
  double checks = 0;
  long queries = 0, hits = 0;
  std::size_t i = 0;
  for (auto _ : state) {
    const auto t0 = Clock::now();
    const QueryResult r = ws.query(c.ticks[i], q, u0);
    const auto t1 = Clock::now();
    benchmark::DoNotOptimize(u0.data());
    if (us.size() < us.capacity())
      us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
    checks += r.candidates_checked;
    hits += r.status == QueryStatus::kDatabase;
    ++queries;
    if (++i == c.ticks.size()) {
      i = 0;
      ws.reset();
    }
  }
  report(state, us, checks, queries, hits);
  state.counters["controllers"] = static_cast<double>(c.db->controllers());
}

// ---- 1. The default outer-loop database (3 blocks, 2 shared symmetric tables) ----------

const Case& default_case() {
  static Case c = [] {
    Case out;
    DatabaseBuilder b(base(EPC_SOURCE_DIR "/datasets/problems/outer_loop.yaml", 10));
    const MpcProblem p = b.finish().problem;
    // Training: circles and lines of several sizes; held out: others.
    for (double speed : {1.0, 2.0, 3.0})
      observe_all(b, fly(p, CircleTrajectory(2.0, speed, 1.0, 30), at(2, 0, 1), 1500, 0.01));
    for (double len : {2.0, 4.0})
      observe_all(b, fly(p, BackAndForthLine(Vec3(0, 0, 1), Vec3(len, 0, 0), 1.3, 30), at(0, 0, 1),
                         1500, 0.01));
    std::string err;
    DatabaseOptions opt;
    opt.eform_cache = true;
    out.db = Database::create(b.finish(), &err, opt);
    const ClosedLoopResult h1 =
        fly(p, CircleTrajectory(1.5, 2.5, 1.5, 30, 0.3, 0.2), at(1.8, 0.2, 1.5), 2000, 0.01);
    const ClosedLoopResult h2 =
        fly(p, BackAndForthLine(Vec3(0, 0, 1), Vec3(1, 3, 0.5), 1.6, 30), at(0, 0, 1), 2000, 0.01);
    for (const auto* r : {&h1, &h2}) {
      out.ticks.insert(out.ticks.end(), r->parameters.begin(), r->parameters.end());
      out.active.insert(out.active.end(), r->active_sets.begin(), r->active_sets.end());
    }
    return out;
  }();
  return c;
}

// args: order (0 Markov, 1 scan), form (0 compact, 1 E form, 2 uncached)
void BM_QueryDefault(benchmark::State& state) {
  QueryOptions q;
  q.order = static_cast<QueryOrder>(state.range(0));
  q.form = static_cast<LawForm>(state.range(1));
  run_queries(state, default_case(), q);
}
BENCHMARK(BM_QueryDefault)
    ->ArgsProduct({{0, 1}, {0, 1, 2}})
    ->ArgNames({"scan", "form"})
    ->MinTime(0.5);

// ---- 2. Scaling: one coupled block, 10 .. 10 000 controllers ---------------------------
// The controllers of a training flight, padded with the optimal sets of random ticks.
// The controllers of a training flight, padded with the optimal sets of random ticks.

const Case& scaling_case(int size, bool eform = false) {
  static std::map<std::pair<int, bool>, std::unique_ptr<Case>> cache;
  auto& slot = cache[{size, eform}];
  if (slot) return *slot;
  slot = std::make_unique<Case>();
  DatabaseData d = base(EPC_SOURCE_DIR "/datasets/problems/outer_loop.yaml", 10);
  // A row on vx + vy + vz that never binds couples all axes: one block, no symmetry, so
  // every full active set is its own controller (the coupled path of the runtime).
  Vec a = Vec::Zero(6);
  a(3) = a(4) = a(5) = 1.0;
  for (int k = 1; k <= d.problem.N; ++k) d.problem.add_state_row(k, a, 100.0);
  DatabaseBuilder b(d);
  const MpcProblem& p = d.problem;
  // Real experience first: the training flight, stopped once `size` controllers exist.
  const ClosedLoopResult train =
      fly(p, CircleTrajectory(2.0, 2.0, 1.0, 30), at(2, 0, 1), 3000, 0.01);
  for (std::size_t k = 0; k < train.parameters.size() && b.entries() < size; ++k)
    b.observe(train.parameters[k], IndexSpan{train.active_sets[k].data(),
                                             static_cast<int>(train.active_sets[k].size())});
  // Then the optimal sets of random ticks until the size is reached.
  const CondensedMpc mpc(p);
  DualActiveSetQp solver(mpc.n(), mpc.m());
  solver.setup(mpc.H(), mpc.Gamma());
  std::mt19937 rng(static_cast<unsigned>(size));
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Vec h(mpc.n()), gamma(mpc.m());
  b.break_chain();
  while (b.entries() < size) {
    MpcParameters th = MpcParameters::nominal(p);
    Vec x(6);
    x << 0, 0, 0, 1.6 * u(rng), 1.6 * u(rng), 3 * u(rng);
    th.c = (p.A - Mat::Identity(6, 6)) * x;
    p.deviation_state_bounds(x, th.gx);
    for (int k = 0; k < p.N; ++k) {
      th.r.segment(6 * k, 3) = Vec3(4 * u(rng), 4 * u(rng), 4 * u(rng)) * (k + 1) / p.N;
      th.r.segment(6 * k + 3, 3) = Vec3(3 * u(rng), 3 * u(rng), 3 * u(rng));
    }
    mpc.linear_term(th, h);
    mpc.bounds(th, gamma);
    if (solver.solve(h, gamma) != QpStatus::kOptimal) continue;
    // Stored without a visit: padding must not outrank real experience in the cold order.
    const IndexSpan set = solver.active_set();
    b.controller_for(0, std::vector<int>(set.begin(), set.end()), th);
  }
  const DatabaseData built = b.finish();
  std::string err;
  DatabaseOptions dopt;
  dopt.eform_cache = eform;
  slot->db = Database::create(built, &err, dopt);
  // Queries replay the training flight: the latency of a hit as the database grows around
  // it (at the smallest sizes part of the flight is not stored and goes to the fallback).
  slot->ticks = train.parameters;
  slot->active = train.active_sets;
  return *slot;
}

// args: size, order (0 Markov, 1 scan), cap (0 none), form (0 compact, 1 E, 2 uncached)
void BM_QueryScaling(benchmark::State& state) {
  const LawForm form = static_cast<LawForm>(state.range(3));
  const Case& c = scaling_case(static_cast<int>(state.range(0)), form == LawForm::kEForm);
  QueryOptions q;
  q.order = static_cast<QueryOrder>(state.range(1));
  q.max_candidates = static_cast<int>(state.range(2));
  q.form = form;
  run_queries(state, c, q);
  // Bytes per stored controller: rows (int32) and M (double), plus witness and counters.
  const ControllerTableData& tb = c.db->data().tables[0];
  const double bytes =
      static_cast<double>(tb.active_rows.size() * 4 + tb.matrices.size() * 8 +
                          tb.active_offsets.size() * 8 + tb.matrix_offsets.size() * 8);
  state.counters["law_bytes_per_controller"] =
      bytes / static_cast<double>(std::max<int64_t>(1, tb.entries()));
}
BENCHMARK(BM_QueryScaling)
    ->ArgsProduct({{10, 100, 1000, 10000}, {0, 1}, {0}, {0, 2}})
    ->ArgNames({"size", "scan", "cap", "form"})
    ->MinTime(0.3);
// The cached E form keeps O(n^2) doubles per controller: up to 1000 controllers.
BENCHMARK(BM_QueryScaling)
    ->ArgsProduct({{10, 100, 1000}, {0, 1}, {0}, {1}})
    ->ArgNames({"size", "scan", "cap", "form"})
    ->MinTime(0.3);
BENCHMARK(BM_QueryScaling)
    ->ArgsProduct({{1000, 10000}, {0}, {16}, {0}})
    ->ArgNames({"size", "scan", "cap", "form"})
    ->MinTime(0.3);

// Load time: read_artifact (header and dataset digests, every structural check) plus
// Database::create (condensing, block caches, fallback problem), per database size.
void BM_LoadArtifact(benchmark::State& state) {
  const Case& c = scaling_case(static_cast<int>(state.range(0)));
  const std::string path = "/tmp/epc_bench_load_" + std::to_string(state.range(0)) + ".h5";
  std::string err;
  if (!io::write_artifact(path, {c.db->data()}, &err)) {
    state.SkipWithError(err.c_str());
    return;
  }
  for (auto _ : state) {
    io::LoadResult r = io::read_artifact(path);
    if (!r.ok) {
      state.SkipWithError(r.error.c_str());
      break;
    }
    auto db = Database::create(std::move(r.databases[0]), &err);
    benchmark::DoNotOptimize(db.get());
  }
  std::remove(path.c_str());
  state.counters["controllers"] = static_cast<double>(c.db->controllers());
}
BENCHMARK(BM_LoadArtifact)
    ->Arg(10)
    ->Arg(100)
    ->Arg(1000)
    ->Arg(10000)
    ->ArgName("size")
    ->Unit(benchmark::kMillisecond);

// ---- 3. Against the QP solver and the floor, on the fixed benchmark problem ---------------

const Case& benchmark_case() {
  static Case c = [] {
    Case out;
    DatabaseBuilder b(
        base(EPC_SOURCE_DIR "/datasets/problems/benchmark_double_integrator.yaml", 10));
    const MpcProblem p = b.finish().problem;
    const ClosedLoopResult circle =
        fly(p, CircleTrajectory(2.0, 2.0, 1.0, 40), at(2, 0, 1), 2000, 0.02);
    const ClosedLoopResult line =
        fly(p, BackAndForthLine(Vec3(0, 0, 1), Vec3(4, 0, 0), 1.2, 40), at(0, 0, 1), 2000, 0.02);
    observe_all(b, circle);
    observe_all(b, line);
    std::string err;
    out.db = Database::create(b.finish(), &err);
    for (const auto* r : {&circle, &line}) {
      out.ticks.insert(out.ticks.end(), r->parameters.begin(), r->parameters.end());
      out.active.insert(out.active.end(), r->active_sets.begin(), r->active_sets.end());
    }
    return out;
  }();
  return c;
}

void BM_BenchmarkProblemQuery(benchmark::State& state) {
  run_queries(state, benchmark_case(), QueryOptions{});
}
BENCHMARK(BM_BenchmarkProblemQuery)->MinTime(0.5);
// A fixed count of queries, for instruction counting (valgrind --tool=callgrind
// --toggle-collect='epc::QueryWorkspace::query*'): deterministic, unlike wall time.
BENCHMARK(BM_BenchmarkProblemQuery)->Name("BM_BenchmarkProblemQuery20000")->Iterations(20000);

void BM_BenchmarkProblemQpWarm(benchmark::State& state) {
  const Case& c = benchmark_case();
  const CondensedMpc& mpc = c.db->mpc();
  DualActiveSetQp solver(mpc.n(), mpc.m());
  solver.setup(mpc.H(), mpc.Gamma());
  std::vector<Vec> hs, gs;
  for (const MpcParameters& th : c.ticks) {
    hs.emplace_back(mpc.n());
    gs.emplace_back(mpc.m());
    mpc.linear_term(th, hs.back());
    mpc.bounds(th, gs.back());
  }
  std::vector<double> us;
  us.reserve(1 << 18);
  std::size_t i = 0;
  for (auto _ : state) {
    const auto& w = c.active[i == 0 ? c.ticks.size() - 1 : i - 1];
    const auto t0 = Clock::now();
    solver.solve(hs[i], gs[i], IndexSpan{w.data(), static_cast<int>(w.size())});
    const auto t1 = Clock::now();
    benchmark::DoNotOptimize(solver.solution().data());
    if (us.size() < us.capacity())
      us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
    i = (i + 1) % c.ticks.size();
  }
  report(state, us, 0, 0, 0);
}
BENCHMARK(BM_BenchmarkProblemQpWarm)->MinTime(0.5);

void BM_BenchmarkProblemFloor(benchmark::State& state) {
  const Case& c = benchmark_case();
  const CondensedMpc& mpc = c.db->mpc();
  Mat Hth(mpc.n(), mpc.h_r().cols() + mpc.h_c().cols() + mpc.h_u().cols());
  Hth << mpc.h_r(), mpc.h_c(), mpc.h_u();
  const Mat K = -(mpc.H().llt().solve(Hth));
  std::vector<Vec> theta;
  for (const MpcParameters& th : c.ticks) {
    theta.emplace_back(K.cols());
    theta.back() << th.r, th.c, th.uref;
  }
  Vec U(mpc.n());
  std::vector<double> us;
  us.reserve(1 << 18);
  std::size_t i = 0;
  for (auto _ : state) {
    const auto t0 = Clock::now();
    U.noalias() = K * theta[i];
    const auto t1 = Clock::now();
    benchmark::DoNotOptimize(U.data());
    if (us.size() < us.capacity())
      us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
    i = (i + 1) % theta.size();
  }
  report(state, us, 0, 0, 0);
}
BENCHMARK(BM_BenchmarkProblemFloor)->MinTime(0.5);

}  // namespace

BENCHMARK_MAIN();
