// compiler::report_artifact(): the whole of `epc report`, for every front end.
#include "epc/compiler/report/report.hpp"

#include <algorithm>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "epc/compiler/actuators.hpp"
#include "epc/compiler/explore/build_config.hpp"
#include "epc/compiler/explore/miss_analysis.hpp"
#include "epc/compiler/random_stream.hpp"
#include "epc/compiler/report/miss_summary.hpp"
#include "epc/compiler/report/report_files.hpp"
#include "epc/compiler/timestamp.hpp"
#include "epc/compiler/trajectory_csv.hpp"
#include "epc/db/builder.hpp"
#include "epc/db/problem_hash.hpp"
#include "epc/io/artifact.hpp"
#include "epc/io/output_file.hpp"

namespace epc::compiler {
namespace {

namespace fs = std::filesystem;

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
  char buf[768];
  std::snprintf(
      buf, sizeof buf,
      "{\"from\": \"%s\", \"max_controllers\": %ld, \"add_latency_s\": %.17g, "
      "\"controllers_added\": %llu, \"controllers_evicted\": %llu, "
      "\"misses_solved\": %llu, \"solve_failures\": %llu, "
      "\"second_half_coverage\": %.17g, \"worst_second_half_coverage\": %.17g, "
      "\"worker_us_per_miss\": %.6g, \"worker_us_per_snapshot\": %.6g, "
      "\"anticipate\": %d, \"anticipate_substeps\": %d, \"perturb\": %d, "
      "\"anticipated_added\": %llu, "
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
          static_cast<double>(std::max<std::uint64_t>(1, g.statistics.snapshots_published)),
      o.anticipate, o.anticipate_substeps, o.perturb,
      static_cast<unsigned long long>(g.statistics.anticipated_added));
  std::string s = buf;
  for (std::size_t i = 0; i < g.controllers_after.size(); ++i)
    s += (i ? ", " : "") + std::to_string(g.controllers_after[i]);
  return s + "]}";
}

long entries_of(const DatabaseData& d) {
  long n = 0;
  for (const auto& t : d.tables) n += static_cast<long>(t.entries());
  return n;
}

// The work of report_artifact, with the result being filled in as it goes.
class Report {
 public:
  explicit Report(const ReportOptions& o) : o_(o) {}

  ReportResult run() {
    if (!check_options()) return std::move(r_);
    EvaluationConfig eval;
    try {
      eval = load_eval(o_.eval);
    } catch (const CsvError& e) {
      fail(2, std::string("--eval: ") + e.what());
      return std::move(r_);
    }
    r_.evaluation = eval.file;
    r_.seed = eval.seed;
    if (!load_runs()) return std::move(r_);
    std::vector<std::shared_ptr<PlantFactory>> plants;
    if (!make_run_plants(plants)) return std::move(r_);
    const TrajectorySource source = interleave(eval.trajectories);
    for (std::size_t k = 0; k < r_.runs.size(); ++k)
      if (!fly(k, eval, source, *plants[k])) return std::move(r_);
    const MissAnalysis analysis(*r_.runs[0].db, r_.query.tolerances);
    r_.misses_line = misses_line(analysis, r_.runs[0].logs);
    if (o_.output.empty()) {
      r_.written = true;
      return std::move(r_);
    }
    write();
    return std::move(r_);
  }

 private:
  void note(const std::string& text) {
    r_.notes.push_back(text);
    if (o_.note) o_.note(text);
  }
  bool fail(int code, std::string error, bool usage = false) {
    r_.exit_code = code;
    r_.error = std::move(error);
    r_.usage = usage;
    return false;
  }

  bool check_options() {
    const ReportOptions& o = o_;
    if (!o.grow && (o.from_empty || o.max_controllers > 0 || o.add_latency > 0.0 ||
                    !o.save_grown.empty() || o.anticipate > 0 || o.perturb > 0))
      return fail(2,
                  "--from-empty, --max-controllers, --add-latency, --save-grown, --anticipate and "
                  "--perturb need --grow",
                  true);
    if (!o.save_grown.empty())
      if (const std::string bad =
              io::check_output_path(o.save_grown, {o.database, o.eval, o.config, o.compare});
          !bad.empty())
        return fail(2, "--save-grown " + bad);
    if (!parse_report_strategy(o.strategy, r_.query))
      return fail(
          2, "--strategy '" + o.strategy + "': expected markov, scan, last-use, eform or uncached",
          true);
    query2_ = r_.query;
    if (!o.compare_strategy.empty() && !parse_report_strategy(o.compare_strategy, query2_))
      return fail(2,
                  "--compare-strategy '" + o.compare_strategy +
                      "': expected markov, scan, last-use, eform or uncached",
                  true);
    eform_ = r_.query.form == LawForm::kEForm || query2_.form == LawForm::kEForm;
    // The snapshots a growth publishes carry no E-matrix cache (DatabaseOptions::eform_cache).
    if (o.grow && eform_)
      return fail(2,
                  "--grow: strategy eform is not available while growing (markov, scan, "
                  "last-use or uncached)",
                  true);
    // The report folder before the replay: a file of its name, a missing parent folder or an
    // input in its place would otherwise be found after all the flights.
    if (!o.output.empty())
      if (const std::string bad = io::check_output_path(
              o.output, {o.database, o.eval, o.config, o.compare}, io::OutputKind::kFolder);
          !bad.empty())
        return fail(2, "-o " + bad);
    return true;
  }

