#include "epc/compiler/report/replay.hpp"

#include <algorithm>
#include <chrono>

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

TrajectoryLog fly(const Database& db, const Trajectory& traj, Plant& plant, const ReplayOptions& o,
                  const MissAnalysis& analysis, std::uint64_t stream) {
  TrajectoryLog log;
  QueryWorkspace ws(db);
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
  for (long k = 0; k < ticks; ++k) {
    const double t = static_cast<double>(k) * period;
    if (kicks.due(t, dp, dv)) plant.kick(dp, dv);
    plant.estimate(x);
    former.form(x, traj, t, th);
    const auto t0 = std::chrono::steady_clock::now();
    const QueryResult r = ws.query(th, query, u);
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
    log.violation.push_back(std::max(p.Gx.empty() ? 0.0 : excess(p.Gx[0], p.gx[0], truth),
                                     p.Gu.empty() ? 0.0 : excess(p.Gu[0], p.gu[0], u)));
    const BoundUse velocity = analysis.velocity_use(log.velocity.back());
    const BoundUse acceleration = analysis.acceleration_use(ref.a);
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
            m.blocks.push_back(analysis.nearest(static_cast<int>(b), th));
      log.misses.push_back(std::move(m));
    }
    // The plan of a hit: the stored controller's whole input sequence.
    const bool whole_plan = plant_plan && r.status == QueryStatus::kDatabase;
    plant.apply(PlantCommand{whole_plan ? ConstVecRef(ws.plan()) : ConstVecRef(u), p.dt, &ref});
  }
  return log;
}

}  // namespace

std::vector<TrajectoryLog> replay(const Database& db, const TrajectorySource& source,
                                  const PlantFactory& plants, const ReplayOptions& options) {
  const int n = source.count;
  const MissAnalysis analysis(db, options.query.tolerances);
  std::vector<TrajectoryLog> logs(static_cast<std::size_t>(n));
  parallel_for(n, options.threads, [&](int i, int /*worker*/) {
    const auto traj = source.make(i);
    const std::uint64_t stream = mix_stream(options.seed, static_cast<std::uint64_t>(i));
    const auto plant = plants.make(stream);
    TrajectoryLog& log = logs[static_cast<std::size_t>(i)];
    log = fly(db, *traj, *plant, options, analysis, stream);
    log.name = source.describe ? source.describe(i) : std::to_string(i);
  });
  return logs;
}

}  // namespace epc::compiler
