#pragma once
// The files of a report (compiler::report_artifact): report.json, the per-tick logs, and
// report.html made by the figure script (scripts/report_html.py, matplotlib).
#include <string>
#include <vector>

#include "epc/compiler/explore/cascaded_plants.hpp"
#include "epc/compiler/report/figures.hpp"
#include "epc/db/database.hpp"

namespace epc::compiler {

struct RunSummary {
  std::string label, artifact, strategy;
  long controllers = 0;
  const Database* db = nullptr;
  const std::vector<TrajectoryLog>* logs = nullptr;
  ReportFigures total;
  /// A cascaded run: the inner-loop database flown as the attitude loop and the counters of
  /// its controllers, in total and per trajectory. nullptr / empty otherwise.
  const Database* inner_db = nullptr;
  InnerLoopCounts inner_total;
  std::vector<InnerLoopCounts> inner_trajectories;
  /// A run grown in flight (--grow): report.json's `growth` object; empty for a frozen run.
  std::string growth_json;
};

struct ReportContext {
  std::string eval;
  std::string plant;
  std::vector<RunSummary> runs;  ///< the first is the report's subject; a second compares
};

/// The database's candidate budgets (Database::candidate_budget, cold_budget): per query (summed
/// over its blocks) and per table, and whether the artifact recorded them (else derived at load).
struct BudgetSummary {
  int per_query = 0, cold_per_query = 0;
  std::vector<int> per_table, cold_per_table;
  bool recorded = false;
};
BudgetSummary budget_summary(const Database& db);

/// The terminal's line on the budget and what the ticks that exceeded it cost.
std::string budget_line(const Database& db, const ReportFigures& total);

/// Writes DIR/report.json and DIR/ticks/run<R>_<NNN>.csv. Returns false with *error.
bool write_report(const std::string& dir, const ReportContext& ctx, std::string* error);

/// Runs the figure script on DIR (needs python3 with matplotlib). Returns false with *error.
bool render_html(const std::string& dir, std::string* error);

}  // namespace epc::compiler