  bool load(const std::string& file, ReportRun& run) {
    const io::LoadResult r = io::read_artifact(file);
    if (!r.ok) return fail(2, r.error);
    const ReportSelection pick = select_report_databases(r.databases, o_.name);
    if (!pick.error.empty()) return fail(2, file + ": " + pick.error);
    if (!pick.note.empty()) note("note: " + file + ": " + pick.note);
    const DatabaseData& subject = r.databases[static_cast<std::size_t>(pick.subject)];
    if (pick.inner >= 0) {
      const DatabaseData& inner = r.databases[static_cast<std::size_t>(pick.inner)];
      std::string error;
      run.inner = Database::create(inner, &error);
      if (!run.inner) return fail(2, file + ": inner database '" + inner.name + "': " + error);
    }
    DatabaseOptions dopt;
    dopt.eform_cache = eform_;
    std::string error;
    std::unique_ptr<Database> db = Database::create(subject, &error, dopt);
    if (!db) return fail(2, file + ": " + error);
    run.db = std::move(db);
    run.artifact = file;
    run.controllers = entries_of(subject);
    return true;
  }

  bool load_runs() {
    const bool compare = !o_.compare.empty() || !o_.compare_strategy.empty();
    r_.runs.resize(compare ? 2 : 1);
    if (!load(o_.database, r_.runs[0])) return false;
    r_.runs[0].strategy = o_.strategy;
    if (!compare) return true;
    if (!load(o_.compare.empty() ? o_.database : o_.compare, r_.runs[1])) return false;
    r_.runs[1].strategy = o_.compare_strategy.empty() ? o_.strategy : o_.compare_strategy;
    const std::string& m0 = r_.runs[0].db->data().model;
    const std::string& m1 = r_.runs[1].db->data().model;
    if (m1 != m0)
      return fail(2, "--compare: " + r_.runs[0].artifact + " holds a " + m0 + " database, " +
                         r_.runs[1].artifact + " a " + m1 +
                         " one: the same flights cannot fly both");
    return true;
  }

  // The plant: the config's vehicle and simulator, or the vehicle stored in the artifact flown
  // through the plant the database was explored with; each run's plants: the model's, or for a
  // cascaded run the rigid body with that run's inner database as the attitude loop.
  bool make_run_plants(std::vector<std::shared_ptr<PlantFactory>>& plants) {
    const DatabaseData& data = r_.runs[0].db->data();
    VehicleConfig vehicle;
    PlantConfig plant;
    std::string plant_source;
    if (!o_.config.empty()) {
      const BuildConfig cfg = load_build_config(o_.config);
      vehicle = cfg.project.vehicle;
      plant = cfg.plant;
      plant_source = "config " + o_.config;
      const DatabaseData mine = database_data(cfg.project.vehicle, cfg.project.problem);
      if (problem_hash(mine) != problem_hash(data))
        note("note: " + o_.config + " describes another vehicle or problem than " + o_.database +
             ": the report measures the database under that model mismatch");
    } else {
      vehicle.name = data.vehicle_name;
      vehicle.params = data.vehicle;
      vehicle.actuators = default_actuators(data.vehicle);
      plant = recorded_plant(data);
      plant_source = "artifact (vehicle " + data.vehicle_name + ")";
    }
    plants.resize(r_.runs.size());
    try {
      for (std::size_t k = 0; k < r_.runs.size(); ++k) {
        ReportRun& run = r_.runs[k];
        if (run.inner) {
          const CascadedPlants cp =
              cascaded_plants(plant, vehicle, run.inner,
                              inner_database_options(recorded_feedforward(run.db->data())));
          plants[k] = cp.plants;
          run.inner_record = cp.inner;
        } else {
          plants[k] = make_plants(plant, vehicle, data.model);
        }
      }
    } catch (const std::invalid_argument& e) {
      return fail(2, plant_source + ": " + e.what());
    }
    r_.plant = plants[0]->describe() + " from the " + plant_source;
    return true;
  }

  bool fly(std::size_t k, const EvaluationConfig& eval, const TrajectorySource& source,
           const PlantFactory& plants) {
    ReportRun& run = r_.runs[k];
    ReplayOptions ro;
    ro.flight = eval.flight;
    ro.flight.feedforward = recorded_feedforward(run.db->data());
    ro.seed = eval.seed;
    ro.query = k == 0 ? r_.query : query2_;
    ro.threads = o_.threads;
    ro.explain_misses = !o_.grow;
    ro.latency = LatencyModel{o_.latency, o_.latency_scale};
    if (o_.grow) {
      if (!grow(k, run, source, plants, ro)) return false;
    } else {
      run.logs = replay(*run.db, source, plants, ro);
    }
    run.total = figures_of(run.logs, "total");
    run.label = fs::path(run.artifact).filename().string() + " / " + run.strategy;
    return true;
  }

