#include "epc/compiler/explore/replay.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <deque>
#include <memory>

#include <stdexcept>

#include "epc/compiler/closed_loop.hpp"
#include "epc/compiler/explore/parallel.hpp"
#include "epc/compiler/explore/tick_parameters.hpp"

namespace epc::compiler {
namespace {

double excess(const Mat& G, const Vec& g, const Vec& z) {
  double worst = 0.0;
  for (Eigen::Index i = 0; i < G.rows(); ++i) worst = std::max(worst, G.row(i).dot(z) - g(i));
  return worst;
}

// What a flight queries: a frozen database through its own workspace ...
class FrozenQuerier {
 public:
  explicit FrozenQuerier(const Database& db) : ws_(db) {}
  QueryResult query(const MpcParameters& p, const QueryOptions& q, VecRef u) {
    return ws_.query(p, q, u);
  }
  const QueryWorkspace& workspace() const { return ws_; }
  void after_tick(double /*dt*/) {}

 private:
  QueryWorkspace ws_;
};

// ... or a database that grows while it flies (Alg. 1, LearningController). The worker is
// parked between hand-overs, so that the flight is a pure function of its inputs: a miss's
// controller (and everything queued with it) is folded in and adopted at the first tick at
// least `add_latency` of flight time after the miss (GrowthOptions), the counts at least every
// `sync_period`. The ticks before fly the intermediate control (eq. 2.37).
class GrowingQuerier {
 public:
  GrowingQuerier(LearningController& lc, const GrowthOptions& g) : lc_(lc), g_(g) {}
  QueryResult query(const MpcParameters& p, const QueryOptions& q, VecRef u) {
    const QueryResult r = lc_.query(p, q, u);
    if (r.status != QueryStatus::kDatabase && r.status != QueryStatus::kRejectedInput &&
        pending_since_ < 0)
      pending_since_ = clock_;
    return r;
  }
  const QueryWorkspace& workspace() const { return lc_.workspace(); }
  void after_tick(double dt) {
    clock_ += dt;
    const bool miss_due = pending_since_ >= 0 && clock_ - pending_since_ >= g_.add_latency - 1e-12;
    if (miss_due || clock_ - last_sync_ >= g_.sync_period) sync();
  }
  void sync() {
    lc_.resume_worker();
    const bool ok = lc_.flush(std::chrono::milliseconds(600000));
    lc_.pause_worker();
    if (!ok) throw std::runtime_error("replay --grow: the worker did not fold in the misses");
    pending_since_ = -1.0;
    last_sync_ = clock_;
  }

