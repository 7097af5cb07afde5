#pragma once
// The runtime query options of the semantics an export mirrors (docs/export.md): the Markov
// order with no per-block candidate budget, a miss answered by the soft-constrained fallback.
// Where the runtime has options for budgets and a miss policy, they are set to that; runtime
// headers only (the ARM64 replay uses it too).
#include "epc/db/query.hpp"

namespace epc::test::exp {

template <class O>
auto no_candidate_budget(O& o, int) -> decltype((void)o.candidate_budget, void()) {
  o.candidate_budget = 0;
}
template <class O>
void no_candidate_budget(O&, long) {}
template <class O>
auto no_cold_budget(O& o, int) -> decltype((void)o.cold_budget, void()) {
  o.cold_budget = 0;
}
template <class O>
void no_cold_budget(O&, long) {}
template <class O>
auto soft_fallback_on_miss(O& o, int) -> decltype((void)o.miss, void()) {
  o.miss = decltype(o.miss)::kSoftFallback;
}
template <class O>
void soft_fallback_on_miss(O&, long) {}

inline QueryOptions export_query_options() {
  QueryOptions o;
  no_candidate_budget(o, 0);
  no_cold_budget(o, 0);
  soft_fallback_on_miss(o, 0);
  return o;
}

}  // namespace epc::test::exp
