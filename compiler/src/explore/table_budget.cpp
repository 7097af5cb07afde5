#include "epc/compiler/explore/table_budget.hpp"

#include <algorithm>
#include <limits>
#include <stdexcept>
#include <string>

#include "epc/db/builder.hpp"
#include "epc/db/database.hpp"
#include "epc/io/artifact.hpp"

namespace epc::compiler {
namespace {

std::int64_t largest_table(const DatabaseData& d) {
  std::int64_t e = 0;
  for (const ControllerTableData& t : d.tables) e = std::max(e, t.entries());
  return e;
}

long total_entries(const DatabaseData& d) {
  long e = 0;
  for (const ControllerTableData& t : d.tables) e += static_cast<long>(t.entries());
  return e;
}

std::uint64_t size_of(const DatabaseData& d) {
  std::string error;
  const std::uint64_t bytes = io::artifact_size({d}, &error);
  if (bytes == 0) throw std::runtime_error("table budget: " + error);
  return bytes;
}

// `d` with at most `per_table` entries per table (the first keep_first ones kept).
DatabaseData pruned(const DatabaseData& d, int per_table, const std::vector<std::int64_t>& keep,
                    long* removed, std::vector<std::vector<int>>* map = nullptr) {
  DatabaseBuilder b(d, true);
  const std::size_t n =
      b.evict_to(static_cast<std::size_t>(per_table), false, keep.empty() ? nullptr : &keep);
  if (removed) *removed = static_cast<long>(n);
  if (map) *map = b.last_eviction_map();
  return b.finish();
}

}  // namespace

BudgetedDatabase apply_budget(const DatabaseData& explored, const TableBudget& budget) {
  BudgetedDatabase out;
  const std::int64_t largest = largest_table(explored);
  int hi = static_cast<int>(std::min<std::int64_t>(largest, std::numeric_limits<int>::max()));
  if (budget.max_per_table > 0) hi = std::min(hi, budget.max_per_table);
  auto at = [&](int k) {
    BudgetedDatabase r;
    r.per_table = k;
    r.data = pruned(explored, k, budget.keep_first, &r.pruned);
    r.bytes = size_of(r.data);
    return r;
  };
  out = at(hi);
  if (budget.max_bytes > 0 && out.bytes > budget.max_bytes) {
    // Bisection for the largest bound that fits: the size grows with the bound.
    int lo = 1;
    BudgetedDatabase best = at(lo);
    if (best.bytes > budget.max_bytes) {
      best.fits = false;
    } else {
      int bad = hi;
      while (bad - lo > 1) {
        const int mid = lo + (bad - lo) / 2;
        BudgetedDatabase r = at(mid);
        if (r.bytes <= budget.max_bytes) {
          lo = mid;
          best = std::move(r);
        } else {
          bad = mid;
        }
      }
    }
    out = std::move(best);
  }
  if (out.pruned == 0 && (budget.max_per_table == 0 || budget.max_per_table >= largest) &&
      budget.max_bytes == 0)
    out.per_table = 0;
  return out;
}

std::vector<SizePoint> size_curve(const DatabaseData& db, const TrajectorySource& source,
                                  const PlantFactory& plants, const EvaluationOptions& options,
                                  int points, const RemoteReplay& remote) {
  std::vector<SizePoint> curve;
  const std::int64_t largest = largest_table(db);
  for (std::int64_t k = largest; k >= 1 && static_cast<int>(curve.size()) < points; k /= 2) {
    SizePoint pt;
    pt.per_table = static_cast<int>(k);
    const DatabaseData d = pruned(db, pt.per_table, {}, nullptr);
    pt.controllers = total_entries(d);
    pt.bytes = size_of(d);
    if (remote) {
      std::vector<FlightSummary> flown;
      if (!remote(d, flown) || static_cast<int>(flown.size()) != source.count)
        throw std::runtime_error("size curve: the flights of the bound " +
                                 std::to_string(pt.per_table) + " did not complete");
      for (const FlightSummary& f : flown) {
        pt.ticks += f.evaluation.queries;
        pt.hits += f.evaluation.hits;
      }
    } else {
      std::string error;
      const std::unique_ptr<Database> small = Database::create(d, &error);
      if (!small)
        throw std::runtime_error("size curve: the pruned database does not load: " + error);
      const EvaluationResult r = evaluate_database(*small, source, plants, options);
      pt.ticks = r.queries;
      pt.hits = r.hits;
    }
    curve.push_back(pt);
  }
  return curve;
}

void record_budget(const TableBudget& budget, const BudgetedDatabase& kept, DatabaseData& data) {
  auto stat = [&](const std::string& k, double v) { data.statistics.emplace_back(k, v); };
  stat("budget.max_per_table", budget.max_per_table);
  stat("budget.max_bytes", static_cast<double>(budget.max_bytes));
  stat("budget.per_table", kept.per_table);
  stat("budget.bytes", static_cast<double>(kept.bytes));
  stat("budget.fits", kept.fits ? 1.0 : 0.0);
}

void record_size_curve(const std::vector<SizePoint>& curve, DatabaseData& data) {
  for (std::size_t i = 0; i < curve.size(); ++i) {
    const std::string k = "size_curve." + std::to_string(i) + ".";
    data.statistics.emplace_back(k + "per_table", curve[i].per_table);
    data.statistics.emplace_back(k + "controllers", static_cast<double>(curve[i].controllers));
    data.statistics.emplace_back(k + "bytes", static_cast<double>(curve[i].bytes));
    data.statistics.emplace_back(k + "coverage", curve[i].coverage());
  }
}

}  // namespace epc::compiler
