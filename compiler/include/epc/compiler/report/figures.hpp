#pragma once
// The numbers of a coverage report, per trajectory and in total, computed from replay
// logs, and their JSON form (schema/report_v1.md documents every field).
#include <string>
#include <vector>

#include "epc/compiler/explore/replay.hpp"
#include "epc/compiler/json.hpp"

namespace epc::compiler {

struct Distribution {
  double mean = 0, median = 0, p99 = 0, max = 0;
};

/// Misses over the speed of the vehicle and the magnitude of the reference acceleration:
/// where in state space the database does not answer.
struct MissMap {
  std::vector<double> speed_edges;         ///< m/s, bins [e_i, e_i+1), last open
  std::vector<double> acceleration_edges;  ///< m/s^2
  std::vector<std::vector<long>> ticks;    ///< [speed bin][acceleration bin]
  std::vector<std::vector<long>> misses;
};

struct ReportFigures {
  std::string name;
  long queries = 0, hits = 0, fallback_calls = 0, last_resort = 0, rejected = 0;
  double coverage = 0;  ///< hits / queries
  Distribution candidates;
  std::vector<long> candidates_histogram;  ///< [c] = queries that checked c candidates (last: >=)
  Distribution latency_us;
  /// The miss cost: ticks on which some block found no candidate within its budget (so a solve
  /// or the soft fallback ran), their query latency and candidates, and the blocks of them
  /// whose solve found a stored controller (counted as hits) or did not.
  long budget_miss_ticks = 0, blocks_found_by_solve = 0, blocks_beyond_database = 0;
  Distribution miss_latency_us, miss_candidates;
  double tracking_mae_m[3] = {0, 0, 0};
  double tracking_rms_m[3] = {0, 0, 0};
  long constraint_violations = 0;  ///< ticks whose excess > violation_tolerance
  double worst_violation = 0;
  long controller_switches = 0;  ///< ticks where some block's controller changed
  double max_speed[3] = {0, 0, 0};
  MissMap miss_map;
};

constexpr double kViolationTolerance = 1e-6;

ReportFigures figures_of(const TrajectoryLog& log);
ReportFigures figures_of(const std::vector<TrajectoryLog>& logs, const std::string& name);

/// The figures as a JSON object.
std::string to_json(const ReportFigures& f, int indent);

}  // namespace epc::compiler
