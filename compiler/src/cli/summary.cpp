#include "summary.hpp"

#include <cmath>
#include <filesystem>
#include <limits>
#include <utility>
#include <vector>

namespace epc::cli {

double statistic(const DatabaseData& data, const std::string& name) {
  for (const auto& s : data.statistics)
    if (s.first == name) return s.second;
  return std::numeric_limits<double>::quiet_NaN();
}

void print_build_summary(std::FILE* out, const std::string& artifact, const DatabaseData& d,
                         const std::string& stop_reason, const BuildFigures& f) {
  std::error_code ec;
  const auto bytes = std::filesystem::file_size(artifact, ec);
  std::fprintf(out, "epc build: wrote %s (%.1f KiB), database '%s'\n", artifact.c_str(),
               ec ? 0.0 : static_cast<double>(bytes) / 1024.0, d.name.c_str());
  std::fprintf(out, "  stopped             %s\n", stop_reason.c_str());
  std::fprintf(out, "  trajectories        %.0f of %.0f   ticks %.0f\n",
               statistic(d, "exploration.trajectories"),
               statistic(d, "exploration.trajectories_available"),
               statistic(d, "exploration.ticks"));
  const double ticks = statistic(d, "exploration.ticks");
  const double misses = statistic(d, "exploration.misses");
  std::fprintf(out, "  misses              %.0f (%.3f%% of ticks), QP failures %.0f\n", misses,
               ticks > 0 ? 100.0 * misses / ticks : 0.0, statistic(d, "exploration.qp_failures"));
  // Without a stop rule (coverage_window 0) the figure is over every tick flown.
  const double window = statistic(d, "exploration.window_ticks");
  if (window > 0)
    std::fprintf(out, "  window coverage     %.3f%% over the last %.0f ticks\n",
                 100.0 * statistic(d, "exploration.window_coverage"), window);
  else
    std::fprintf(out, "  exploration coverage %.3f%% over all ticks (no stop rule)\n",
                 100.0 * statistic(d, "exploration.window_coverage"));
  std::fprintf(out, "  controllers         ");
  long total = 0;
  for (std::size_t t = 0; t < d.tables.size(); ++t) {
    const auto& tb = d.tables[t];
    total += static_cast<long>(tb.entries());
    std::fprintf(out, "%stable %zu: %lld%s", t ? ", " : "", t, static_cast<long long>(tb.entries()),
                 tb.symmetric() ? " (x2 mirrored)" : "");
  }
  std::fprintf(out, "   total %ld, pruned %.0f\n", total,
               statistic(d, "exploration.pruned_entries"));
  if (!f.from.empty())
    std::fprintf(out, "  grown from          %s (%.0f controllers, all kept)\n", f.from.c_str(),
                 statistic(d, "exploration.grown_from_entries"));
  const double max_bytes = statistic(d, "budget.max_bytes");
  const double per_table = statistic(d, "budget.per_table");
  std::fprintf(
      out, "  size                %.1f KiB as an artifact (budget %s, bound %s per table)%s\n",
      statistic(d, "budget.bytes") / 1024.0,
      max_bytes > 0 ? (std::to_string(static_cast<long>(max_bytes / 1024)) + " KiB").c_str()
                    : "none",
      per_table > 0 ? std::to_string(static_cast<long>(per_table)).c_str() : "none",
      statistic(d, "budget.fits") == 0.0 ? "; the budget is below the kept controllers" : "");
  if (f.refine_seconds > 0) {
    std::fprintf(out,
                 "  refinement          validation %.3f%% -> %.3f%% (target %.3f%%, %s) in %.0f "
                 "rounds on %s\n",
                 100.0 * statistic(d, "refinement.validation_coverage_before"),
                 100.0 * statistic(d, "refinement.validation_coverage"),
                 100.0 * statistic(d, "refinement.target_coverage"),
                 statistic(d, "refinement.target_met") != 0.0 ? "met" : "not met",
                 statistic(d, "refinement.rounds"), f.validation.c_str());
    std::fprintf(out,
                 "                      %.0f restart points, %.0f flights, %.0f new controllers, "
                 "%.1f s (the validation set is fitted: the estimate is the evaluation below)\n",
                 statistic(d, "refinement.restart_points"), statistic(d, "refinement.flights"),
                 statistic(d, "refinement.added_controllers"), f.refine_seconds);
  }
  // Saturation: distinct active sets per table against trajectories flown.
  for (std::size_t t = 0; t < d.tables.size(); ++t) {
    std::fprintf(out, "  saturation table %zu  ", t);
    const std::string prefix = "saturation.table" + std::to_string(t) + ".after_";
    std::vector<std::pair<std::string, double>> points;
    for (const auto& s : d.statistics)
      if (s.first.compare(0, prefix.size(), prefix) == 0)
        points.emplace_back(s.first.substr(prefix.size()), s.second);
    const std::size_t step = points.size() > 8 ? (points.size() + 7) / 8 : 1;
    for (std::size_t k = 0; k < points.size(); ++k)
      if (k % step == step - 1 || k + 1 == points.size())
        std::fprintf(out, "%s:%.0f ", points[k].first.c_str(), points[k].second);
    std::fprintf(out, "  (trajectories:sets, before pruning)\n");
  }
  if (f.trajectories > 0 && f.explore_seconds > 0)
    std::fprintf(out,
                 "  throughput          %.0f simulated ticks/s (= exact QP solves/s), %.2f "
                 "trajectories/s on %d threads\n",
                 static_cast<double>(f.ticks) / f.explore_seconds,
                 f.trajectories / f.explore_seconds, f.threads);
  std::fprintf(out, "  time                exploration %.1f s, total %.1f s\n", f.explore_seconds,
               f.total_seconds);
}

void print_size_curve(std::FILE* out, const std::vector<compiler::SizePoint>& curve) {
  if (curve.empty()) return;
  std::fprintf(out,
               "  coverage by size    (least visited controllers removed, the set flown again)\n");
  for (const compiler::SizePoint& p : curve)
    std::fprintf(out, "    %6d per table  %6ld controllers  %9.1f KiB  %8.3f%%\n", p.per_table,
                 p.controllers, static_cast<double>(p.bytes) / 1024.0, 100.0 * p.coverage());
}

void print_evaluation(std::FILE* out, const std::string& set, const compiler::EvaluationResult& r,
                      const compiler::CoverageInterval& ci, double seconds) {
  std::fprintf(out, "epc evaluation: %s (%zu held-out trajectories, %.1f s)\n", set.c_str(),
               r.trajectories.size(), seconds);
  std::fprintf(out,
               "  coverage            %.3f%%  (%.0f%% CI %.2f-%.2f%%, bootstrap over %d "
               "trajectories; %ld of %ld queries from the database)\n",
               100.0 * r.coverage(), 100.0 * ci.level, 100.0 * ci.low, 100.0 * ci.high,
               ci.trajectories, r.hits, r.queries);
  std::fprintf(out, "  fallback calls      %ld   last resort %ld   rejected %ld\n", r.fallbacks,
               r.last_resort, r.rejected);
  std::fprintf(out, "  candidates per hit  mean %.2f  p99 %.0f  max %.0f\n", r.mean_candidates(),
               r.candidates_quantile(0.99), r.candidates_quantile(1.0));
  std::fprintf(out, "  tracking rms        %.4f m   max |v| x %.3f y %.3f z %.3f m/s\n",
               r.tracking_rms, r.max_abs_velocity(0), r.max_abs_velocity(1), r.max_abs_velocity(2));
  double worst = 1.0;
  std::string worst_name;
  for (const auto& t : r.trajectories)
    if (t.coverage() < worst) {
      worst = t.coverage();
      worst_name = t.name;
    }
  if (!worst_name.empty())
    std::fprintf(out, "  worst trajectory    %.3f%%  %s\n", 100.0 * worst, worst_name.c_str());
}

}  // namespace epc::cli
