// compiler::simulate(): the whole of `epc simulate`, for every front end.
#include "epc/compiler/simulate/simulate.hpp"

#include <exception>
#include <filesystem>
#include <string>
#include <utility>

#include "epc/compiler/explore/build_config.hpp"
#include "epc/compiler/random_stream.hpp"
#include "epc/compiler/timestamp.hpp"
#include "epc/db/builder.hpp"
#include "epc/io/artifact.hpp"

namespace epc::compiler {
namespace {

SimulateResult simulate_refused(SimulateResult r, int code, std::string error, bool usage = false) {
  r.exit_code = code;
  r.error = std::move(error);
  r.usage = usage;
  return r;
}

// The ticks of the second half of each flight and how many of them the database answered.
void second_half(const std::vector<TrajectoryLog>& logs, long& ticks, long& hits) {
  ticks = hits = 0;
  for (const TrajectoryLog& log : logs)
    for (std::size_t k = log.ticks() / 2; k < log.ticks(); ++k) {
      ++ticks;
      hits += log.status[k] == static_cast<int>(QueryStatus::kDatabase);
    }
}

SimulateResult fly_growing(const SimulateOptions& o, const BuildConfig& cfg,
                           const PlantFactory& plants, const TrajectorySource& src,
                           const FlightOptions& flight, SimulateResult r) {
  QueryOptions query;
  if (o.order == "last-use")
    query.order = QueryOrder::kLastUse;
  else if (o.order == "markov")
    query.order = QueryOrder::kMarkov;
  else if (o.order == "scan")
    query.order = QueryOrder::kImportanceScan;
  else
    return simulate_refused(std::move(r), 2,
                            "--order '" + o.order + "': expected last-use, markov or scan", true);
  query.miss = MissPolicy::kSoftFallback;  // Alg. 1 line 16: the intermediate control
  // No Markov budget: a growing database has no settled statistics to derive it from, and past
  // it a stored controller would go unused (the checks run to the end of the table, Alg. 1).
  query.candidate_budget = 0;
  query.cold_budget = 0;
  DatabaseData initial;
  if (o.database.empty()) {
    initial = DatabaseBuilder(database_data(cfg.project.vehicle, cfg.project.problem)).finish();
    record_plant(cfg.plant, initial);
  } else {
    io::LoadResult loaded = io::read_artifact(o.database);
    if (!loaded.ok) return simulate_refused(std::move(r), 2, loaded.error);
    initial = std::move(loaded.databases.front());
  }
  ReplayOptions ro;
  ro.flight = flight;
  ro.seed = o.seed;
  ro.query = query;
  ro.latency = LatencyModel{o.latency, o.latency_scale};
  GrowthOptions g;
  g.max_controllers = static_cast<std::size_t>(o.max_controllers);
  g.add_latency = o.add_latency;
  if (const std::string bad = set_anticipation(o.anticipate, o.anticipate_substeps, o.perturb,
                                               o.perturb_sigma, initial.problem.nx, g);
      !bad.empty())
    return simulate_refused(std::move(r), 2, bad, true);
  GrowthReplay grown;
  try {
    grown = replay_growing(std::move(initial), src, plants, ro, g);
  } catch (const std::exception& e) {
    return simulate_refused(std::move(r), 2, e.what());
  }
  r.evaluation = evaluation_of(grown.logs);
  second_half(grown.logs, r.second_half_ticks, r.second_half_hits);
  r.statistics = grown.statistics;
  r.controllers_after = grown.controllers_after;
  r.logs = std::move(grown.logs);
  if (!o.save_grown.empty()) {
    DatabaseData data = std::move(grown.grown);
    record_candidate_budgets(data);
    std::string error;
    io::WriteOptions wo;
    wo.created_utc = fixed_timestamp();
    if (!io::write_artifact(o.save_grown, {data}, &error, wo))
      return simulate_refused(std::move(r), 1, "--save-grown " + o.save_grown + ": " + error);
    r.saved = true;
  }
  return r;
}

}  // namespace

SimulateResult simulate(const SimulateOptions& o) {
  SimulateResult r;
  if (!o.grow && (o.max_controllers > 0 || !o.save_grown.empty() || o.add_latency > 0.0 ||
                  o.anticipate > 0 || o.perturb > 0))
    return simulate_refused(
        std::move(r), 2,
        "--max-controllers, --add-latency, --save-grown, --anticipate and --perturb need --grow",
        true);
  if (!o.save_grown.empty()) {
    const std::filesystem::path dir = std::filesystem::path(o.save_grown).parent_path();
    if (!dir.empty() && !std::filesystem::is_directory(dir))
      return simulate_refused(std::move(r), 2,
                              "--save-grown " + o.save_grown + ": no directory " + dir.string());
  }
  BuildConfig cfg = load_build_config(o.config);
  if (!o.plant.empty()) {
    if (o.plant != "rigid_body" && o.plant != "double_integrator")
      return simulate_refused(std::move(r), 2, "--plant: expected rigid_body or double_integrator",
                              true);
    cfg.plant.kind = o.plant;
  }
  const auto plants = make_plants(cfg);
  std::shared_ptr<const Trajectory> traj = o.reference;
  std::string described = o.reference ? o.reference_name : o.trajectory;
  if (traj) {
  } else if (o.trajectory == "circle") {
    traj = std::make_shared<CircleTrajectory>(o.radius, o.speed, 1.0, o.duration);
  } else if (o.trajectory == "line") {
    traj = std::make_shared<BackAndForthLine>(Vec3(0, 0, 1), Vec3(o.length, 0, 0), o.segment_time,
                                              o.duration);
  } else {
    return simulate_refused(std::move(r), 2,
                            "--trajectory: expected 'circle' or 'line', got '" + o.trajectory + "'",
                            true);
  }
  const bool on_database = !o.database.empty() || o.flown;
  r.started = true;
  r.mode = o.grow        ? SimulateMode::kGrowth
           : on_database ? SimulateMode::kDatabase
                         : SimulateMode::kExact;
  r.plant = plants->describe();
  r.period = plants->period();
  if ((o.latency > 0.0 || o.latency_scale > 0.0) && !on_database && !o.grow)
    return simulate_refused(std::move(r), 2,
                            "--latency and --latency-scale need --database or --grow", true);
  FlightOptions flight;
  flight.settle_time = 0.0;
  flight.feedforward = cfg.project.problem.feedforward;
  TrajectorySource src;
  src.count = 1;
  src.make = [traj](int) -> std::unique_ptr<Trajectory> {
    // The shared trajectory is immutable; wrap it for the single flight.
    struct View final : Trajectory {
      std::shared_ptr<const Trajectory> t;
      ReferenceSample sample(double s) const override { return t->sample(s); }
      double duration() const override { return t->duration(); }
    };
    auto v = std::make_unique<View>();
    v->t = traj;
    return v;
  };
  src.describe = [described](int) { return described; };
  if (o.grow) return fly_growing(o, cfg, *plants, src, flight, std::move(r));
  if (!on_database) {
    DatabaseData base = database_data(cfg.project.vehicle, cfg.project.problem);
    ExperienceFlier flier(base);
    const auto plant = plants->make(mix_stream(o.seed, 0));
    r.exact = flier.fly(*traj, *plant, flight, mix_stream(o.seed, 0));
    for (const auto& t : r.exact.content.tables) r.active_sets += static_cast<long>(t.entries());
    r.exit_code = r.exact.qp_failures == 0 ? 0 : 1;
    return r;
  }
  std::shared_ptr<const Database> db = o.flown;
  if (!db) {
    const io::LoadResult loaded = io::read_artifact(o.database);
    if (!loaded.ok) return simulate_refused(std::move(r), 2, loaded.error);
    std::string error;
    db = Database::create(loaded.databases.front(), &error);
    if (!db) return simulate_refused(std::move(r), 2, o.database + ": " + error);
  }
  EvaluationOptions eo;
  eo.flight = flight;
  eo.seed = o.seed;
  eo.latency = LatencyModel{o.latency, o.latency_scale};
  r.evaluation = evaluate_database(*db, src, *plants, eo, &r.logs);
  return r;
}

}  // namespace epc::compiler
