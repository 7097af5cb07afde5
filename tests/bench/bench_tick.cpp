// The bounded tick (docs/RESULTS.md, "The bounded tick"): what one control tick costs a vehicle
// -- the parameters formed from the state estimate, the query, and on a miss its solve or
// fallback -- on the recorded closed-loop ticks of held-out and recorded-style references, their
// misses included, next to the project's warm-started QP solve (parameters, h and gamma formed,
// and the solve) and the unconstrained-law mat-vec floor, on the same ticks in the same run.
//
// BM_TickQuery and BM_TickQpWarm start from the parameters theta (formed untimed just before:
// theta is in cache, as when an onboard former has just written it); the QP's time includes
// forming h and gamma from theta, which the compact query folds into its own products. BM_Tick
// adds the parameter former (TickParameters::form: reference sampling, deviations, bounds) and
// BM_TickParams times the former alone.
//
// Each benchmark walks every recorded tick once, in flight order (the Markov state evolves as in
// flight; a workspace reset at each flight's start), and times each call with steady_clock.
// "tight" runs the ticks back to back; "evict" writes a buffer of EPC_TICK_EVICT_KIB (512) KiB
// between ticks, untimed, as the estimator and I/O of an onboard loop would, so that the tick
// starts from cold caches (the parameters are formed after it, as onboard). Counters: median, p99
// and max per tick [us], the same at hits and at misses, the miss share, candidates per query (p99,
// max) against the budget, solver steps.
//
// Inputs (environment):
//   EPC_TICK_DATABASES  artifacts, ':'-separated, one benchmark family each (labelled N<horizon>)
//   EPC_TICK_EVAL       evaluation sets flown to record the ticks, ':'-separated (default:
//                       datasets/evaluation/heldout.yaml and transfer.yaml)
// Without EPC_TICK_DATABASES nothing is registered; docs/RESULTS.md gives the commands that
// build the N = 10 and N = 20 artifacts.
#include <benchmark/benchmark.h>

#include <Eigen/Cholesky>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>
#include <vector>

#include "epc/compiler/closed_loop.hpp"
#include "epc/compiler/config.hpp"
#include "epc/compiler/explore/build_config.hpp"
#include "epc/compiler/explore/flight.hpp"
#include "epc/compiler/explore/tick_parameters.hpp"
#include "epc/db/query.hpp"
#include "epc/io/artifact.hpp"
#include "epc/qp/dual_active_set.hpp"

