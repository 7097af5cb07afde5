// `epc simulate CONFIG.yaml`: one closed-loop flight along a circle or a back-and-forth
// line, under the exact MPC (the project's QP solver every tick) or under a database
// (--database: the runtime's query, as onboard), through the config's plant. It answers
// "what does the vehicle do on this reference", e.g. the velocity-bounded circle of report
// table 3.3.
#include <cmath>
#include <cstdio>
#include <memory>
#include <string>

#include "commands.hpp"
#include "epc/compiler/explore/build_config.hpp"
#include "epc/compiler/explore/evaluate.hpp"
#include "epc/compiler/explore/flight.hpp"
#include "epc/io/artifact.hpp"
#include "options.hpp"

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
};
SimulateOptions g_sim;

int run_simulate(const SimulateOptions& o) {
  using namespace epc::compiler;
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
      o.database.empty() ? "exact MPC" : "database", o.trajectory.c_str(),
      o.trajectory == "circle"
          ? ("r = " + std::to_string(o.radius) + " m, " + std::to_string(o.speed) + " m/s").c_str()
          : ("length " + std::to_string(o.length) + " m").c_str(),
      o.duration, 1.0 / plants->period());
  std::printf("  plant             %s\n", plants->describe().c_str());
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
  EvaluationOptions eo;
  eo.flight = flight;
  eo.seed = o.seed;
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
  sub->callback([] { set_command([] { return run_simulate(g_sim); }); });
}

}  // namespace epc::cli
