#pragma once
// The misses of a replay summarized for report.json, report.html and the terminal: counts per
// block and per kind of failed row of the nearest stored controllers (miss_analysis.hpp), and
// quantiles of the figures a user can act on (position error, velocity against its bound,
// reference acceleration against the input bound) at misses, next to the same at hits.
#include <string>
#include <vector>

#include "epc/compiler/explore/miss_analysis.hpp"
#include "epc/compiler/explore/replay.hpp"

namespace epc::compiler {

struct MissSummary {
  long ticks = 0;  ///< ticks not answered from the database
  long fallback = 0, last_resort = 0, rejected = 0;
  std::vector<long> by_block;  ///< block misses per block (a tick may miss in several blocks)
  struct Kind {
    std::string kind;  ///< MissAnalysis::row_kind
    bool dual = false;
    long block_misses = 0;  ///< block misses whose nearest controller fails a row of this kind
    long primary = 0;       ///< ... where such a row is its largest failure
    double max_amount = 0.0;
  };
  std::vector<Kind> by_kind;  ///< by primary, then block_misses, descending; then by name
};

/// Counts and ranks the miss records of `logs` (TrajectoryLog::misses). Allocates.
MissSummary summarize_misses(const MissAnalysis& analysis, const std::vector<TrajectoryLog>& logs);

/// report.json's `misses` object (schema/report_v1.md): the summary, quantiles at misses and
/// at hits, and every record with its trajectory. Allocates.
std::string misses_json(const MissAnalysis& analysis, const std::vector<TrajectoryLog>& logs,
                        int indent);

/// One line for the terminal: misses per block, the leading row kinds, median figures.
std::string misses_line(const MissAnalysis& analysis, const std::vector<TrajectoryLog>& logs);

}  // namespace epc::compiler
