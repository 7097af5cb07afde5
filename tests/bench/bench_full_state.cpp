// Control-loop time of the full-state controller per tick (report section 2.6.1, experiment
// 6): forming the 12-state MPC's parameters from the estimate and the reference horizon, then
// either querying a compiled database (full-state EPC, as onboard) or solving the QP exactly
// (the plain linear MPC). Ticks are the recorded estimates of held-out closed-loop flights on
// the rigid body, replayed in order so that the Markov state evolves as in flight. Reports the
// per-tick median, p99 and max in microseconds. EPC_FULL_STATE_DB=ARTIFACT queries a built
// database instead of the small one explored at start-up.
#include <benchmark/benchmark.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <memory>

#include "epc/compiler/closed_loop.hpp"
#include "epc/compiler/config.hpp"
#include "epc/compiler/explore/build_config.hpp"
#include "epc/compiler/explore/flight.hpp"
#include "epc/db/builder.hpp"
#include "epc/db/query.hpp"
#include "epc/io/artifact.hpp"
#include "epc/qp/dual_active_set.hpp"

namespace {

using namespace epc;
using namespace epc::compiler;
using Clock = std::chrono::steady_clock;

struct Tick {
  Vec x;
  const Trajectory* traj;
  double t;
  Vec plan;  // the exact QP's plan of this tick (empty when it failed)
};

struct Case {
  DatabaseData base;
  std::shared_ptr<Database> db;
  std::vector<std::unique_ptr<Trajectory>> trajs;
  std::vector<Tick> ticks;
};

const Case& full_state_case() {
  static Case c = [] {
    Case out;
    const ProjectConfig cfg =
        load_project_config(EPC_SOURCE_DIR "/datasets/configs/full_state.yaml");
    out.base = database_data(cfg.vehicle, cfg.problem);
    const auto plants = make_plants(PlantConfig{}, cfg.vehicle, "full_state");
    ExperienceFlier flier(out.base);
    DatabaseBuilder b(out.base);
    FlightOptions fo;
    fo.settle_time = 1.0;
    // Exploration: circles, lines and steps of several sizes and speeds.
    for (int i = 0; i < 36; ++i) {
      std::unique_ptr<Trajectory> t;
      const double f = 0.1 * (i / 3);
      if (i % 3 == 0)
        t = std::make_unique<CircleTrajectory>(0.8 + 2.0 * f, 0.8 + 2.0 * f, 1.0, 8.0);
      else if (i % 3 == 1)
        t = std::make_unique<BackAndForthLine>(Vec3(0, 0, 1), Vec3(1.0 + 4 * f, 3 * f - 1, 0.3),
                                               1.0 + f, 8.0);
      else
        t = std::make_unique<StepTrajectory>(
            std::vector<StepSetpoint>{{0.0, Vec3(0, 0, 1), 0.0},
                                      {2.0, Vec3(1 + 3 * f, 2 * f - 0.5, 1 + f), 0.0},
                                      {5.0, Vec3(-2 * f, 1 - f, 1.5), 0.0}},
            8.0);
      const auto pl = plants->make(static_cast<std::uint64_t>(i));
      b.absorb(flier.fly(*t, *pl, fo, static_cast<std::uint64_t>(i)).content);
    }
    std::string err;
    // EPC_FULL_STATE_DB names a built artifact (e.g. out/full_state.h5 of
    // scripts/experiments.sh) to query instead of the small database explored here.
    if (const char* path = std::getenv("EPC_FULL_STATE_DB")) {
      io::LoadResult r = io::read_artifact(path);
      for (DatabaseData& d : r.databases)
        if (r.ok && d.model == "full_state") out.db = Database::create(std::move(d), &err);
      if (!out.db) {
        std::fprintf(stderr, "bench_full_state: %s: no usable full_state database (%s)\n", path,
                     r.ok ? err.c_str() : r.error.c_str());
        std::exit(2);
      }
    } else {
      out.db = Database::create(b.finish(), &err);
    }
    // Held out: other sizes, flown under the exact MPC; the estimates are recorded.
    out.trajs.push_back(std::make_unique<CircleTrajectory>(2.2, 2.3, 1.5, 10.0, 0.3, 0.2));
    out.trajs.push_back(
        std::make_unique<BackAndForthLine>(Vec3(0, 0, 1), Vec3(2.5, 1.5, 0.4), 1.5, 10.0));
    TickParameters former(out.base, FeedforwardSwitch{});
    CondensedMpc mpc(out.base.problem);
    DualActiveSetQp qp(mpc.n(), mpc.m());
    qp.setup(mpc.H(), mpc.Gamma());
    MpcParameters th = MpcParameters::nominal(out.base.problem);
    Vec h(mpc.n()), g(mpc.m()), x(12), u(4);
    for (std::size_t j = 0; j < out.trajs.size(); ++j) {
      const auto pl = plants->make(100 + j);
      const ReferenceSample r0 = out.trajs[j]->sample(0.0);
      pl->reset(r0.p, r0.v, r0.yaw);
      for (int k = 0; k < 1000; ++k) {
        const double t = 0.01 * k;
        pl->estimate(x);
        former.form(x, *out.trajs[j], t, th);
        mpc.linear_term(th, h);
        mpc.bounds(th, g);
        const bool solved = qp.solve(h, g, IndexSpan{}) == QpStatus::kOptimal;
        if (solved)
          former.set_plan(qp.solution());
        else
          former.clear_plan();
        out.ticks.push_back(Tick{x, out.trajs[j].get(), t, solved ? qp.solution() : Vec()});
        u = qp.solution().head(4);
        former.to_command(u);
        const ReferenceSample ref = out.trajs[j]->sample(t);
        pl->apply(PlantCommand{u, out.base.problem.dt, &ref});
      }
    }
    return out;
  }();
  return c;
}

void report(benchmark::State& state, std::vector<double>& us) {
  state.counters["median_us"] = quantile(us, 0.5);
  state.counters["p99_us"] = quantile(us, 0.99);
  state.counters["max_us"] = quantile(us, 1.0);
}

// The parameter formation alone (TickParameters::form over the recorded ticks): 0 without state
// feedforward (one residual at the current state), 1 with it along the reference (the fold into
// r and gx), 2 along the previous tick's recorded plan (set_plan, then the fold): what each
// costs per tick.
void BM_FullStateParameters(benchmark::State& state) {
  const Case& c = full_state_case();
  FeedforwardSwitch ff;
  ff.state = state.range(0) != 0;
  ff.along_plan = state.range(0) == 2;
  TickParameters former(c.base, ff);
  MpcParameters th = MpcParameters::nominal(c.base.problem);
  std::size_t i = 0;
  for (auto _ : state) {
    const Tick& k = c.ticks[i];
    const Tick& prev = c.ticks[i == 0 ? c.ticks.size() - 1 : i - 1];
    if (ff.along_plan && prev.plan.size() > 0) former.set_plan(prev.plan);
    former.form(k.x, *k.traj, k.t, th);
    benchmark::DoNotOptimize(th.r.data());
    if (++i == c.ticks.size()) i = 0;
  }
}
BENCHMARK(BM_FullStateParameters)->Arg(0)->Arg(1)->Arg(2);

// Full-state EPC: parameters + Markov-ordered database query; the argument caps the candidate
// checks per tick (0 = none), which bounds what a miss costs before the fallback QP.
void BM_FullStateEpcTick(benchmark::State& state) {
  const Case& c = full_state_case();
  TickParameters former(c.db->data(), FeedforwardSwitch{});
  MpcParameters th = MpcParameters::nominal(c.db->data().problem);
  QueryWorkspace ws(*c.db);
  QueryOptions q;
  q.max_candidates = static_cast<int>(state.range(0));
  q.want_plan = former.wants_plan();  // the residual along the last plan (set_plan)
  Vec u(4);
  std::vector<double> us;
  us.reserve(1 << 18);
  long hits = 0, n = 0;
  std::size_t i = 0;
  for (auto _ : state) {
    const Tick& k = c.ticks[i];
    const auto t0 = Clock::now();
    former.form(k.x, *k.traj, k.t, th);
    const QueryResult r = ws.query(th, q, u);
    former.set_plan(r, ws);
    former.to_command(u);
    const auto t1 = Clock::now();
    benchmark::DoNotOptimize(u.data());
    if (us.size() < us.capacity())
      us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
    hits += r.status == QueryStatus::kDatabase;
    ++n;
    if (++i == c.ticks.size()) {
      i = 0;
      ws.reset();
    }
  }
  report(state, us);
  state.counters["hit_rate"] = n ? static_cast<double>(hits) / static_cast<double>(n) : 0;
  state.counters["controllers"] = static_cast<double>(c.db->controllers());
}
BENCHMARK(BM_FullStateEpcTick)->Arg(0)->Arg(64);

// The plain full-state MPC: parameters + a warm-started exact QP solve.
void BM_FullStateQpTick(benchmark::State& state) {
  const Case& c = full_state_case();
  TickParameters former(c.base, FeedforwardSwitch{});
  MpcParameters th = MpcParameters::nominal(c.base.problem);
  CondensedMpc mpc(c.base.problem);
  DualActiveSetQp qp(mpc.n(), mpc.m());
  qp.setup(mpc.H(), mpc.Gamma());
  Vec h(mpc.n()), g(mpc.m()), u(4);
  std::vector<int> warm;
  warm.reserve(static_cast<std::size_t>(mpc.m()));
  std::vector<double> us;
  us.reserve(1 << 18);
  std::size_t i = 0;
  for (auto _ : state) {
    const Tick& k = c.ticks[i];
    const auto t0 = Clock::now();
    former.form(k.x, *k.traj, k.t, th);
    mpc.linear_term(th, h);
    mpc.bounds(th, g);
    if (qp.solve(h, g, IndexSpan{warm.data(), static_cast<int>(warm.size())}) == QpStatus::kOptimal)
      former.set_plan(qp.solution());
    else
      former.clear_plan();
    u = qp.solution().head(4);
    former.to_command(u);
    const auto t1 = Clock::now();
    warm.assign(qp.active_set().begin(), qp.active_set().end());
    benchmark::DoNotOptimize(u.data());
    if (us.size() < us.capacity())
      us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
    if (++i == c.ticks.size()) {
      i = 0;
      warm.clear();
    }
  }
  report(state, us);
}
BENCHMARK(BM_FullStateQpTick);

}  // namespace

BENCHMARK_MAIN();
