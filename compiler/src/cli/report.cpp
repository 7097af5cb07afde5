// `epc report DB.h5 --eval EVAL -o DIR [--config CONFIG.yaml] [--strategy NAME]`: replays an
// evaluation set in the closed-loop simulator under the frozen database (an outer-loop or a
// full-state one; a cascaded artifact's outer database over its inner one) and writes
// DIR/report.json (schema/report_v1.md), per-tick logs DIR/ticks/*.csv and, through
// scripts/report_html.py, DIR/report.html with its figures.
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "commands.hpp"
#include "epc/compiler/actuators.hpp"
#include "epc/compiler/explore/build_config.hpp"
#include "epc/compiler/explore/cascaded_plants.hpp"
#include "epc/compiler/explore/replay.hpp"
#include "epc/compiler/random_stream.hpp"
#include "epc/compiler/report/figures.hpp"
#include "epc/compiler/report/miss_summary.hpp"
#include "epc/compiler/trajectory_csv.hpp"
#include "epc/db/builder.hpp"
#include "epc/db/problem_hash.hpp"
#include "epc/io/artifact.hpp"
#include "epc/io/output_file.hpp"
#include "options.hpp"
#include "report_io.hpp"
#include "timestamp.hpp"

namespace epc::cli {
namespace {

namespace fs = std::filesystem;
using namespace epc::compiler;

struct ReportOptions {
  std::string database;
  std::string eval;
  std::string output;
  std::string config;
  std::string strategy = "markov";
  std::string compare;           // a second artifact
  std::string compare_strategy;  // or a second strategy
  std::string name;  // database inside the artifact (default: the first outer or full-state one)
  int threads = 1;
  bool no_figures = false;
  // Growth in flight (Alg. 1, compiler::replay_growing): every run grows from the artifact's
  // controllers, or from none with from_empty.
  bool grow = false, from_empty = false;
  long max_controllers = 0;
  double add_latency = 0.0;
  std::string save_grown;
  double latency = 0.0, latency_scale = 0.0;  // the compute-latency model (replay.hpp)
};
ReportOptions g_report;

bool parse_strategy(const std::string& s, QueryOptions& q) {
  if (s == "markov") {
    q.order = QueryOrder::kMarkov;
    q.form = LawForm::kCompact;
  } else if (s == "scan") {
    q.order = QueryOrder::kImportanceScan;
    q.form = LawForm::kCompact;
  } else if (s == "last-use") {
    q.order = QueryOrder::kLastUse;
    q.form = LawForm::kCompact;
  } else if (s == "eform") {
    q.order = QueryOrder::kMarkov;
    q.form = LawForm::kEForm;
  } else if (s == "uncached") {
    q.order = QueryOrder::kMarkov;
    q.form = LawForm::kUncached;
  } else {
    return false;
  }
  return true;
}

/// The evaluation set: an evaluation YAML, one CSV, or a folder of CSVs (sorted by name).
EvaluationConfig load_eval(const std::string& path) {
  FlightOptions flight;
  flight.settle_time = 1.0;
  if (fs::is_directory(path)) {
    EvaluationConfig e;
    e.file = path;
    e.flight = flight;
    const std::vector<std::string> files = csv_files_in(path, "--eval");
    TrajectoryFamilySpec spec;
    spec.kind = TrajectoryKind::kCsv;
    spec.count = static_cast<int>(files.size());
    spec.files = files;
    e.trajectories.emplace_back(spec);
    return e;
  }
  const std::string ext = fs::path(path).extension().string();
  if (ext == ".csv") {
    EvaluationConfig e;
    e.file = path;
    e.flight = flight;
    CsvTrajectory::load(path);  // errors name the line and column now, not mid-replay
    TrajectoryFamilySpec spec;
    spec.kind = TrajectoryKind::kCsv;
    spec.count = 1;
    spec.files = {path};
    e.trajectories.emplace_back(spec);
    return e;
  }
  return load_evaluation_config(path, flight);
}

struct Run {
  std::string label;
  std::string artifact;
  std::string strategy;
  std::vector<TrajectoryLog> logs;
  ReportFigures total;
  long controllers = 0;
  std::unique_ptr<Database> db;
  std::shared_ptr<const Database> inner;  // a cascaded artifact's attitude loop, or none
  std::shared_ptr<InnerLoopRecord> inner_record;
  std::string growth_json;  // empty: a frozen run
};

// report.json's `growth` of a run grown in flight (schema/report_v1.md).
std::string growth_json(const ReportOptions& o, const GrowthReplay& g) {
  long half = 0, half_hits = 0;
  double worst_half = 1.0;
  for (const TrajectoryLog& log : g.logs) {
    long n = 0, h = 0;
    for (std::size_t k = log.ticks() / 2; k < log.ticks(); ++k) {
      ++n;
      h += log.status[k] == static_cast<int>(QueryStatus::kDatabase);
    }
    half += n;
    half_hits += h;
    if (n > 0) worst_half = std::min(worst_half, static_cast<double>(h) / static_cast<double>(n));
  }
  char buf[640];
  std::snprintf(
      buf, sizeof buf,
      "{\"from\": \"%s\", \"max_controllers\": %ld, \"add_latency_s\": %.17g, "
      "\"controllers_added\": %llu, \"controllers_evicted\": %llu, "
      "\"misses_solved\": %llu, \"solve_failures\": %llu, "
      "\"second_half_coverage\": %.17g, \"worst_second_half_coverage\": %.17g, "
      "\"worker_us_per_miss\": %.6g, \"worker_us_per_snapshot\": %.6g, "
      "\"controllers_after\": [",
      o.from_empty ? "empty" : "artifact", o.max_controllers, o.add_latency,
      static_cast<unsigned long long>(g.statistics.controllers_added),
      static_cast<unsigned long long>(g.statistics.controllers_evicted),
      static_cast<unsigned long long>(g.statistics.misses_solved),
      static_cast<unsigned long long>(g.statistics.solve_failures),
      half ? static_cast<double>(half_hits) / static_cast<double>(half) : 0.0,
      g.logs.empty() ? 0.0 : worst_half,
      1e-3 * static_cast<double>(g.statistics.solve_ns) /
          static_cast<double>(std::max<std::uint64_t>(1, g.statistics.misses_solved)),
      1e-3 * static_cast<double>(g.statistics.publish_ns) /
          static_cast<double>(std::max<std::uint64_t>(1, g.statistics.snapshots_published)));
  std::string s = buf;
  for (std::size_t i = 0; i < g.controllers_after.size(); ++i)
    s += (i ? ", " : "") + std::to_string(g.controllers_after[i]);
  return s + "]}";
}

int run_report(const ReportOptions& o) {
  if (!o.grow &&
      (o.from_empty || o.max_controllers > 0 || o.add_latency > 0.0 || !o.save_grown.empty())) {
    std::fprintf(stderr,
                 "epc report: --from-empty, --max-controllers, --add-latency and --save-grown "
                 "need --grow\n");
    return 2;
  }
  if (!o.save_grown.empty()) {
    if (const std::string bad =
            io::check_output_path(o.save_grown, {o.database, o.eval, o.config, o.compare});
        !bad.empty()) {
      std::fprintf(stderr, "epc report: --save-grown %s\n", bad.c_str());
      return 2;
    }
  }
  QueryOptions query;
  if (!parse_strategy(o.strategy, query)) {
    std::fprintf(stderr,
                 "epc report: --strategy '%s': expected markov, scan, last-use, eform or "
                 "uncached\n",
                 o.strategy.c_str());
    return 2;
  }
  QueryOptions query2 = query;
  if (!o.compare_strategy.empty() && !parse_strategy(o.compare_strategy, query2)) {
    std::fprintf(stderr,
                 "epc report: --compare-strategy '%s': expected markov, scan, last-use, eform or "
                 "uncached\n",
                 o.compare_strategy.c_str());
    return 2;
  }
  if (o.grow && (query.form == LawForm::kEForm || query2.form == LawForm::kEForm)) {
    // The snapshots a growth publishes carry no E-matrix cache (DatabaseOptions::eform_cache).
    std::fprintf(stderr,
                 "epc report: --grow: strategy eform is not available while growing (markov, "
                 "scan, last-use or uncached)\n");
    return 2;
  }
  // The report folder before the replay: a file of its name, a missing parent folder or an
  // input in its place would otherwise be found after all the flights.
  if (const std::string bad = io::check_output_path(
          o.output, {o.database, o.eval, o.config, o.compare}, io::OutputKind::kFolder);
      !bad.empty()) {
    std::fprintf(stderr, "epc report: -o %s\n", bad.c_str());
    return 2;
  }
  EvaluationConfig eval;
  try {
    eval = load_eval(o.eval);
  } catch (const CsvError& e) {
    std::fprintf(stderr, "epc report: --eval: %s\n", e.what());
    return 2;
  }

  auto load = [&](const std::string& file, bool eform, Run& run) -> bool {
    const io::LoadResult r = io::read_artifact(file);
    if (!r.ok) {
      std::fprintf(stderr, "epc report: %s\n", r.error.c_str());
      return false;
    }
    const ReportSelection pick = select_report_databases(r.databases, o.name);
    if (!pick.error.empty()) {
      std::fprintf(stderr, "epc report: %s: %s\n", file.c_str(), pick.error.c_str());
      return false;
    }
    if (!pick.note.empty())
      std::fprintf(stderr, "epc report: note: %s: %s\n", file.c_str(), pick.note.c_str());
    const DatabaseData& subject = r.databases[static_cast<std::size_t>(pick.subject)];
    if (pick.inner >= 0) {
      const DatabaseData& inner = r.databases[static_cast<std::size_t>(pick.inner)];
      std::string error;
      run.inner = Database::create(inner, &error);
      if (!run.inner) {
        std::fprintf(stderr, "epc report: %s: inner database '%s': %s\n", file.c_str(),
                     inner.name.c_str(), error.c_str());
        return false;
      }
    }
    DatabaseOptions dopt;
    dopt.eform_cache = eform;
    std::string error;
    run.db = Database::create(subject, &error, dopt);
    if (!run.db) {
      std::fprintf(stderr, "epc report: %s: %s\n", file.c_str(), error.c_str());
      return false;
    }
    run.artifact = file;
    run.controllers = 0;
    for (const auto& t : subject.tables) run.controllers += static_cast<long>(t.entries());
    return true;
  };

  std::vector<Run> runs(1);
  const bool compare = !o.compare.empty() || !o.compare_strategy.empty();
  if (compare) runs.resize(2);
  const bool eform = query.form == LawForm::kEForm || query2.form == LawForm::kEForm;
  if (!load(o.database, eform, runs[0])) return 2;
  runs[0].strategy = o.strategy;
  if (compare) {
    if (!load(o.compare.empty() ? o.database : o.compare, eform, runs[1])) return 2;
    runs[1].strategy = o.compare_strategy.empty() ? o.strategy : o.compare_strategy;
    if (runs[1].db->data().model != runs[0].db->data().model) {
      std::fprintf(stderr,
                   "epc report: --compare: %s holds a %s database, %s a %s one: the same "
                   "flights cannot fly both\n",
                   runs[0].artifact.c_str(), runs[0].db->data().model.c_str(),
                   runs[1].artifact.c_str(), runs[1].db->data().model.c_str());
      return 2;
    }
  }

  // The plant: the config's vehicle and simulator, or the vehicle stored in the artifact
  // flown through the plant the database was explored with.
  const DatabaseData& data = runs[0].db->data();
  VehicleConfig vehicle;
  PlantConfig plant;
  std::string plant_source;
  if (!o.config.empty()) {
    const BuildConfig cfg = load_build_config(o.config);
    vehicle = cfg.project.vehicle;
    plant = cfg.plant;
    plant_source = "config " + o.config;
    const DatabaseData mine = database_data(cfg.project.vehicle, cfg.project.problem);
    if (problem_hash(mine) != problem_hash(data))
      std::fprintf(stderr,
                   "epc report: note: %s describes another vehicle or problem than %s: the "
                   "report measures the database under that model mismatch\n",
                   o.config.c_str(), o.database.c_str());
  } else {
    vehicle.name = data.vehicle_name;
    vehicle.params = data.vehicle;
    vehicle.actuators = default_actuators(data.vehicle);
    plant = recorded_plant(data);
    plant_source = "artifact (vehicle " + data.vehicle_name + ")";
  }
  // Each run's plants: the model's, or for a cascaded run the rigid body with that run's inner
  // database as the attitude loop.
  std::vector<std::shared_ptr<PlantFactory>> plants(runs.size());
  try {
    for (std::size_t r = 0; r < runs.size(); ++r) {
      if (runs[r].inner) {
        const CascadedPlants cp =
            cascaded_plants(plant, vehicle, runs[r].inner,
                            inner_database_options(recorded_feedforward(runs[r].db->data())));
        plants[r] = cp.plants;
        runs[r].inner_record = cp.inner;
      } else {
        plants[r] = make_plants(plant, vehicle, data.model);
      }
    }
  } catch (const std::invalid_argument& e) {
    std::fprintf(stderr, "epc report: %s: %s\n", plant_source.c_str(), e.what());
    return 2;
  }
  const TrajectorySource source = interleave(eval.trajectories);

  for (std::size_t r = 0; r < runs.size(); ++r) {
    ReplayOptions ro;
    ro.flight = eval.flight;
    ro.flight.feedforward = recorded_feedforward(runs[r].db->data());
    ro.seed = eval.seed;
    ro.query = r == 0 ? query : query2;
    ro.threads = o.threads;
    ro.explain_misses = !o.grow;
    ro.latency = LatencyModel{o.latency, o.latency_scale};
    if (o.grow) {
      // Alg. 1: misses fly the intermediate soft QP (eq. 2.37) while the worker adds the
      // controller; the report then describes the grown database.
      ro.query.miss = MissPolicy::kSoftFallback;
      // A growing database has no settled transition statistics to derive a Markov budget
      // from, and past a budget a block would fly the intermediate control although the
      // controller is stored: the checks run to the end of the table, as in Alg. 1.
      ro.query.candidate_budget = 0;
      ro.query.cold_budget = 0;
      DatabaseData initial = runs[r].db->data();
      if (o.from_empty) initial = DatabaseBuilder(std::move(initial)).finish();
      GrowthOptions g;
      g.max_controllers = static_cast<std::size_t>(o.max_controllers);
      g.add_latency = o.add_latency;
      GrowthReplay grown;
      try {
        grown = replay_growing(std::move(initial), source, *plants[r], ro, g);
      } catch (const std::exception& e) {
        std::fprintf(stderr, "epc report: --grow: %s\n", e.what());
        return 2;
      }
      runs[r].growth_json = growth_json(o, grown);
      runs[r].logs = std::move(grown.logs);
      record_candidate_budgets(grown.grown);
      if (r == 0 && !o.save_grown.empty()) {
        io::WriteOptions wo;
        wo.created_utc = fixed_timestamp();
        std::string error;
        if (!io::write_artifact(o.save_grown, {grown.grown}, &error, wo)) {
          std::fprintf(stderr, "epc report: --save-grown %s: %s\n", o.save_grown.c_str(),
                       error.c_str());
          return 1;
        }
      }
      std::string error;
      DatabaseOptions dopt;
      dopt.eform_cache = eform;
      runs[r].controllers = 0;
      for (const auto& t : grown.grown.tables)
        runs[r].controllers += static_cast<long>(t.entries());
      runs[r].db = Database::create(std::move(grown.grown), &error, dopt);
      if (!runs[r].db) {
        std::fprintf(stderr, "epc report: --grow: the grown database: %s\n", error.c_str());
        return 1;
      }
    } else {
      runs[r].logs = replay(*runs[r].db, source, *plants[r], ro);
    }
    runs[r].total = figures_of(runs[r].logs, "total");
    runs[r].label = fs::path(runs[r].artifact).filename().string() + " / " + runs[r].strategy;
  }

  // Everything is made in a temporary folder beside the output and moved into place at
  // the end: a failure (a full disk) leaves no partial report.
  io::OutputFolder folder(o.output);
  std::string error;
  if (error = folder.open(); !error.empty()) {
    std::fprintf(stderr, "epc report: %s\n", error.c_str());
    return 1;
  }
  ReportContext ctx;
  ctx.eval = eval.file;
  ctx.plant = plants[0]->describe() + " from the " + plant_source;
  for (Run& r : runs) {
    RunSummary s;
    if (r.inner) {
      s.inner_db = r.inner.get();
      s.inner_total = r.inner_record->total();
      for (std::size_t i = 0; i < r.logs.size(); ++i)
        s.inner_trajectories.push_back(
            r.inner_record->of_stream(mix_stream(eval.seed, static_cast<std::uint64_t>(i))));
    }
    s.label = r.label;
    s.artifact = r.artifact;
    s.strategy = r.strategy;
    s.controllers = r.controllers;
    s.db = r.db.get();
    s.logs = &r.logs;
    s.total = r.total;
    s.growth_json = r.growth_json;
    ctx.runs.push_back(std::move(s));
  }
  if (!write_report(folder.temp_path(), ctx, &error)) {
    // The file inside the report (ticks/run0_000.csv), not the temporary folder's name.
    const std::string prefix = folder.temp_path() + "/";
    if (error.compare(0, prefix.size(), prefix) == 0) error.erase(0, prefix.size());
    std::fprintf(stderr, "epc report: -o %s: nothing written: %s\n", o.output.c_str(),
                 error.c_str());
    return 1;
  }
  const ReportFigures& t = runs[0].total;
  std::printf("epc report: %s on %s (%zu trajectories) -> %s\n", o.database.c_str(),
              eval.file.c_str(), runs[0].logs.size(), o.output.c_str());
  for (const Run& r : runs)
    std::printf(
        "  %-32s coverage %.3f%%  fallback %ld  candidates mean %.2f p99 %.0f  "
        "latency median %.2f us p99 %.2f us\n",
        r.label.c_str(), 100.0 * r.total.coverage, r.total.fallback_calls, r.total.candidates.mean,
        r.total.candidates.p99, r.total.latency_us.median, r.total.latency_us.p99);
  for (const Run& r : runs) std::printf("  %s\n", budget_line(*r.db, r.total).c_str());
  for (const Run& r : runs)
    if (!r.growth_json.empty())
      std::printf("  %-32s grown in flight: %s\n", r.label.c_str(), r.growth_json.c_str());
  if (!o.save_grown.empty()) std::printf("  grown database %s\n", o.save_grown.c_str());
  for (const Run& r : runs) {
    if (!r.inner) continue;
    const InnerLoopCounts c = r.inner_record->total();
    std::printf("  %-32s inner '%s' coverage %.3f%%  (%ld of %ld inner queries, %ld fallback)\n",
                r.label.c_str(), r.inner->data().name.c_str(), 100.0 * c.coverage(), c.hits,
                c.ticks, c.fallbacks);
  }
  std::printf("  tracking MAE [m]  x %.4f y %.4f z %.4f   constraint violations %ld (worst %.3g)\n",
              t.tracking_mae_m[0], t.tracking_mae_m[1], t.tracking_mae_m[2],
              t.constraint_violations, t.worst_violation);
  {
    const MissAnalysis analysis(*runs[0].db, query.tolerances);
    std::printf("  %s\n", misses_line(analysis, runs[0].logs).c_str());
  }
  // Without figures, or when the figure script fails, the report.json and the logs are
  // still kept.
  const bool figures = !o.no_figures && render_html(folder.temp_path(), &error);
  if (!figures) fs::remove(fs::path(folder.temp_path()) / "report.html.tmp");
  if (const std::string e = folder.commit(); !e.empty()) {
    std::fprintf(stderr, "epc report: %s\n", e.c_str());
    return 1;
  }
  if (o.no_figures) return 0;
  if (!figures) {
    std::fprintf(stderr, "epc report: figures and report.html not made: %s\n", error.c_str());
    return 1;
  }
  std::printf("  %s\n", (fs::path(o.output) / "report.html").string().c_str());
  return 0;
}

}  // namespace

void register_report(CLI::App& app) {
  CLI::App* sub = app.add_subcommand(
      "report", "Replay an evaluation set under a database and report coverage and tracking");
  sub->add_option("database", g_report.database, "Artifact (HDF5)")
      ->required()
      ->check(CLI::ExistingFile);
  sub->add_option("--eval", g_report.eval,
                  "Evaluation-set YAML, one reference CSV, or a folder of CSVs")
      ->required()
      ->check(CLI::ExistingPath);
  sub->add_option("-o,--output", g_report.output, "Folder for report.json and report.html")
      ->required();
  sub->add_option("--config", g_report.config,
                  "Build config whose vehicle and simulator fly the replay (default: the "
                  "vehicle and plant stored in the artifact)")
      ->check(CLI::ExistingFile);
  sub->add_option("--strategy", g_report.strategy, "markov, scan, last-use, eform or uncached")
      ->capture_default_str();
  sub->add_option("--compare", g_report.compare, "A second artifact, side by side")
      ->check(CLI::ExistingFile);
  sub->add_option("--compare-strategy", g_report.compare_strategy,
                  "A second strategy on the same database, side by side");
  sub->add_option("--name", g_report.name,
                  "Database inside the artifact (default: the first outer-loop or full-state "
                  "one, over the artifact's inner-loop database when it has one)");
  sub->add_flag("--grow", g_report.grow,
                "Grow the database while the set is flown (Alg. 1), one flight after another");
  sub->add_flag("--from-empty", g_report.from_empty,
                "--grow: start from no controller (the artifact gives the problem and plant)");
  sub->add_option("--max-controllers", g_report.max_controllers,
                  "--grow: most entries per table; the least recently used go (0: unbounded)")
      ->check(IntegerIn(0, 2147483647));
  sub->add_option("--add-latency", g_report.add_latency,
                  "--grow: flight time [s] from a miss until its controller answers (0: the "
                  "next tick)")
      ->check(FiniteNumber(0, 3600, false));
  sub->add_option("--save-grown", g_report.save_grown, "--grow: write the grown database here");
  sub->add_option("--latency", g_report.latency,
                  "Compute latency [s]: each command reaches the plant this long after its tick "
                  "(rounded to the control period)")
      ->check(FiniteNumber(0, 10, false));
  sub->add_option("--latency-scale", g_report.latency_scale,
                  "Add this factor times the measured time of each tick's query to the latency")
      ->check(FiniteNumber(0, 1e9, false));
  sub->add_option("--threads", g_report.threads,
                  "Replay threads (1 keeps the latency figures undisturbed)")
      ->check(IntegerIn(1, 1024));
  sub->add_flag("--no-figures", g_report.no_figures, "Write report.json and the logs only");
  sub->callback([] { set_command([] { return run_report(g_report); }); });
}

}  // namespace epc::cli
