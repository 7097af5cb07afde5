// `epc report DB.h5 --eval EVAL -o DIR [--config CONFIG.yaml] [--strategy NAME]`: replays an
// evaluation set in the closed-loop simulator under the frozen database (an outer-loop or a
// full-state one; a cascaded artifact's outer database over its inner one) and writes
// DIR/report.json (schema/report_v1.md), per-tick logs DIR/ticks/*.csv and, through
// scripts/report_html.py, DIR/report.html with its figures. The report is
// compiler::report_artifact()'s; this file parses and prints.
#include <cstdio>
#include <filesystem>
#include <string>

#include "commands.hpp"
#include "epc/compiler/report/report.hpp"
#include "epc/compiler/report/report_files.hpp"
#include "options.hpp"

namespace epc::cli {
namespace {

compiler::ReportOptions g_report;
bool g_no_figures = false;

int run_report(compiler::ReportOptions o) {
  o.figures = !g_no_figures;
  o.note = [](const std::string& text) { std::fprintf(stderr, "epc report: %s\n", text.c_str()); };
  const compiler::ReportResult r = compiler::report_artifact(o);
  if (r.written) {
    const compiler::ReportFigures& t = r.runs[0].total;
    std::printf("epc report: %s on %s (%zu trajectories) -> %s\n", o.database.c_str(),
                r.evaluation.c_str(), r.runs[0].logs.size(), o.output.c_str());
    for (const compiler::ReportRun& run : r.runs)
      std::printf(
          "  %-32s coverage %.3f%%  fallback %ld  candidates mean %.2f p99 %.0f  "
          "latency median %.2f us p99 %.2f us\n",
          run.label.c_str(), 100.0 * run.total.coverage, run.total.fallback_calls,
          run.total.candidates.mean, run.total.candidates.p99, run.total.latency_us.median,
          run.total.latency_us.p99);
    for (const compiler::ReportRun& run : r.runs)
      std::printf("  %s\n", compiler::budget_line(*run.db, run.total).c_str());
    for (const compiler::ReportRun& run : r.runs)
      if (!run.growth_json.empty())
        std::printf("  %-32s grown in flight: %s\n", run.label.c_str(), run.growth_json.c_str());
    if (!o.save_grown.empty()) std::printf("  grown database %s\n", o.save_grown.c_str());
    for (const compiler::ReportRun& run : r.runs) {
      if (!run.inner) continue;
      const compiler::InnerLoopCounts c = run.inner_record->total();
      std::printf("  %-32s inner '%s' coverage %.3f%%  (%ld of %ld inner queries, %ld fallback)\n",
                  run.label.c_str(), run.inner->data().name.c_str(), 100.0 * c.coverage(), c.hits,
                  c.ticks, c.fallbacks);
    }
    std::printf(
        "  tracking MAE [m]  x %.4f y %.4f z %.4f   constraint violations %ld (worst %.3g)\n",
        t.tracking_mae_m[0], t.tracking_mae_m[1], t.tracking_mae_m[2], t.constraint_violations,
        t.worst_violation);
    std::printf("  %s\n", r.misses_line.c_str());
  }
  if (r.exit_code != 0) {
    std::fprintf(stderr, "epc report: %s\n", r.error.c_str());
    return r.exit_code;
  }
  if (r.figures)
    std::printf("  %s\n", (std::filesystem::path(o.output) / "report.html").string().c_str());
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
  add_anticipation_options(sub, g_report.anticipate, g_report.anticipate_substeps, g_report.perturb,
                           g_report.perturb_sigma);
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
  sub->add_flag("--no-figures", g_no_figures, "Write report.json and the logs only");
  sub->callback([] { set_command([] { return run_report(g_report); }); });
}

}  // namespace epc::cli
