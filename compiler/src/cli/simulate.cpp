// `epc simulate CONFIG.yaml`: one closed-loop flight along a circle or a back-and-forth
// line, under the exact MPC (the project's QP solver every tick) or under a database
// (--database: the runtime's query, as onboard), through the config's plant. It answers
// "what does the vehicle do on this reference", e.g. the velocity-bounded circle of report
// table 3.3. With --grow the database grows while it flies (report Alg. 1): it starts empty
// (or as --database), misses fly the intermediate soft QP (eq. 2.37) while the worker solves
// the full QP (eq. 2.30) and adds the controller (compiler::replay_growing); --save-grown
// writes the result as an artifact.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>

#include "commands.hpp"
#include "epc/compiler/explore/build_config.hpp"
#include "epc/compiler/explore/evaluate.hpp"
#include "epc/compiler/explore/flight.hpp"
#include "epc/compiler/explore/replay.hpp"
#include "epc/compiler/random_stream.hpp"
#include "epc/db/builder.hpp"
#include "epc/io/artifact.hpp"
#include "options.hpp"
#include "timestamp.hpp"

namespace epc::cli {
namespace {

struct SimulateOptions {
  std::string config;
  std::string trajectory = "circle";
  double radius = 2.0;
  double speed = 2.5;
  double length = 4.0;
  double segment_time = 1.2;
  double duration = 20.0;
  std::string plant;  // empty: the config's
  std::string database;
  std::uint64_t seed = 0;
  bool grow = false;
  long max_controllers = 0;
  double add_latency = 0.0;
  std::string save_grown;
  std::string order = "last-use";
  double latency = 0.0, latency_scale = 0.0;  // the compute-latency model (replay.hpp)
};
SimulateOptions g_sim;

// The ticks of the second half of each flight and how many of them the database answered.
void second_half(const std::vector<compiler::TrajectoryLog>& logs, long& ticks, long& hits) {
  ticks = hits = 0;
  for (const compiler::TrajectoryLog& log : logs)
    for (std::size_t k = log.ticks() / 2; k < log.ticks(); ++k) {
      ++ticks;
      hits += log.status[k] == static_cast<int>(QueryStatus::kDatabase);
    }
}

int run_grow(const SimulateOptions& o, compiler::BuildConfig& cfg,
             const compiler::PlantFactory& plants, const compiler::TrajectorySource& src,
             const compiler::FlightOptions& flight) {
  using namespace epc::compiler;
  QueryOptions query;
  if (o.order == "last-use")
    query.order = QueryOrder::kLastUse;
  else if (o.order == "markov")
    query.order = QueryOrder::kMarkov;
  else if (o.order == "scan")
    query.order = QueryOrder::kImportanceScan;
  else {
    std::fprintf(stderr, "epc simulate: --order '%s': expected last-use, markov or scan\n",
                 o.order.c_str());
    return 2;
  }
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
    if (!loaded.ok) {
      std::fprintf(stderr, "epc simulate: %s\n", loaded.error.c_str());
      return 2;
    }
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
  GrowthReplay r;
  try {
    r = replay_growing(std::move(initial), src, plants, ro, g);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "epc simulate: %s\n", e.what());
    return 2;
  }
  const EvaluationResult e = evaluation_of(r.logs);
  long half = 0, half_hits = 0;
  second_half(r.logs, half, half_hits);
  const LearningStatistics& s = r.statistics;
  std::printf(
      "  growth            from %s, %s order, at most %s entries per table, "
      "add latency %.3f s\n",
      o.database.empty() ? "empty" : o.database.c_str(), o.order.c_str(),
      o.max_controllers > 0 ? std::to_string(o.max_controllers).c_str() : "unbounded",
      o.add_latency);
  std::printf("  queries           %ld   from the database %ld (%.3f%%)   intermediate %ld\n",
              e.queries, e.hits, 100.0 * e.coverage(), e.fallbacks + e.last_resort);
  std::printf("  second half       %ld of %ld from the database (%.3f%%)\n", half_hits, half,
              half ? 100.0 * static_cast<double>(half_hits) / static_cast<double>(half) : 0.0);
  std::printf("  controllers       %ld stored (oriented)   added %llu   evicted %llu\n",
              r.controllers_after.empty() ? 0L : r.controllers_after.back(),
              static_cast<unsigned long long>(s.controllers_added),
              static_cast<unsigned long long>(s.controllers_evicted));
  std::printf("  worker            misses solved %llu   QP failures %llu   dropped %llu\n",
              static_cast<unsigned long long>(s.misses_solved),
              static_cast<unsigned long long>(s.solve_failures),
              static_cast<unsigned long long>(s.misses_dropped));
  const double solves = static_cast<double>(std::max<std::uint64_t>(1, s.misses_solved));
  const double snaps = static_cast<double>(std::max<std::uint64_t>(1, s.snapshots_published));
  std::printf(
      "  worker time       %.1f us per miss (exact QP, fold in)   %.1f us per snapshot "
      "(%llu)\n",
      1e-3 * static_cast<double>(s.solve_ns) / solves,
      1e-3 * static_cast<double>(s.publish_ns) / snaps,
      static_cast<unsigned long long>(s.snapshots_published));
  std::printf("  tracking rms [m]  %.4f\n", e.tracking_rms);
  std::printf("  max |v| [m/s]     x %.4f  y %.4f  z %.4f\n", e.max_abs_velocity(0),
              e.max_abs_velocity(1), e.max_abs_velocity(2));
  if (!o.save_grown.empty()) {
    DatabaseData grown = std::move(r.grown);
    record_candidate_budgets(grown);
    std::string error;
    io::WriteOptions wo;
    wo.created_utc = fixed_timestamp();
    if (!io::write_artifact(o.save_grown, {grown}, &error, wo)) {
      std::fprintf(stderr, "epc simulate: --save-grown %s: %s\n", o.save_grown.c_str(),
                   error.c_str());
      return 1;
    }
    std::printf("  grown database    %s\n", o.save_grown.c_str());
  }
  return 0;
}

int run_simulate(const SimulateOptions& o) {
  using namespace epc::compiler;
  if (!o.grow && (o.max_controllers > 0 || !o.save_grown.empty() || o.add_latency > 0.0)) {
    std::fprintf(stderr,
                 "epc simulate: --max-controllers, --add-latency and --save-grown need --grow\n");
    return 2;
  }
  if (!o.save_grown.empty()) {
    const std::filesystem::path dir = std::filesystem::path(o.save_grown).parent_path();
    if (!dir.empty() && !std::filesystem::is_directory(dir)) {
      std::fprintf(stderr, "epc simulate: --save-grown %s: no directory %s\n", o.save_grown.c_str(),
                   dir.string().c_str());
      return 2;
    }
  }
  BuildConfig cfg = load_build_config(o.config);
  if (!o.plant.empty()) {
    if (o.plant != "rigid_body" && o.plant != "double_integrator") {
      std::fprintf(stderr, "epc simulate: --plant: expected rigid_body or double_integrator\n");
      return 2;
    }
    cfg.plant.kind = o.plant;
  }
  const auto plants = make_plants(cfg);
  std::shared_ptr<Trajectory> traj;
  if (o.trajectory == "circle") {
    traj = std::make_shared<CircleTrajectory>(o.radius, o.speed, 1.0, o.duration);
  } else if (o.trajectory == "line") {
    traj = std::make_shared<BackAndForthLine>(Vec3(0, 0, 1), Vec3(o.length, 0, 0), o.segment_time,
                                              o.duration);
  } else {
    std::fprintf(stderr, "epc simulate: --trajectory: expected 'circle' or 'line', got '%s'\n",
                 o.trajectory.c_str());
    return 2;
  }
  FlightOptions flight;
  flight.settle_time = 0.0;
  flight.feedforward = cfg.project.problem.feedforward;
  std::printf(
      "epc simulate: %s, %s along a %s (%s), %.1f s at %.0f Hz\n", o.config.c_str(),
      o.grow               ? "a growing database"
      : o.database.empty() ? "exact MPC"
                           : "database",
      o.trajectory.c_str(),
      o.trajectory == "circle"
          ? ("r = " + std::to_string(o.radius) + " m, " + std::to_string(o.speed) + " m/s").c_str()
          : ("length " + std::to_string(o.length) + " m").c_str(),
      o.duration, 1.0 / plants->period());
  std::printf("  plant             %s\n", plants->describe().c_str());
  if (o.latency > 0.0 || o.latency_scale > 0.0) {
    if (o.database.empty() && !o.grow) {
      std::fprintf(stderr,
                   "epc simulate: --latency and --latency-scale need --database or --grow\n");
      return 2;
    }
    std::printf("  compute latency   %.4f s + %.4g x the measured tick, to the nearest period\n",
                o.latency, o.latency_scale);
  }
  TrajectorySource src;
  src.count = 1;
  src.make = [traj](int) -> std::unique_ptr<Trajectory> {
    // The shared trajectory is immutable; wrap it for the single flight.
    struct View final : Trajectory {
      std::shared_ptr<Trajectory> t;
      ReferenceSample sample(double s) const override { return t->sample(s); }
      double duration() const override { return t->duration(); }
    };
    auto v = std::make_unique<View>();
    v->t = traj;
    return v;
  };
  src.describe = [o](int) { return o.trajectory; };
  if (o.grow) return run_grow(o, cfg, *plants, src, flight);
  if (o.database.empty()) {
    DatabaseData base = database_data(cfg.project.vehicle, cfg.project.problem);
    ExperienceFlier flier(base);
    const auto plant = plants->make(mix_stream(o.seed, 0));
    const FlightExperience f = flier.fly(*traj, *plant, flight, mix_stream(o.seed, 0));
    std::printf("  ticks             %ld   QP failures %ld   QP iterations %ld\n", f.ticks,
                f.qp_failures, f.qp_iterations);
    long sets = 0;
    for (const auto& t : f.content.tables) sets += static_cast<long>(t.entries());
    std::printf("  active sets       %ld distinct (per block, mirrored folded)\n", sets);
    std::printf("  tracking rms [m]  %.4f\n",
                std::sqrt(f.tracking_sq_sum / static_cast<double>(f.ticks)));
    std::printf("  max |v| [m/s]     x %.4f  y %.4f  z %.4f\n", f.max_abs_velocity(0),
                f.max_abs_velocity(1), f.max_abs_velocity(2));
    std::printf("  saturated steps   %ld\n", f.saturated_steps);
    return f.qp_failures == 0 ? 0 : 1;
  }
  const io::LoadResult loaded = io::read_artifact(o.database);
  if (!loaded.ok) {
    std::fprintf(stderr, "epc simulate: %s\n", loaded.error.c_str());
    return 2;
  }
  std::string error;
  const auto db = Database::create(loaded.databases.front(), &error);
  if (!db) {
    std::fprintf(stderr, "epc simulate: %s: %s\n", o.database.c_str(), error.c_str());
    return 2;
  }
  EvaluationOptions eo;
  eo.flight = flight;
  eo.seed = o.seed;
  eo.latency = LatencyModel{o.latency, o.latency_scale};
  const EvaluationResult r = evaluate_database(*db, src, *plants, eo);
  std::printf("  queries           %ld   from the database %ld (%.3f%%)   fallback %ld\n",
              r.queries, r.hits, 100.0 * r.coverage(), r.fallbacks);
  std::printf("  candidates/hit    mean %.2f  p99 %.0f\n", r.mean_candidates(),
              r.candidates_quantile(0.99));
  std::printf("  tracking rms [m]  %.4f\n", r.tracking_rms);
  std::printf("  max |v| [m/s]     x %.4f  y %.4f  z %.4f\n", r.max_abs_velocity(0),
              r.max_abs_velocity(1), r.max_abs_velocity(2));
  return 0;
}

}  // namespace

