#pragma once
// The compiler's report entry point, what `epc report DB.h5 --eval EVAL -o DIR` does: an
// evaluation set (an evaluation YAML, one reference CSV or a folder of CSVs) replayed in the
// closed-loop simulator under the frozen database (an outer-loop or a full-state one; a
// cascaded artifact's outer database over its inner one), or grown in flight (--grow, report
// Alg. 1), optionally beside a second artifact or strategy, written as DIR/report.json
// (schema/report_v1.md), the per-tick logs DIR/ticks/*.csv and, through
// scripts/report_html.py, DIR/report.html with its figures.
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "epc/compiler/explore/cascaded_plants.hpp"
#include "epc/compiler/explore/replay.hpp"
#include "epc/compiler/report/figures.hpp"
#include "epc/db/database.hpp"

namespace epc::compiler {

struct ReportOptions {
  std::string database;  ///< the artifact
  std::string eval;      ///< evaluation-set YAML, one reference CSV, or a folder of CSVs
  /// The report folder; empty: no files (the runs are in the result only).
  std::string output;
  std::string config;  ///< build config whose vehicle and simulator fly; empty: the artifact's
  std::string strategy = "markov";  ///< markov, scan, last-use, eform or uncached
  std::string compare;              ///< a second artifact, side by side
  std::string compare_strategy;     ///< or a second strategy on the same database
  /// The database inside the artifact; empty: the first outer-loop or full-state one.
  std::string name;
  int threads = 1;
  bool figures = true;  ///< run the figure script for report.html
  /// Growth in flight (replay_growing): every run grows from the artifact's controllers, or
  /// from none with from_empty; at most max_controllers entries per table (0: unbounded);
  /// add_latency [s] from a miss until its controller answers; the first run's grown database
  /// written to save_grown when set.
  bool grow = false, from_empty = false;
  long max_controllers = 0;
  double add_latency = 0.0;
  /// grow: anticipation after each miss beyond Alg. 1 (set_anticipation, replay.hpp): prediction
  /// steps along the plan, solves per step, estimate errors and their standard deviations.
  int anticipate = 0, anticipate_substeps = 1, perturb = 0;
  std::vector<double> perturb_sigma;
  std::string save_grown;
  double latency = 0.0, latency_scale = 0.0;  ///< the compute-latency model (replay.hpp)
  /// Told each note as it comes ("note: <file>: ..."); they are also in the result.
  std::function<void(const std::string&)> note;
};

/// One replayed run: the subject, or the comparison.
struct ReportRun {
  std::string label;  ///< "<artifact file name> / <strategy>"
  std::string artifact, strategy;
  std::vector<TrajectoryLog> logs;  ///< in trajectory order
  ReportFigures total;
  long controllers = 0;                   ///< entries of the flown (or grown) database
  std::shared_ptr<const Database> db;     ///< as flown; after growth, the grown one
  std::shared_ptr<const Database> inner;  ///< a cascaded run's attitude loop, or none
  std::shared_ptr<InnerLoopRecord> inner_record;
  std::string growth_json;  ///< report.json's `growth` of a grown run; empty: a frozen run
};

/// What a report did. `exit_code` is the command line's: 0 written, 1 a file could not be
/// written or the figures not made, 2 input that cannot be used; `error` says why (the CLI
/// prints it after "epc report: "), and `usage` marks a refused option value rather than a
/// file. `written`: the runs were replayed and report.json and the logs are in place (or, without
/// an output folder, the runs are complete); `figures`: report.html was made.
struct ReportResult {
  int exit_code = 0;
  std::string error;
  bool usage = false;
  std::vector<std::string> notes;
  std::string evaluation;  ///< the evaluation set's file
  std::uint64_t seed = 0;  ///< its flight streams
  std::string plant;       ///< "<plants> from the <config or artifact>"
  QueryOptions query;      ///< the subject's query
  std::vector<ReportRun> runs;
  std::string misses_line;  ///< the terminal's line on the subject's misses
  bool written = false, figures = false;
};

/// The query options of a strategy name (markov, scan, last-use, eform, uncached); false for
/// another name.
bool parse_report_strategy(const std::string& name, QueryOptions& query);

/// Replays and writes the report of `options` (see the top of this header). Everything is made
/// in a temporary folder beside the output and moved into place at the end, so that a failure
/// leaves no partial report; without figures, or when the figure script fails, report.json and
/// the logs are still kept. Throws ConfigError for a config or evaluation set that does not
/// load; every other problem is in the result. Allocates.
ReportResult report_artifact(const ReportOptions& options);

}  // namespace epc::compiler
