#pragma once
// The runtime query options of the semantics an export mirrors (docs/export.md): the Markov
// order with no per-block candidate budget, a miss answered by the soft-constrained fallback.
// Where the runtime has options for budgets and a miss policy, they are set to that; runtime
// headers only (the ARM64 replay uses it too).
#include <cstdint>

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

/// The runtime's per-block budgets (k > 0, 0 none, -1 the database's), where it has them.
template <class O>
auto set_budgets(O& o, int candidate, int cold, int) -> decltype((void)o.cold_budget, bool()) {
  o.candidate_budget = candidate;
  o.cold_budget = cold;
  return true;
}
template <class O>
bool set_budgets(O&, int, int, long) {
  return false;
}
/// The budgets of `o` for a tick file (int16 candidate budget low, cold budget high).
template <class O>
auto budget_word(const O& o, int) -> decltype((void)o.cold_budget, std::uint32_t()) {
  return (static_cast<std::uint32_t>(static_cast<std::uint16_t>(o.cold_budget)) << 16) |
         static_cast<std::uint16_t>(o.candidate_budget);
}
template <class O>
std::uint32_t budget_word(const O&, long) {
  return 0u;
}
inline std::uint32_t budgets(const QueryOptions& o) {
  return budget_word(o, 0);
}
/// Bit 16 of a tick file's max_candidates word: the soft fallback on a miss (a runtime without
/// a miss policy has only that).
template <class O>
auto miss_word(const O& o, int) -> decltype((void)o.miss, std::uint32_t()) {
  return o.miss == decltype(o.miss)::kSoftFallback ? 1u << 16 : 0u;
}
template <class O>
std::uint32_t miss_word(const O&, long) {
  return 1u << 16;
}
inline std::uint32_t miss_bit(const QueryOptions& o) {
  return miss_word(o, 0);
}
/// The miss policy of a tick file's word (where the runtime has one).
template <class O>
auto set_miss(O& o, std::uint32_t word, int) -> decltype((void)o.miss, void()) {
  o.miss = (word >> 16) & 1u ? decltype(o.miss)::kSoftFallback : decltype(o.miss)::kSolve;
}
template <class O>
void set_miss(O&, std::uint32_t, long) {}

}  // namespace epc::test::exp
