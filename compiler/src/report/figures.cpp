#include "epc/compiler/report/figures.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "epc/compiler/closed_loop.hpp"
#include "epc/db/query.hpp"

namespace epc::compiler {
namespace {

constexpr int kHistogramBins = 32;

Distribution distribution(const std::vector<double>& v) {
  Distribution d;
  if (v.empty()) return d;
  double s = 0;
  for (double x : v) s += x;
  d.mean = s / static_cast<double>(v.size());
  d.median = quantile(v, 0.5);
  d.p99 = quantile(v, 0.99);
  d.max = *std::max_element(v.begin(), v.end());
  return d;
}

MissMap empty_map() {
  MissMap m;
  m.speed_edges = {0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0};
  m.acceleration_edges = {0, 1, 2, 4, 6, 8, 12};
  m.ticks.assign(m.speed_edges.size(), std::vector<long>(m.acceleration_edges.size(), 0));
  m.misses = m.ticks;
  return m;
}

std::size_t bin(const std::vector<double>& edges, double v) {
  std::size_t i = 0;
  while (i + 1 < edges.size() && v >= edges[i + 1]) ++i;
  return i;
}

// Accumulates logs; the totals are computed over all ticks, not averaged per trajectory.
struct Acc {
  ReportFigures f;
  std::vector<double> candidates, latency, miss_candidates, miss_latency;
  double abs_sum[3] = {0, 0, 0}, sq_sum[3] = {0, 0, 0};
  void add(const TrajectoryLog& log) {
    if (f.miss_map.speed_edges.empty()) f.miss_map = empty_map();
    if (f.candidates_histogram.empty()) f.candidates_histogram.assign(kHistogramBins + 1, 0);
    for (std::size_t k = 0; k < log.ticks(); ++k) {
      ++f.queries;
      const auto st = static_cast<QueryStatus>(log.status[k]);
      const bool hit = st == QueryStatus::kDatabase;
      f.hits += hit;
      f.fallback_calls += st == QueryStatus::kFallback;
      f.last_resort += st == QueryStatus::kLastResort;
      f.rejected += st == QueryStatus::kRejectedInput;
      candidates.push_back(log.candidates[k]);
      ++f.candidates_histogram[static_cast<std::size_t>(
          std::min(log.candidates[k], kHistogramBins))];
      latency.push_back(log.latency_us[k]);
      // Logs made without the budget counts (tests that build them by hand) have none.
      if (k < log.budget_misses.size() && log.budget_misses[k] > 0) {
        ++f.budget_miss_ticks;
        const int found = k < log.found_by_solve.size() ? log.found_by_solve[k] : 0;
        f.blocks_found_by_solve += found;
        f.blocks_beyond_database += log.budget_misses[k] - found;
        miss_candidates.push_back(log.candidates[k]);
        miss_latency.push_back(log.latency_us[k]);
      }
      for (int i = 0; i < 3; ++i) {
        const double e = log.position[k](i) - log.reference[k](i);
        abs_sum[i] += std::abs(e);
        sq_sum[i] += e * e;
        f.max_speed[i] = std::max(f.max_speed[i], std::abs(log.velocity[k](i)));
      }
      if (log.violation[k] > kViolationTolerance) ++f.constraint_violations;
      f.worst_violation = std::max(f.worst_violation, log.violation[k]);
      if (k > 0)
        for (const auto& c : log.controller)
          if (c[k] != c[k - 1]) {
            ++f.controller_switches;
            break;
          }
      const std::size_t si = bin(f.miss_map.speed_edges, log.velocity[k].norm());
      const std::size_t ai = bin(f.miss_map.acceleration_edges, log.reference_acceleration[k]);
      ++f.miss_map.ticks[si][ai];
      if (!hit) ++f.miss_map.misses[si][ai];
    }
  }
  ReportFigures finish(const std::string& name) {
    f.name = name;
    f.coverage = f.queries ? static_cast<double>(f.hits) / static_cast<double>(f.queries) : 0.0;
    f.candidates = distribution(candidates);
    f.latency_us = distribution(latency);
    f.miss_candidates = distribution(miss_candidates);
    f.miss_latency_us = distribution(miss_latency);
    for (int i = 0; i < 3; ++i) {
      const double n = static_cast<double>(std::max(1L, f.queries));
      f.tracking_mae_m[i] = abs_sum[i] / n;
      f.tracking_rms_m[i] = std::sqrt(sq_sum[i] / n);
    }
    return f;
  }
};

std::string pad(int indent) {
  return std::string(static_cast<std::size_t>(indent), ' ');
}

std::string xyz(const double v[3]) {
  return "{\"x\": " + json_number(v[0]) + ", \"y\": " + json_number(v[1]) +
         ", \"z\": " + json_number(v[2]) + "}";
}

std::string dist(const Distribution& d) {
  return "{\"mean\": " + json_number(d.mean) + ", \"median\": " + json_number(d.median) +
         ", \"p99\": " + json_number(d.p99) + ", \"max\": " + json_number(d.max) + "}";
}

template <class T>
std::string array(const std::vector<T>& v) {
  std::string s = "[";
  for (std::size_t i = 0; i < v.size(); ++i)
    s += (i ? ", " : "") + json_number(static_cast<double>(v[i]));
  return s + "]";
}

}  // namespace

ReportFigures figures_of(const TrajectoryLog& log) {
  Acc a;
  a.add(log);
  return a.finish(log.name);
}

ReportFigures figures_of(const std::vector<TrajectoryLog>& logs, const std::string& name) {
  Acc a;
  for (const auto& l : logs) a.add(l);
  return a.finish(name);
}

std::string to_json(const ReportFigures& f, int indent) {
  const std::string p = pad(indent + 2);
  std::ostringstream o;
  o << "{\n";
  o << p << "\"name\": " << json_quote(f.name) << ",\n";
  o << p << "\"queries\": " << f.queries << ",\n";
  o << p << "\"hits\": " << f.hits << ",\n";
  o << p << "\"coverage\": " << json_number(f.coverage) << ",\n";
  o << p << "\"fallback_calls\": " << f.fallback_calls << ",\n";
  o << p << "\"last_resort_calls\": " << f.last_resort << ",\n";
  o << p << "\"rejected_inputs\": " << f.rejected << ",\n";
  o << p << "\"candidates_checked\": " << dist(f.candidates) << ",\n";
  o << p << "\"candidates_histogram\": " << array(f.candidates_histogram) << ",\n";
  o << p << "\"query_latency_us\": " << dist(f.latency_us) << ",\n";
  o << p << "\"miss_cost\": {\"ticks\": " << f.budget_miss_ticks
    << ", \"query_latency_us\": " << dist(f.miss_latency_us)
    << ", \"candidates_checked\": " << dist(f.miss_candidates)
    << ", \"blocks_found_by_solve\": " << f.blocks_found_by_solve
    << ", \"blocks_beyond_database\": " << f.blocks_beyond_database << "},\n";
  o << p << "\"tracking_mae_m\": " << xyz(f.tracking_mae_m) << ",\n";
  o << p << "\"tracking_rms_m\": " << xyz(f.tracking_rms_m) << ",\n";
  o << p << "\"constraint_violations\": " << f.constraint_violations << ",\n";
  o << p << "\"worst_violation\": " << json_number(f.worst_violation) << ",\n";
  o << p << "\"controller_switches\": " << f.controller_switches << ",\n";
  o << p << "\"max_abs_velocity_m_s\": " << xyz(f.max_speed) << ",\n";
  o << p << "\"miss_map\": {\"speed_edges_m_s\": " << array(f.miss_map.speed_edges)
    << ", \"acceleration_edges_m_s2\": " << array(f.miss_map.acceleration_edges)
    << ", \"ticks\": [";
  for (std::size_t i = 0; i < f.miss_map.ticks.size(); ++i)
    o << (i ? ", " : "") << array(f.miss_map.ticks[i]);
  o << "], \"misses\": [";
  for (std::size_t i = 0; i < f.miss_map.misses.size(); ++i)
    o << (i ? ", " : "") << array(f.miss_map.misses[i]);
  o << "]}\n" << pad(indent) << "}";
  return o.str();
}

}  // namespace epc::compiler