namespace {

using namespace epc;
using namespace epc::compiler;
using Clock = std::chrono::steady_clock;

std::vector<std::string> split(const char* s) {
  std::vector<std::string> out;
  if (!s) return out;
  std::string cur;
  for (const char* p = s; *p; ++p) {
    if (*p == ':') {
      if (!cur.empty()) out.push_back(cur);
      cur.clear();
    } else {
      cur += *p;
    }
  }
  if (!cur.empty()) out.push_back(cur);
  return out;
}

// One database and the ticks of its recorded flights (the state estimate and time of each, so
// that a benchmark forms the parameters itself).
struct TickCase {
  std::string label;
  std::unique_ptr<Database> db;
  std::vector<std::unique_ptr<Trajectory>> flights;
  int state_size = 6;
  std::vector<int> flight;   // per tick
  std::vector<double> time;  // per tick [s]
  std::vector<double> x;     // per tick, state_size each
  std::vector<char> first;   // first tick of its flight
  long recorded_misses = 0;
  std::size_t ticks() const { return time.size(); }
};

// Flies every trajectory of the evaluation sets under the database's own query (defaults), as
// `epc report` replays them, and keeps each tick's estimate and time.
std::unique_ptr<TickCase> record(const std::string& artifact, const std::vector<std::string>& evals,
                                 std::string* error) {
  io::LoadResult loaded = io::read_artifact(artifact);
  if (!loaded.ok) {
    *error = loaded.error;
    return nullptr;
  }
  auto c = std::make_unique<TickCase>();
  c->db = Database::create(std::move(loaded.databases[0]), error);
  if (!c->db) return nullptr;
  const DatabaseData& data = c->db->data();
  c->label = "N" + std::to_string(data.problem.N);
  VehicleConfig vehicle;
  vehicle.name = data.vehicle_name;
  vehicle.params = data.vehicle;
  vehicle.actuators = default_actuators(data.vehicle);
  const auto plants = make_plants(recorded_plant(data), vehicle, data.model);
  QueryWorkspace ws(*c->db);
  TickParameters former(data, recorded_feedforward(data));
  c->state_size = former.state_size();
  MpcParameters th = MpcParameters::nominal(data.problem);
  Vec x(c->state_size), u(data.problem.nu);
  for (const std::string& file : evals) {
    FlightOptions defaults;
    defaults.settle_time = 1.0;  // as epc report
    const EvaluationConfig eval = load_evaluation_config(file, defaults);
    const TrajectorySource source = interleave(eval.trajectories);
    for (int i = 0; i < source.count; ++i) {
      FlightOptions fo = eval.flight;
      fo.feedforward = recorded_feedforward(data);
      const std::uint64_t stream = mix_stream(eval.seed, static_cast<std::uint64_t>(i));
      c->flights.push_back(source.make(i));
      const Trajectory& traj = *c->flights.back();
      const auto plant = plants->make(stream);
      Vec3 p0, v0;
      initial_state(traj, fo, stream, p0, v0);
      plant->reset(p0, v0, traj.sample(0.0).yaw);
      ws.reset();
      const double period = plant->period();
      const long n = flight_ticks(traj, fo, period);
      for (long k = 0; k < n; ++k) {
        const double t = static_cast<double>(k) * period;
        plant->estimate(x);
        former.form(x, traj, t, th);
        const QueryResult r = ws.query(th, QueryOptions{}, u);
        former.to_command(u);
        c->flight.push_back(static_cast<int>(c->flights.size()) - 1);
        c->time.push_back(t);
        c->x.insert(c->x.end(), x.data(), x.data() + x.size());
        c->first.push_back(k == 0);
        c->recorded_misses += r.status != QueryStatus::kDatabase;
        const ReferenceSample ref = traj.sample(t);
        plant->apply(PlantCommand{ConstVecRef(u), data.problem.dt, &ref});
      }
    }
  }
  return c;
}

enum class Kind { kTick, kQuery, kParams, kQpWarm, kFloor, kReset };

// Writes one byte per cache line of a buffer between ticks (untimed): the caches a tick starts
// from after the rest of an onboard loop ran.
struct Evictor {
  std::vector<unsigned char> buffer;
  unsigned char value = 0;
  explicit Evictor(std::size_t bytes) : buffer(bytes, 0) {}
  void run() {
    ++value;
    for (std::size_t i = 0; i < buffer.size(); i += 64) buffer[i] = value;
    benchmark::ClobberMemory();
  }
};

std::size_t evict_bytes() {
  const char* s = std::getenv("EPC_TICK_EVICT_KIB");
  const long kib = s ? std::atol(s) : 512;
  return static_cast<std::size_t>(kib > 0 ? kib : 512) * 1024;
}

struct Samples {
  std::vector<double> all, hit, miss;
  std::vector<double> candidates;
  long queries = 0, misses = 0, found_by_solve = 0, solved = 0, soft = 0, solves = 0;
  long solve_iterations = 0, fallback_iterations = 0;
  void reserve(std::size_t n) {
    all.reserve(n);
    hit.reserve(n);
    miss.reserve(n);
    candidates.reserve(n);
  }
  void add(double us, const QueryResult* r) {
    all.push_back(us);
    if (!r) return;
    ++queries;
    candidates.push_back(r->candidates_checked);
    const bool hit_tick = r->status == QueryStatus::kDatabase;
    (hit_tick ? hit : miss).push_back(us);
    misses += !hit_tick;
    found_by_solve += r->blocks_found_by_solve;
    solved += r->blocks_solved;
    soft += r->blocks_soft;
    solve_iterations += r->solve_iterations;
    solves += r->solves;
    fallback_iterations += r->fallback_iterations;
  }
};

double q_or_zero(const std::vector<double>& v, double q) {
  return v.empty() ? 0.0 : quantile(v, q);
}

void report(benchmark::State& state, const Samples& s, const TickCase& c, const QueryOptions& q) {
  state.counters["median_us"] = q_or_zero(s.all, 0.5);
  state.counters["p99_us"] = q_or_zero(s.all, 0.99);
  state.counters["max_us"] = q_or_zero(s.all, 1.0);
  if (s.queries == 0) return;
  state.counters["hit_median_us"] = q_or_zero(s.hit, 0.5);
  state.counters["hit_p99_us"] = q_or_zero(s.hit, 0.99);
  state.counters["miss_median_us"] = q_or_zero(s.miss, 0.5);
  state.counters["miss_p99_us"] = q_or_zero(s.miss, 0.99);
  state.counters["miss_max_us"] = q_or_zero(s.miss, 1.0);
  state.counters["miss_share"] = static_cast<double>(s.misses) / static_cast<double>(s.queries);
  state.counters["cand_p99"] = q_or_zero(s.candidates, 0.99);
  state.counters["cand_max"] = q_or_zero(s.candidates, 1.0);
  double mean = 0;
  for (double v : s.candidates) mean += v;
  state.counters["cand_mean"] = mean / static_cast<double>(s.candidates.size());
  // The per-query budget of the Markov order: each block's table budget, summed.
  int budget = 0;
  const Database& db = *c.db;
  for (const auto& b : db.blocks().blocks)
    budget += q.candidate_budget > 0    ? q.candidate_budget
              : q.candidate_budget == 0 ? static_cast<int>(db.table(b.table).oriented())
                                        : db.candidate_budget(b.table);
  state.counters["budget"] = budget;
  state.counters["found_by_solve"] = static_cast<double>(s.found_by_solve);
  state.counters["blocks_solved"] = static_cast<double>(s.solved);
  state.counters["blocks_soft"] = static_cast<double>(s.soft);
  state.counters["solves"] = static_cast<double>(s.solves);
  state.counters["steps_per_solve"] =
      static_cast<double>(s.solve_iterations) / static_cast<double>(std::max<long>(1, s.solves));
  state.counters["soft_steps_per_soft"] =
      static_cast<double>(s.fallback_iterations) / static_cast<double>(std::max<long>(1, s.soft));
}

void run(benchmark::State& state, const TickCase& c, Kind kind, bool evict, QueryOptions q,
         int stride) {
  const Database& db = *c.db;
  const DatabaseData& data = db.data();
  const CondensedMpc& mpc = db.mpc();
  QueryWorkspace ws(db);
  TickParameters former(data, recorded_feedforward(data));
  MpcParameters th = MpcParameters::nominal(data.problem);
  Vec x(c.state_size), u(data.problem.nu);
  // The QP reference: the whole condensed problem, warm-started from its own last active set.
  DualActiveSetQp solver(mpc.n(), mpc.m());
  solver.setup(mpc.H(), mpc.Gamma());
  std::vector<int> warm(static_cast<std::size_t>(mpc.n()), 0);
  int warm_n = 0;
  Vec h(mpc.n()), gamma(mpc.m());
  // The floor: U = K theta, K = -H^-1 [h_r h_c h_u] (dense).
  const Index ntheta = mpc.h_r().cols() + mpc.h_c().cols() + mpc.h_u().cols();
  Mat Hth(mpc.n(), ntheta);
  Hth << mpc.h_r(), mpc.h_c(), mpc.h_u();
  const Mat K = -(mpc.H().llt().solve(Hth));
  Vec theta(ntheta), U(mpc.n());
  Evictor evictor(evict ? evict_bytes() : 64);
  Samples s;
  s.reserve(c.ticks() / static_cast<std::size_t>(stride) + 1);
  std::size_t i = 0;
  for (auto _ : state) {
    if (c.first[i]) {
      ws.reset();
      warm_n = 0;
    }
    const Trajectory& traj = *c.flights[static_cast<std::size_t>(c.flight[i])];
    const double t = c.time[i];
    for (int k = 0; k < c.state_size; ++k)
      x(k) = c.x[i * static_cast<std::size_t>(c.state_size) + static_cast<std::size_t>(k)];
    // Work before the timed call: the other work of the loop (eviction), then the parameters
    // for the benchmarks that start from them (fresh in cache, as a former leaves them), a reset.
    if (evict) evictor.run();
    if (kind == Kind::kQuery || kind == Kind::kReset || kind == Kind::kFloor ||
        kind == Kind::kQpWarm)
      former.form(x, traj, t, th);
    if (kind == Kind::kFloor) theta << th.r, th.c, th.uref;
    if (kind == Kind::kReset) ws.reset();
    QueryResult r;
    bool queried = false;
    const auto t0 = Clock::now();
    switch (kind) {
      case Kind::kTick:
        former.form(x, traj, t, th);
        r = ws.query(th, q, u);
        former.to_command(u);
        queried = true;
        break;
      case Kind::kQuery:
      case Kind::kReset:
        r = ws.query(th, q, u);
        queried = true;
        break;
      case Kind::kParams:
        former.form(x, traj, t, th);
        break;
      case Kind::kQpWarm:  // h and gamma from the parameters, then the solve
        mpc.linear_term(th, h);
        mpc.bounds(th, gamma);
        solver.solve(h, gamma, IndexSpan{warm.data(), warm_n});
        break;
      case Kind::kFloor:
        U.noalias() = K * theta;
        break;
    }
    const auto t1 = Clock::now();
    benchmark::DoNotOptimize(u.data());
    benchmark::DoNotOptimize(U.data());
    benchmark::DoNotOptimize(solver.solution().data());
    if (kind == Kind::kQpWarm) {
      const IndexSpan a = solver.active_set();
      warm_n = solver.status() == QpStatus::kOptimal ? a.size : 0;
      std::copy(a.begin(), a.begin() + warm_n, warm.begin());
    }
    s.add(std::chrono::duration<double, std::micro>(t1 - t0).count(), queried ? &r : nullptr);
    // The next tick, or with a stride the next sampled one; the Markov state of a sampled
    // benchmark (kReset) starts over at every sample anyway.
    i += static_cast<std::size_t>(stride);
    if (i >= c.ticks()) i = 0;
  }
  report(state, s, c, q);
  state.counters["ticks"] = static_cast<double>(s.all.size());
}

// The parameter former, the query, the floor and the warm QP on the same tick, one after the
// other in the same loop (with "evict", each from cold caches): they see the same machine at the
// same moment, so their ratios hold on a shared, noisy one. The tick is former + query (+ its
// solve or fallback on a miss), the QP's tick former + h, gamma + solve. Counters: each one's
// median and p99, and the ratios of docs/RESULTS.md, "The bounded tick".
void run_side_by_side(benchmark::State& state, const TickCase& c, bool evict) {
  const Database& db = *c.db;
  const DatabaseData& data = db.data();
  const CondensedMpc& mpc = db.mpc();
  QueryWorkspace ws(db);
  TickParameters former(data, recorded_feedforward(data));
  MpcParameters th = MpcParameters::nominal(data.problem);
  Vec x(c.state_size), u(data.problem.nu);
  DualActiveSetQp solver(mpc.n(), mpc.m());
  solver.setup(mpc.H(), mpc.Gamma());
  std::vector<int> warm(static_cast<std::size_t>(mpc.n()), 0);
  int warm_n = 0;
  Vec h(mpc.n()), gamma(mpc.m());
  const Index ntheta = mpc.h_r().cols() + mpc.h_c().cols() + mpc.h_u().cols();
  Mat Hth(mpc.n(), ntheta);
  Hth << mpc.h_r(), mpc.h_c(), mpc.h_u();
  const Mat K = -(mpc.H().llt().solve(Hth));
  Vec theta(ntheta), U(mpc.n());
  Evictor evictor(evict ? evict_bytes() : 64);
  Samples query, floor, qp, params, tick, qp_tick;
  query.reserve(c.ticks());
  params.reserve(c.ticks());
  tick.reserve(c.ticks());
  qp_tick.reserve(c.ticks());
  floor.reserve(c.ticks());
  qp.reserve(c.ticks());
  std::size_t i = 0;
  auto us = [](Clock::time_point a, Clock::time_point b) {
    return std::chrono::duration<double, std::micro>(b - a).count();
  };
  for (auto _ : state) {
    if (c.first[i]) {
      ws.reset();
      warm_n = 0;
    }
    for (int k = 0; k < c.state_size; ++k)
      x(k) = c.x[i * static_cast<std::size_t>(c.state_size) + static_cast<std::size_t>(k)];
    if (evict) evictor.run();
    auto t0 = Clock::now();
    former.form(x, *c.flights[static_cast<std::size_t>(c.flight[i])], c.time[i], th);
    auto t1 = Clock::now();
    const double form_us = us(t0, t1);
    params.add(form_us, nullptr);
    theta << th.r, th.c, th.uref;
    t0 = Clock::now();
    const QueryResult r = ws.query(th, QueryOptions{}, u);
    t1 = Clock::now();
    benchmark::DoNotOptimize(u.data());
    query.add(us(t0, t1), &r);
    tick.add(form_us + us(t0, t1), nullptr);
    if (evict) evictor.run();
    t0 = Clock::now();
    U.noalias() = K * theta;
    t1 = Clock::now();
    benchmark::DoNotOptimize(U.data());
    floor.add(us(t0, t1), nullptr);
    if (evict) evictor.run();
    t0 = Clock::now();
    mpc.linear_term(th, h);
    mpc.bounds(th, gamma);
    solver.solve(h, gamma, IndexSpan{warm.data(), warm_n});
    t1 = Clock::now();
    benchmark::DoNotOptimize(solver.solution().data());
    qp.add(us(t0, t1), nullptr);
    qp_tick.add(form_us + us(t0, t1), nullptr);
    const IndexSpan a = solver.active_set();
    warm_n = solver.status() == QpStatus::kOptimal ? a.size : 0;
    std::copy(a.begin(), a.begin() + warm_n, warm.begin());
    if (++i >= c.ticks()) i = 0;
  }
  const double qm = q_or_zero(query.all, 0.5), qh = q_or_zero(query.hit, 0.5);
  const double q99 = q_or_zero(query.all, 0.99);
  const double fm = q_or_zero(floor.all, 0.5), pm = q_or_zero(qp.all, 0.5);
  const double p99 = q_or_zero(qp.all, 0.99);
  state.counters["query_median_us"] = qm;
  state.counters["query_hit_median_us"] = qh;
  state.counters["query_p99_us"] = q99;
  state.counters["query_max_us"] = q_or_zero(query.all, 1.0);
  state.counters["floor_median_us"] = fm;
  state.counters["qp_median_us"] = pm;
  state.counters["qp_p99_us"] = p99;
  state.counters["hit_over_floor"] = qh / fm;
  state.counters["p99_over_median"] = q99 / qm;
  state.counters["p99_over_qp_p99"] = q99 / p99;
  state.counters["miss_share"] =
      static_cast<double>(query.misses) / static_cast<double>(std::max<long>(1, query.queries));
  const double tm = q_or_zero(tick.all, 0.5), t99 = q_or_zero(tick.all, 0.99);
  state.counters["params_median_us"] = q_or_zero(params.all, 0.5);
  state.counters["tick_median_us"] = tm;
  state.counters["tick_p99_us"] = t99;
  state.counters["tick_max_us"] = q_or_zero(tick.all, 1.0);
  state.counters["qp_tick_p99_us"] = q_or_zero(qp_tick.all, 0.99);
  state.counters["tick_p99_over_median"] = t99 / tm;
  state.counters["tick_p99_over_qp_tick_p99"] = t99 / q_or_zero(qp_tick.all, 0.99);
  state.counters["cand_p99"] = q_or_zero(query.candidates, 0.99);
}

struct Variant {
  const char* name;
  QueryOptions options;
};

std::vector<Variant> variants() {
  std::vector<Variant> v;
  v.push_back({"bounded", QueryOptions{}});
  QueryOptions before;  // the query before the bounded tick: every controller, then the soft QP
  before.candidate_budget = 0;
  before.cold_budget = 0;
  before.miss = MissPolicy::kSoftFallback;
  v.push_back({"before", before});
  QueryOptions soft;  // the budget, but the soft fallback on a miss
  soft.miss = MissPolicy::kSoftFallback;
  v.push_back({"budget_soft", soft});
  QueryOptions unbudgeted;  // every controller, then the exact solve
  unbudgeted.candidate_budget = 0;
  unbudgeted.cold_budget = 0;
  v.push_back({"unbudgeted_solve", unbudgeted});
  QueryOptions probable;
  probable.warm_start = WarmStart::kMostProbable;
  v.push_back({"warm_probable", probable});
  QueryOptions cold;
  cold.warm_start = WarmStart::kCold;
  v.push_back({"warm_cold", cold});
  return v;
}

std::vector<std::unique_ptr<TickCase>>& cases() {
  static std::vector<std::unique_ptr<TickCase>> c;
  return c;
}

void register_case(const TickCase& c) {
  const auto n = static_cast<benchmark::IterationCount>(c.ticks());
  const std::string L = c.label;
  auto add = [&](const std::string& name, Kind kind, bool evict, const QueryOptions& q,
                 int stride) {
    const auto iters = static_cast<benchmark::IterationCount>(
        (c.ticks() + static_cast<std::size_t>(stride) - 1) / static_cast<std::size_t>(stride));
    benchmark::RegisterBenchmark(
        name.c_str(),
        [&c, kind, evict, q, stride](benchmark::State& st) { run(st, c, kind, evict, q, stride); })
        ->Iterations(iters)
        ->Unit(benchmark::kMicrosecond);
  };
  const std::vector<Variant> vs = variants();
  for (const char* mode : {"tight", "evict"}) {
    const bool evict = mode[0] == 'e';
    benchmark::RegisterBenchmark(
        ("BM_TickSideBySide/" + L + "/" + mode).c_str(),
        [&c, evict](benchmark::State& st) { run_side_by_side(st, c, evict); })
        ->Iterations(n)
        ->Unit(benchmark::kMicrosecond);
    add("BM_Tick/" + L + "/" + mode + "/bounded", Kind::kTick, evict, vs[0].options, 1);
    add("BM_Tick/" + L + "/" + mode + "/before", Kind::kTick, evict, vs[1].options, 1);
    for (const Variant& v : vs)
      add("BM_TickQuery/" + L + "/" + mode + "/" + v.name, Kind::kQuery, evict, v.options, 1);
    add("BM_TickParams/" + L + "/" + mode, Kind::kParams, evict, QueryOptions{}, 1);
    add("BM_TickQpWarm/" + L + "/" + mode, Kind::kQpWarm, evict, QueryOptions{}, 1);
    add("BM_TickFloor/" + L + "/" + mode, Kind::kFloor, evict, QueryOptions{}, 1);
    // The first query after a reset, at every 20th tick.
    add("BM_TickReset/" + L + "/" + mode + "/bounded", Kind::kReset, evict, vs[0].options, 20);
    add("BM_TickReset/" + L + "/" + mode + "/before", Kind::kReset, evict, vs[1].options, 20);
    for (int k : {2, 4, 8, 16, 32}) {
      QueryOptions q;
      q.cold_budget = k;
      add("BM_TickReset/" + L + "/" + mode + "/cold" + std::to_string(k), Kind::kReset, evict, q,
          20);
    }
  }
}

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  const std::vector<std::string> dbs = split(std::getenv("EPC_TICK_DATABASES"));
  std::vector<std::string> evals = split(std::getenv("EPC_TICK_EVAL"));
  if (evals.empty())
    evals = {EPC_SOURCE_DIR "/datasets/evaluation/heldout.yaml",
             EPC_SOURCE_DIR "/datasets/evaluation/transfer.yaml"};
  if (dbs.empty())
    std::fprintf(stderr,
                 "bench_tick: set EPC_TICK_DATABASES to one or more artifacts (':'-separated); "
                 "docs/RESULTS.md, \"The bounded tick\", builds them\n");
  for (const std::string& file : dbs) {
    std::string error;
    auto c = record(file, evals, &error);
    if (!c) {
      std::fprintf(stderr, "bench_tick: %s: %s\n", file.c_str(), error.c_str());
      return 1;
    }
    std::fprintf(stderr, "bench_tick: %s (%s): %zu ticks of %zu flights, %ld misses recorded\n",
                 file.c_str(), c->label.c_str(), c->ticks(), c->flights.size(), c->recorded_misses);
    cases().push_back(std::move(c));
  }
  for (const auto& c : cases()) register_case(*c);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