void register_simulate(CLI::App& app) {
  CLI::App* sub = app.add_subcommand(
      "simulate", "Fly one reference in closed loop under the exact MPC or a database");
  sub->add_option("config", g_sim.config, "Build config (vehicle, problem, exploration)")
      ->required()
      ->check(CLI::ExistingFile);
  sub->add_option("--trajectory", g_sim.trajectory, "circle or line")->capture_default_str();
  sub->add_option("--radius", g_sim.radius, "Circle radius [m]")->check(FiniteNumber(0, 1e4, true));
  sub->add_option("--speed", g_sim.speed, "Circle speed [m/s]")->check(FiniteNumber(0, 100, true));
  sub->add_option("--length", g_sim.length, "Line length [m]")->check(FiniteNumber(0, 1e4, true));
  sub->add_option("--segment-time", g_sim.segment_time, "Line: time per leg [s]")
      ->check(FiniteNumber(0, 3600, true));
  sub->add_option("--duration", g_sim.duration, "Flight time [s]")
      ->check(FiniteNumber(0, 3600, true));
  sub->add_option("--plant", g_sim.plant,
                  "rigid_body or double_integrator (default: the config's simulator)");
  sub->add_option("--database", g_sim.database, "Fly under this artifact's first database")
      ->check(CLI::ExistingFile);
  sub->add_option("--seed", g_sim.seed, "Seed of the estimate noise")
      ->check(Uint64Decimal())
      ->capture_default_str();
  sub->add_flag("--grow", g_sim.grow,
                "Grow the database in flight (Alg. 1): from empty, or from --database");
  sub->add_option("--max-controllers", g_sim.max_controllers,
                  "--grow: most entries per table; the least recently used go (0: unbounded)")
      ->check(IntegerIn(0, 2147483647));
  sub->add_option("--add-latency", g_sim.add_latency,
                  "--grow: flight time [s] from a miss until its controller answers (0: the "
                  "next tick)")
      ->check(FiniteNumber(0, 3600, false));
  sub->add_option("--order", g_sim.order, "--grow: query order, last-use (Alg. 1), markov or scan")
      ->capture_default_str();
  sub->add_option("--save-grown", g_sim.save_grown, "--grow: write the grown database here");
  sub->add_option("--latency", g_sim.latency,
                  "Compute latency [s]: each command reaches the plant this long after its tick "
                  "(rounded to the control period)")
      ->check(FiniteNumber(0, 10, false));
  sub->add_option("--latency-scale", g_sim.latency_scale,
                  "Add this factor times the measured time of each tick's query to the latency")
      ->check(FiniteNumber(0, 1e9, false));
  sub->callback([] { set_command([] { return run_simulate(g_sim); }); });
}

}  // namespace epc::cli
