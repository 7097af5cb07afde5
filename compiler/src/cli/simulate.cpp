// `epc simulate CONFIG.yaml`: one closed-loop flight along a circle or a back-and-forth
// line, under the exact MPC (the project's QP solver every tick) or under a database
// (--database: the runtime's query, as onboard), through the config's plant. It answers
// "what does the vehicle do on this reference", e.g. the velocity-bounded circle of report
// table 3.3. With --grow the database grows while it flies (report Alg. 1): it starts empty
// (or as --database), misses fly the intermediate soft QP (eq. 2.37) while the worker solves
// the full QP (eq. 2.30) and adds the controller (compiler::replay_growing); --save-grown
// writes the result as an artifact. The flight is compiler::simulate()'s; this file parses and
// prints.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include "commands.hpp"
#include "epc/compiler/simulate/simulate.hpp"
#include "options.hpp"

namespace epc::cli {
namespace {

compiler::SimulateOptions g_sim;

void print_growth(const compiler::SimulateOptions& o, const compiler::SimulateResult& r) {
  const compiler::EvaluationResult& e = r.evaluation;
  const long half = r.second_half_ticks, half_hits = r.second_half_hits;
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
  if (o.anticipate > 0 || o.perturb > 0)
    std::printf(
        "  anticipation      %d prediction steps (%d solves each), %d estimate errors per miss:"
        " %llu of the added\n",
        o.anticipate, o.anticipate_substeps, o.perturb,
        static_cast<unsigned long long>(s.anticipated_added));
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
  if (r.saved) std::printf("  grown database    %s\n", o.save_grown.c_str());
}

void print_exact(const compiler::SimulateResult& r) {
  const compiler::FlightExperience& f = r.exact;
  std::printf("  ticks             %ld   QP failures %ld   QP iterations %ld\n", f.ticks,
              f.qp_failures, f.qp_iterations);
  std::printf("  active sets       %ld distinct (per block, mirrored folded)\n", r.active_sets);
  std::printf("  tracking rms [m]  %.4f\n",
              std::sqrt(f.tracking_sq_sum / static_cast<double>(f.ticks)));
  std::printf("  max |v| [m/s]     x %.4f  y %.4f  z %.4f\n", f.max_abs_velocity(0),
              f.max_abs_velocity(1), f.max_abs_velocity(2));
  std::printf("  saturated steps   %ld\n", f.saturated_steps);
}

void print_database(const compiler::SimulateResult& s) {
  const compiler::EvaluationResult& r = s.evaluation;
  std::printf("  queries           %ld   from the database %ld (%.3f%%)   fallback %ld\n",
              r.queries, r.hits, 100.0 * r.coverage(), r.fallbacks);
  std::printf("  candidates/hit    mean %.2f  p99 %.0f\n", r.mean_candidates(),
              r.candidates_quantile(0.99));
  std::printf("  tracking rms [m]  %.4f\n", r.tracking_rms);
  std::printf("  max |v| [m/s]     x %.4f  y %.4f  z %.4f\n", r.max_abs_velocity(0),
              r.max_abs_velocity(1), r.max_abs_velocity(2));
}

int run_simulate(const compiler::SimulateOptions& o) {
  using compiler::SimulateMode;
  const compiler::SimulateResult r = compiler::simulate(o);
  // What the flight is, once its plant is made: printed also when it is refused after that.
  if (r.started) {
    std::printf("epc simulate: %s, %s along a %s (%s), %.1f s at %.0f Hz\n", o.config.c_str(),
                o.grow               ? "a growing database"
                : o.database.empty() ? "exact MPC"
                                     : "database",
                o.trajectory.c_str(),
                o.trajectory == "circle" ? ("r = " + std::to_string(o.radius) + " m, " +
                                            std::to_string(o.speed) + " m/s")
                                               .c_str()
                                         : ("length " + std::to_string(o.length) + " m").c_str(),
                o.duration, 1.0 / r.period);
    std::printf("  plant             %s\n", r.plant.c_str());
    const bool latency = o.latency > 0.0 || o.latency_scale > 0.0;
    if (latency && (o.grow || !o.database.empty()))
      std::printf("  compute latency   %.4f s + %.4g x the measured tick, to the nearest period\n",
                  o.latency, o.latency_scale);
  }
  // Figures of a flight that was flown (exit 0, or 1: an exact flight with QP failures, a grown
  // database that could not be written, whose message follows them).
  if (r.started && r.exit_code != 2) {
    if (r.mode == SimulateMode::kGrowth)
      print_growth(o, r);
    else if (r.mode == SimulateMode::kExact)
      print_exact(r);
    else
      print_database(r);
  }
  if (!r.error.empty()) std::fprintf(stderr, "epc simulate: %s\n", r.error.c_str());
  return r.exit_code;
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
  add_anticipation_options(sub, g_sim.anticipate, g_sim.anticipate_substeps, g_sim.perturb,
                           g_sim.perturb_sigma);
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
