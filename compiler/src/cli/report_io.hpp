#pragma once
// Output of `epc report`: report.json, the per-tick logs, and report.html made by the
// figure script (scripts/report_html.py, matplotlib).
#include <string>
#include <vector>

#include "epc/compiler/report/cascaded_plants.hpp"
#include "epc/compiler/report/figures.hpp"
#include "epc/db/database.hpp"

namespace epc::cli {

struct RunSummary {
  std::string label, artifact, strategy;
  long controllers = 0;
  const Database* db = nullptr;
  const std::vector<compiler::TrajectoryLog>* logs = nullptr;
  compiler::ReportFigures total;
  /// A cascaded run: the inner-loop database flown as the attitude loop and the counters of
  /// its controllers, in total and per trajectory. nullptr / empty otherwise.
  const Database* inner_db = nullptr;
  compiler::InnerLoopCounts inner_total;
  std::vector<compiler::InnerLoopCounts> inner_trajectories;
};

struct ReportContext {
  std::string eval;
  std::string plant;
  std::vector<RunSummary> runs;  ///< the first is the report's subject; a second compares
};

/// Writes DIR/report.json and DIR/ticks/run<R>_<NNN>.csv. Returns false with *error.
bool write_report(const std::string& dir, const ReportContext& ctx, std::string* error);

/// Runs the figure script on DIR (needs python3 with matplotlib). Returns false with *error.
bool render_html(const std::string& dir, std::string* error);

}  // namespace epc::cli
