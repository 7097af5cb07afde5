// Omega and the cold-start order recomputed from what they are derived from (report section
// 3.1): the successors of each oriented controller are its Phi transitions by decreasing
// count, ties by id; the cold order is every oriented controller by non-increasing visits.
#include <algorithm>
#include <string>
#include <utility>
#include <vector>

#include "validate/checks.hpp"

namespace epc::compiler::detail {
namespace {

std::string id_list(const std::vector<int>& ids) {
  std::string s = "[";
  const std::size_t shown = std::min<std::size_t>(ids.size(), 8);
  for (std::size_t k = 0; k < shown; ++k) s += (k ? "," : "") + std::to_string(ids[k]);
  return s + (ids.size() > shown ? ",...]" : "]");
}

}  // namespace

void check_ordering(const Database& db, Tally& tally) {
  const auto& tables = db.data().tables;
  for (int t = 0; t < static_cast<int>(tables.size()); ++t) {
    const ControllerTableData& tb = tables[static_cast<std::size_t>(t)];
    const auto O = static_cast<std::size_t>(tb.oriented());
    std::vector<std::vector<std::pair<std::int64_t, int>>> succ(O);
    for (std::size_t i = 0; i < tb.phi_from.size(); ++i)
      succ[static_cast<std::size_t>(tb.phi_from[i])].push_back({tb.phi_count[i], tb.phi_to[i]});
    for (std::size_t o = 0; o < O; ++o) {
      auto& s = succ[o];
      std::sort(s.begin(), s.end(), [](const auto& a, const auto& b) {
        return a.first != b.first ? a.first > b.first : a.second < b.second;
      });
      std::vector<int> expected, stored;
      for (const auto& x : s) expected.push_back(x.second);
      stored.assign(tb.omega.begin() + tb.omega_offsets[o],
                    tb.omega.begin() + tb.omega_offsets[o + 1]);
      const bool ok = stored == expected;
      tally.add(ok, 0,
                offender(db, t, static_cast<long>(o), 0, 0,
                         "Omega of oriented controller " + std::to_string(o) + " is " +
                             id_list(stored) + ", Phi gives " + id_list(expected)));
    }
    // The cold order: a permutation with non-increasing visits.
    std::vector<char> seen(O, 0);
    bool perm = tb.cold_order.size() == O;
    long bad_at = -1;
    for (std::size_t k = 0; perm && k < O; ++k) {
      const int o = tb.cold_order[k];
      perm = o >= 0 && static_cast<std::size_t>(o) < O && !seen[static_cast<std::size_t>(o)];
      if (perm) seen[static_cast<std::size_t>(o)] = 1;
      if (perm && k > 0 && bad_at < 0 &&
          tb.visits[static_cast<std::size_t>(o)] >
              tb.visits[static_cast<std::size_t>(tb.cold_order[k - 1])])
        bad_at = static_cast<long>(k);
    }
    const bool ok = perm && bad_at < 0;
    tally.add(ok, 0,
              offender(db, t, bad_at, 0, 0,
                       !perm ? "the cold order is not a permutation of the oriented controllers"
                       : bad_at >= 0 ? "cold order position " + std::to_string(bad_at) +
                                           " has more visits than the position before it"
                                     : "cold order sorted by visits"));
  }
}

}  // namespace epc::compiler::detail
