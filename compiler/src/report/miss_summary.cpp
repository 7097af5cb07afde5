#include "epc/compiler/report/miss_summary.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <sstream>

#include "epc/compiler/closed_loop.hpp"
#include "epc/compiler/report/figures.hpp"
#include "epc/db/query.hpp"

namespace epc::compiler {
namespace {

constexpr std::size_t kRowsPerRecord = 8;  // failed rows listed per block miss (largest first)

const char* condition(bool dual) {
  return dual ? "dual" : "primal";
}

struct Sample {
  std::vector<double> v;
  void add(double x) {
    if (std::isfinite(x)) v.push_back(x);
  }
};

std::string quantiles(const Sample& s) {
  std::ostringstream o;
  o << "{\"count\": " << s.v.size();
  if (s.v.empty()) {
    o << ", \"mean\": null, \"min\": null, \"p10\": null, \"median\": null, \"p90\": null, "
         "\"p99\": null, \"max\": null}";
    return o.str();
  }
  double sum = 0;
  for (double x : s.v) sum += x;
  o << ", \"mean\": " << json_number(sum / static_cast<double>(s.v.size()))
    << ", \"min\": " << json_number(*std::min_element(s.v.begin(), s.v.end()))
    << ", \"p10\": " << json_number(quantile(s.v, 0.10))
    << ", \"median\": " << json_number(quantile(s.v, 0.5))
    << ", \"p90\": " << json_number(quantile(s.v, 0.90))
    << ", \"p99\": " << json_number(quantile(s.v, 0.99))
    << ", \"max\": " << json_number(*std::max_element(s.v.begin(), s.v.end())) << "}";
  return o.str();
}

std::string bound_use(const BoundUse& u) {
  if (!u.bounded()) return "null";
  return "{\"ratio\": " + json_number(u.ratio) + ", \"axis\": " + std::to_string(u.axis) +
         ", \"value\": " + json_number(u.value) + ", \"bound\": " + json_number(u.bound) + "}";
}

// The figures at misses (status != database) and at hits, over every tick of the logs.
struct TickSamples {
  Sample position_error, velocity_ratio, reference_acceleration, acceleration_ratio;
};

void tick_samples(const std::vector<TrajectoryLog>& logs, TickSamples& miss, TickSamples& hit) {
  for (const TrajectoryLog& log : logs)
    for (std::size_t k = 0; k < log.ticks(); ++k) {
      TickSamples& s = log.status[k] == static_cast<int>(QueryStatus::kDatabase) ? hit : miss;
      s.position_error.add((log.position[k] - log.reference[k]).norm());
      if (k < log.velocity_ratio.size()) s.velocity_ratio.add(log.velocity_ratio[k]);
      s.reference_acceleration.add(log.reference_acceleration[k]);
      if (k < log.acceleration_ratio.size()) s.acceleration_ratio.add(log.acceleration_ratio[k]);
    }
}

std::string samples_json(const TickSamples& s, const Sample* worst) {
  std::string o = "{\"position_error_m\": " + quantiles(s.position_error) +
                  ", \"velocity_ratio\": " + quantiles(s.velocity_ratio) +
                  ", \"reference_acceleration_m_s2\": " + quantiles(s.reference_acceleration) +
                  ", \"acceleration_ratio\": " + quantiles(s.acceleration_ratio);
  if (worst) o += ", \"nearest_worst_violation\": " + quantiles(*worst);
  return o + "}";
}

}  // namespace

MissSummary summarize_misses(const MissAnalysis& analysis, const std::vector<TrajectoryLog>& logs) {
  MissSummary s;
  s.by_block.assign(analysis.database().blocks().blocks.size(), 0);
  std::map<std::pair<std::string, bool>, MissSummary::Kind> kinds;
  for (const TrajectoryLog& log : logs) {
    for (std::size_t k = 0; k < log.ticks(); ++k) {
      const auto st = static_cast<QueryStatus>(log.status[k]);
      if (st == QueryStatus::kDatabase) continue;
      ++s.ticks;
      s.fallback += st == QueryStatus::kFallback;
      s.last_resort += st == QueryStatus::kLastResort;
      s.rejected += st == QueryStatus::kRejectedInput;
    }
    for (const MissRecord& m : log.misses)
      for (const ControllerViolation& b : m.blocks) {
        if (b.block >= 0 && static_cast<std::size_t>(b.block) < s.by_block.size())
          ++s.by_block[static_cast<std::size_t>(b.block)];
        // Each kind once per block miss; the primary kind is that of the largest failure.
        std::map<std::pair<std::string, bool>, double> seen;
        for (const RowViolation& r : b.rows) {
          auto [it, fresh] = seen.try_emplace({analysis.row_kind(r.row), r.dual}, r.amount);
          if (!fresh) it->second = std::max(it->second, r.amount);
        }
        for (const auto& [key, amount] : seen) {
          MissSummary::Kind& kd = kinds[key];
          kd.kind = key.first;
          kd.dual = key.second;
          ++kd.block_misses;
          kd.max_amount = std::max(kd.max_amount, amount);
        }
        if (!b.rows.empty())
          ++kinds[{analysis.row_kind(b.rows.front().row), b.rows.front().dual}].primary;
      }
  }
  for (auto& [key, kd] : kinds) s.by_kind.push_back(kd);
  std::stable_sort(s.by_kind.begin(), s.by_kind.end(),
                   [](const MissSummary::Kind& a, const MissSummary::Kind& b) {
                     if (a.primary != b.primary) return a.primary > b.primary;
                     return a.block_misses > b.block_misses;
                   });
  return s;
}

std::string misses_json(const MissAnalysis& analysis, const std::vector<TrajectoryLog>& logs,
                        int indent) {
  const MissSummary s = summarize_misses(analysis, logs);
  const std::string p(static_cast<std::size_t>(indent + 2), ' ');
  const Database& db = analysis.database();
  std::ostringstream o;
  o << "{\n";
  o << p << "\"ticks\": " << s.ticks << ",\n";
  o << p << "\"fallback\": " << s.fallback << ",\n";
  o << p << "\"last_resort\": " << s.last_resort << ",\n";
  o << p << "\"rejected_input\": " << s.rejected << ",\n";
  bool explained = false;
  for (const TrajectoryLog& log : logs) explained = explained || !log.misses.empty();
  o << p << "\"explained\": " << (explained || s.ticks == 0 ? "true" : "false") << ",\n";
  o << p << "\"tolerances\": {\"primal\": " << json_number(analysis.tolerances().primal)
    << ", \"dual\": " << json_number(analysis.tolerances().dual) << "},\n";
  // Bounded on either side of some axis.
  const Vec3 up(1.0, 1.0, 1.0);
  const bool v_bounded =
      analysis.velocity_use(up).bounded() || analysis.velocity_use(-up).bounded();
  const bool a_bounded =
      analysis.acceleration_use(up).bounded() || analysis.acceleration_use(-up).bounded();
  o << p << "\"velocity_bounded\": " << (v_bounded ? "true" : "false") << ",\n";
  o << p << "\"acceleration_bounded\": " << (a_bounded ? "true" : "false") << ",\n";
  o << p << "\"by_block\": [";
  for (std::size_t b = 0; b < s.by_block.size(); ++b)
    o << (b ? ", " : "") << "{\"block\": " << b << ", \"table\": " << db.blocks().blocks[b].table
      << ", \"misses\": " << s.by_block[b] << "}";
  o << "],\n";
  o << p << "\"by_row_kind\": [";
  for (std::size_t i = 0; i < s.by_kind.size(); ++i) {
    const MissSummary::Kind& k = s.by_kind[i];
    o << (i ? ",\n" + p + "  " : "\n" + p + "  ") << "{\"kind\": " << json_quote(k.kind)
      << ", \"condition\": \"" << condition(k.dual) << "\", \"block_misses\": " << k.block_misses
      << ", \"primary\": " << k.primary << ", \"max_amount\": " << json_number(k.max_amount) << "}";
  }
  o << (s.by_kind.empty() ? "" : "\n" + p) << "],\n";
  TickSamples at_miss, at_hit;
  tick_samples(logs, at_miss, at_hit);
  Sample worst;
  for (const TrajectoryLog& log : logs)
    for (const MissRecord& m : log.misses)
      for (const ControllerViolation& b : m.blocks) worst.add(b.worst);
  o << p << "\"at_misses\": " << samples_json(at_miss, &worst) << ",\n";
  o << p << "\"at_hits\": " << samples_json(at_hit, nullptr) << ",\n";
  o << p << "\"records\": [";
  bool first = true;
  for (std::size_t i = 0; i < logs.size(); ++i)
    for (const MissRecord& m : logs[i].misses) {
      o << (first ? "\n" : ",\n") << p << "  {\"trajectory\": " << i << ", \"tick\": " << m.tick
        << ", \"t\": " << json_number(m.t) << ", \"status\": " << m.status
        << ", \"position_error_m\": " << json_number(m.position_error)
        << ", \"velocity\": " << bound_use(m.velocity)
        << ", \"reference_acceleration_m_s2\": " << json_number(m.reference_acceleration)
        << ", \"acceleration\": " << bound_use(m.acceleration) << ", \"blocks\": [";
      first = false;
      for (std::size_t j = 0; j < m.blocks.size(); ++j) {
        const ControllerViolation& b = m.blocks[j];
        o << (j ? ", " : "") << "{\"block\": " << b.block << ", \"table\": " << b.table
          << ", \"nearest_controller\": " << b.controller
          << ", \"worst_violation\": " << json_number(b.worst) << ", \"active_rows\": [";
        for (std::size_t a = 0; a < b.active.size(); ++a) o << (a ? ", " : "") << b.active[a];
        o << "], \"violated_rows_total\": " << b.rows.size() << ", \"violated_rows\": [";
        for (std::size_t r = 0; r < b.rows.size() && r < kRowsPerRecord; ++r) {
          const RowViolation& v = b.rows[r];
          o << (r ? ", " : "") << "{\"row\": " << v.row
            << ", \"name\": " << json_quote(analysis.row_name(v.row))
            << ", \"kind\": " << json_quote(analysis.row_kind(v.row)) << ", \"condition\": \""
            << condition(v.dual) << "\", \"step\": " << analysis.row_step(v.row)
            << ", \"amount\": " << json_number(v.amount) << "}";
        }
        o << "]}";
      }
      o << "]}";
    }
  o << (first ? "" : "\n" + p) << "]\n"
    << std::string(static_cast<std::size_t>(indent), ' ') << "}";
  return o.str();
}

std::string misses_line(const MissAnalysis& analysis, const std::vector<TrajectoryLog>& logs) {
  const MissSummary s = summarize_misses(analysis, logs);
  long queries = 0;
  for (const TrajectoryLog& log : logs) queries += static_cast<long>(log.ticks());
  std::ostringstream o;
  if (s.ticks == 0) return "misses none in " + std::to_string(queries) + " ticks";
  o << "misses " << s.ticks << " of " << queries << " ticks:";
  const char* sep = " ";
  for (std::size_t b = 0; b < s.by_block.size(); ++b) {
    if (!s.by_block[b]) continue;
    o << sep << "block " << b << " " << s.by_block[b];
    sep = ", ";
  }
  if (s.rejected) o << sep << "rejected " << s.rejected;
  if (!s.by_kind.empty()) {
    o << "; nearest controllers fail";
    for (std::size_t i = 0; i < s.by_kind.size() && i < 3; ++i)
      o << (i ? ", " : " ") << s.by_kind[i].kind << " (" << condition(s.by_kind[i].dual) << ") "
        << s.by_kind[i].primary;
  }
  TickSamples at_miss, at_hit;
  tick_samples(logs, at_miss, at_hit);
  auto median = [](const Sample& x) { return x.v.empty() ? NAN : quantile(x.v, 0.5); };
  char buf[200];
  std::snprintf(buf, sizeof buf, "; median at misses |p-p_ref| %.3g m",
                median(at_miss.position_error));
  o << buf;
  if (!at_miss.velocity_ratio.v.empty()) {
    std::snprintf(buf, sizeof buf, ", v/bound %.3g", median(at_miss.velocity_ratio));
    o << buf;
  } else {
    o << ", velocity unbounded";
  }
  std::snprintf(buf, sizeof buf, ", |a_ref| %.3g m/s^2", median(at_miss.reference_acceleration));
  o << buf;
  if (!at_miss.acceleration_ratio.v.empty()) {
    std::snprintf(buf, sizeof buf, " (%.3g of the input bound)",
                  median(at_miss.acceleration_ratio));
    o << buf;
  }
  return o.str();
}

}  // namespace epc::compiler