 private:
  LearningController& lc_;
  const GrowthOptions g_;
  double clock_ = 0.0, last_sync_ = 0.0, pending_since_ = -1.0;
};

template <class Querier>
TrajectoryLog fly(const Database& db, Querier& querier, const Trajectory& traj, Plant& plant,
                  const ReplayOptions& o, const MissAnalysis* analysis, std::uint64_t stream) {
  TrajectoryLog log;
  const MpcProblem& p = db.data().problem;
  TickParameters former(db.data(), o.flight.feedforward);
  if (plant.state_size() != former.state_size() || plant.input_size() != p.nu)
    throw std::invalid_argument("replay: the plant does not fly the " + db.data().model + " model");
  MpcParameters th = MpcParameters::nominal(p);
  QueryOptions query = o.query;
  const bool plant_plan = plant.wants_plan();
  query.want_plan = plant_plan || former.wants_plan();
  const int nx = plant.state_size();
  Vec x(nx), truth(nx), u(p.nu);
  Vec3 p0, v0;
  initial_state(traj, o.flight, stream, p0, v0);
  plant.reset(p0, v0, traj.sample(0.0).yaw);
  const double period = plant.period();
  const long ticks = flight_ticks(traj, o.flight, period);
  const std::size_t nb = db.blocks().blocks.size();
  log.controller.assign(nb, {});
  KickSchedule kicks(o.flight, stream);
  Vec3 dp, dv;
  // The compute-latency model (ReplayOptions::latency): commands on their way to the plant,
  // and the one it holds. Off, every command is applied at its own tick as before.
  const bool delayed = o.latency.enabled();
  struct InFlight {
    long tick = 0, ready = 0;
    Vec command, plan;
    bool whole_plan = false;
    ReferenceSample ref;
  };
  std::deque<InFlight> in_flight;
  InFlight held;
  bool holding = false;
  for (long k = 0; k < ticks; ++k) {
    const double t = static_cast<double>(k) * period;
    if (kicks.due(t, dp, dv)) plant.kick(dp, dv);
    plant.estimate(x);
    former.form(x, traj, t, th);
    const auto t0 = std::chrono::steady_clock::now();
    const QueryResult r = querier.query(th, query, u);
    const QueryWorkspace& ws = querier.workspace();
    former.set_plan(r, ws);
    former.to_command(u);
    const auto t1 = std::chrono::steady_clock::now();
    plant.truth(truth);
    const ReferenceSample ref = traj.sample(t);
    log.t.push_back(t);
    log.status.push_back(static_cast<int>(r.status));
    log.candidates.push_back(r.candidates_checked);
    log.budget_misses.push_back(r.status == QueryStatus::kRejectedInput
                                    ? 0
                                    : r.blocks - r.blocks_hit + r.blocks_found_by_solve);
    log.found_by_solve.push_back(r.blocks_found_by_solve);
    log.latency_us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
    for (std::size_t b = 0; b < nb; ++b) log.controller[b].push_back(ws.controllers()[b]);
    log.position.push_back(truth.head<3>());
    log.velocity.push_back(truth.segment<3>(3));
    log.reference.push_back(ref.p);
    log.reference_acceleration.push_back(ref.a.norm());
    log.command.push_back(u.head<3>());
    // The plan of a hit: the stored controller's whole input sequence.
    const bool whole_plan = plant_plan && r.status == QueryStatus::kDatabase;
    if (delayed) {
      // This tick's command reaches the plant after its compute time, rounded to the nearest
      // control period; until a newer one arrives the plant holds the last that did (before
      // the first, the first: the controller was running before the flight began).
      const double compute_s = o.latency.fixed_s + o.latency.scale * 1e-6 * log.latency_us.back();
      const long delay = std::lround(compute_s / period);
      InFlight c;
      c.tick = k;
      c.ready = k + delay;
      c.command = u;
      if (whole_plan) c.plan = ws.plan();
      c.whole_plan = whole_plan;
      c.ref = ref;
      in_flight.push_back(std::move(c));
      if (!holding) held = in_flight.front();
      holding = true;
      // Commands can arrive out of order (a fast tick after a slow one): a command older than
      // the one held is dropped when it arrives.
      for (auto it = in_flight.begin(); it != in_flight.end();) {
        if (it->ready <= k) {
          if (it->tick >= held.tick) held = *it;
          it = in_flight.erase(it);
        } else {
          ++it;
        }
      }
      log.delay_ticks.push_back(static_cast<int>(delay));
    } else {
      log.delay_ticks.push_back(0);
    }
    const Vec& applied = delayed ? held.command : u;
    log.applied.push_back(applied.head<3>());
    log.violation.push_back(std::max(p.Gx.empty() ? 0.0 : excess(p.Gx[0], p.gx[0], truth),
                                     p.Gu.empty() ? 0.0 : excess(p.Gu[0], p.gu[0], applied)));
    const BoundUse velocity = analysis->velocity_use(log.velocity.back());
    const BoundUse acceleration = analysis->acceleration_use(ref.a);
    log.velocity_ratio.push_back(velocity.ratio);
    log.acceleration_ratio.push_back(acceleration.ratio);
    if (o.explain_misses && r.status != QueryStatus::kDatabase) {
      MissRecord m;
      m.tick = static_cast<int>(k);
      m.t = t;
      m.status = static_cast<int>(r.status);
      m.position_error = (log.position.back() - ref.p).norm();
      m.velocity = velocity;
      m.reference_acceleration = log.reference_acceleration.back();
      m.acceleration = acceleration;
      // A rejected tick was not queried (its controllers are the last tick's).
      if (r.status != QueryStatus::kRejectedInput)
        for (std::size_t b = 0; b < nb; ++b)
          if (ws.controllers()[b] < 0)
            m.blocks.push_back(analysis->nearest(static_cast<int>(b), th));
      log.misses.push_back(std::move(m));
    }
    if (delayed)
      plant.apply(PlantCommand{held.whole_plan ? ConstVecRef(held.plan) : ConstVecRef(held.command),
                               p.dt, &held.ref});
    else
      plant.apply(PlantCommand{whole_plan ? ConstVecRef(ws.plan()) : ConstVecRef(u), p.dt, &ref});
    querier.after_tick(period);
  }
  return log;
}

}  // namespace

namespace {
void check_latency(const LatencyModel& l) {
  if (!(l.fixed_s >= 0.0) || !std::isfinite(l.fixed_s))
    throw std::invalid_argument("latency: fixed_s: expected a finite time >= 0 s");
  if (!(l.scale >= 0.0) || !std::isfinite(l.scale))
    throw std::invalid_argument("latency: scale: expected a finite factor >= 0");
}
}  // namespace

std::vector<TrajectoryLog> replay(const Database& db, const TrajectorySource& source,
                                  const PlantFactory& plants, const ReplayOptions& options) {
  check_latency(options.latency);
  const int n = source.count;
  const MissAnalysis analysis(db, options.query.tolerances);
  std::vector<TrajectoryLog> logs(static_cast<std::size_t>(n));
  parallel_for(n, options.threads, [&](int i, int /*worker*/) {
    const auto traj = source.make(i);
    const std::uint64_t stream = mix_stream(options.seed, static_cast<std::uint64_t>(i));
    const auto plant = plants.make(stream);
    TrajectoryLog& log = logs[static_cast<std::size_t>(i)];
    FrozenQuerier querier(db);
    log = fly(db, querier, *traj, *plant, options, &analysis, stream);
    log.name = source.describe ? source.describe(i) : std::to_string(i);
  });
  return logs;
}

std::string set_anticipation(int steps, int substeps, int perturbations,
                             const std::vector<double>& sigma, int nx, GrowthOptions& g) {
  if (steps < 0 || steps > 100) return "--anticipate: expected 0..100 prediction steps";
  if (substeps < 1 || substeps > 100)
    return "--anticipate-substeps: expected 1..100 solves per prediction step";
  if (perturbations < 0 || perturbations > 1000)
    return "--perturb: expected 0..1000 estimate errors per miss";
  if (perturbations > 0 && sigma.size() != 1 && sigma.size() != static_cast<std::size_t>(nx))
    return "--perturb-sigma: expected one standard deviation or " + std::to_string(nx) +
           " (one per state), got " + std::to_string(sigma.size());
  for (double v : sigma)
    if (!std::isfinite(v) || v < 0.0)
      return "--perturb-sigma: expected finite standard deviations >= 0";
  g.anticipation_steps = steps;
  g.anticipation_substeps = substeps;
  g.perturbations = perturbations;
  g.perturbation_sigma = Vec::Zero(perturbations > 0 ? nx : 0);
  for (int i = 0; i < g.perturbation_sigma.size(); ++i)
    g.perturbation_sigma(i) = sigma.size() == 1 ? sigma[0] : sigma[static_cast<std::size_t>(i)];
  return {};
}

GrowthReplay replay_growing(DatabaseData initial, const TrajectorySource& source,
                            const PlantFactory& plants, const ReplayOptions& options,
                            const GrowthOptions& growth) {
  if (!(growth.add_latency >= 0.0) || !std::isfinite(growth.add_latency))
    throw std::invalid_argument("growth: add_latency: expected a finite time >= 0 s");
  if (!(growth.sync_period > 0.0) || !std::isfinite(growth.sync_period))
    throw std::invalid_argument("growth: sync_period: expected a finite time > 0 s");
  if (options.explain_misses)
    throw std::invalid_argument("growth: miss explanations need a frozen database");
  check_latency(options.latency);
  LearningOptions lo;
  lo.max_table_entries = growth.max_controllers;
  lo.eviction = growth.eviction;
  lo.anticipation_steps = growth.anticipation_steps;
  lo.anticipation_substeps = growth.anticipation_substeps;
  lo.perturbations = growth.perturbations;
  lo.perturbation_sigma = growth.perturbation_sigma;
  // Every record between two hand-overs fits: one miss or one transition per block and tick.
  const double span = std::max(growth.add_latency, growth.sync_period);
  const auto ticks = static_cast<std::size_t>(std::ceil(span / plants.period())) + 4;
  lo.miss_capacity = ticks;
  lo.transition_capacity = ticks * 64;
  lo.publish_interval = std::chrono::milliseconds(0);  // publishes come from the hand-overs
  std::string err;
  const std::unique_ptr<LearningController> lc =
      LearningController::create(std::move(initial), lo, &err);
  if (!lc) throw std::invalid_argument("growth: " + err);
  lc->pause_worker();
  const std::shared_ptr<const Database> first = lc->snapshot();
  const MissAnalysis analysis(*first, options.query.tolerances);
  GrowingQuerier querier(*lc, growth);
  GrowthReplay out;
  out.logs.resize(static_cast<std::size_t>(source.count));
  for (int i = 0; i < source.count; ++i) {
    const auto traj = source.make(i);
    const std::uint64_t stream = mix_stream(options.seed, static_cast<std::uint64_t>(i));
    const auto plant = plants.make(stream);
    TrajectoryLog& log = out.logs[static_cast<std::size_t>(i)];
    log = fly(*first, querier, *traj, *plant, options, &analysis, stream);
    log.name = source.describe ? source.describe(i) : std::to_string(i);
    querier.sync();
    out.controllers_after.push_back(lc->snapshot()->controllers());
  }
  out.statistics = lc->statistics();
  out.grown = lc->snapshot()->data();
  lc->resume_worker();
  lc->stop();
  if (out.statistics.publish_failures > 0)
    throw std::runtime_error("growth: a grown database did not build: " + lc->last_error());
  return out;
}

}  // namespace epc::compiler