  bool grow(std::size_t k, ReportRun& run, const TrajectorySource& source,
            const PlantFactory& plants, ReplayOptions ro) {
    // Alg. 1: misses fly the intermediate soft QP (eq. 2.37) while the worker adds the
    // controller; the report then describes the grown database.
    ro.query.miss = MissPolicy::kSoftFallback;
    // A growing database has no settled transition statistics to derive a Markov budget
    // from, and past a budget a block would fly the intermediate control although the
    // controller is stored: the checks run to the end of the table, as in Alg. 1.
    ro.query.candidate_budget = 0;
    ro.query.cold_budget = 0;
    DatabaseData initial = run.db->data();
    if (o_.from_empty) initial = DatabaseBuilder(std::move(initial)).finish();
    GrowthOptions g;
    g.max_controllers = static_cast<std::size_t>(o_.max_controllers);
    g.add_latency = o_.add_latency;
    if (const std::string bad = set_anticipation(o_.anticipate, o_.anticipate_substeps, o_.perturb,
                                                 o_.perturb_sigma, initial.problem.nx, g);
        !bad.empty())
      return fail(2, bad, true);
    GrowthReplay grown;
    try {
      grown = replay_growing(std::move(initial), source, plants, ro, g);
    } catch (const std::exception& e) {
      return fail(2, std::string("--grow: ") + e.what());
    }
    run.growth_json = growth_json(o_, grown);
    run.logs = std::move(grown.logs);
    record_candidate_budgets(grown.grown);
    if (k == 0 && !o_.save_grown.empty()) {
      io::WriteOptions wo;
      wo.created_utc = fixed_timestamp();
      std::string error;
      if (!io::write_artifact(o_.save_grown, {grown.grown}, &error, wo))
        return fail(1, "--save-grown " + o_.save_grown + ": " + error);
    }
    std::string error;
    DatabaseOptions dopt;
    dopt.eform_cache = eform_;
    run.controllers = entries_of(grown.grown);
    std::unique_ptr<Database> db = Database::create(std::move(grown.grown), &error, dopt);
    if (!db) return fail(1, "--grow: the grown database: " + error);
    run.db = std::move(db);
    return true;
  }

  // Everything is made in a temporary folder beside the output and moved into place at the
  // end: a failure (a full disk) leaves no partial report.
  void write() {
    io::OutputFolder folder(o_.output);
    std::string error;
    if (error = folder.open(); !error.empty()) {
      fail(1, error);
      return;
    }
    ReportContext ctx;
    ctx.eval = r_.evaluation;
    ctx.plant = r_.plant;
    for (ReportRun& run : r_.runs) {
      RunSummary s;
      if (run.inner) {
        s.inner_db = run.inner.get();
        s.inner_total = run.inner_record->total();
        for (std::size_t i = 0; i < run.logs.size(); ++i)
          s.inner_trajectories.push_back(
              run.inner_record->of_stream(mix_stream(r_.seed, static_cast<std::uint64_t>(i))));
      }
      s.label = run.label;
      s.artifact = run.artifact;
      s.strategy = run.strategy;
      s.controllers = run.controllers;
      s.db = run.db.get();
      s.logs = &run.logs;
      s.total = run.total;
      s.growth_json = run.growth_json;
      ctx.runs.push_back(std::move(s));
    }
    if (!write_report(folder.temp_path(), ctx, &error)) {
      // The file inside the report (ticks/run0_000.csv), not the temporary folder's name.
      const std::string prefix = folder.temp_path() + "/";
      if (error.compare(0, prefix.size(), prefix) == 0) error.erase(0, prefix.size());
      fail(1, "-o " + o_.output + ": nothing written: " + error);
      return;
    }
    r_.written = true;
    // Without figures, or when the figure script fails, the report.json and the logs are
    // still kept.
    r_.figures = o_.figures && render_html(folder.temp_path(), &error);
    if (!r_.figures) fs::remove(fs::path(folder.temp_path()) / "report.html.tmp");
    if (const std::string e = folder.commit(); !e.empty()) {
      r_.figures = false;
      fail(1, e);
      return;
    }
    if (o_.figures && !r_.figures) fail(1, "figures and report.html not made: " + error);
  }

  const ReportOptions& o_;
  ReportResult r_;
  QueryOptions query2_;
  bool eform_ = false;
};

}  // namespace

bool parse_report_strategy(const std::string& s, QueryOptions& q) {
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

ReportResult report_artifact(const ReportOptions& options) {
  return Report(options).run();
}

}  // namespace epc::compiler
