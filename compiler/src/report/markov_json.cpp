#include "epc/compiler/report/markov_json.hpp"

#include <algorithm>
#include <sstream>

#include "epc/compiler/report/figures.hpp"
#include "epc/compiler/report/markov.hpp"
#include "epc/db/query.hpp"

namespace epc::compiler {

std::string markov_json(const Database& db, const std::vector<TrajectoryLog>& logs, int indent) {
  const ChainAnalysis chain = analyse_chain(db.data());
  double predicted_markov = 0, predicted_scan = 0;
  for (const auto& b : db.blocks().blocks) {
    const auto& t = chain.tables[static_cast<std::size_t>(b.table)];
    predicted_markov += t.expected_candidates_markov;
    predicted_scan += t.expected_candidates_scan;
  }
  double measured = 0;
  long hits = 0;
  for (const TrajectoryLog& log : logs)
    for (std::size_t k = 0; k < log.ticks(); ++k)
      if (log.status[k] == static_cast<int>(QueryStatus::kDatabase)) {
        measured += log.candidates[k];
        ++hits;
      }
  if (hits) measured /= static_cast<double>(hits);
  const std::string p(static_cast<std::size_t>(indent + 2), ' ');
  std::ostringstream o;
  o << "{\n";
  o << p << "\"predicted_candidates_per_hit_markov\": " << json_number(predicted_markov) << ",\n";
  o << p << "\"predicted_candidates_per_hit_scan\": " << json_number(predicted_scan) << ",\n";
  o << p << "\"measured_candidates_per_hit\": " << json_number(measured) << ",\n";
  o << p << "\"tables\": [";
  for (std::size_t i = 0; i < chain.tables.size(); ++i) {
    const TableChainAnalysis& t = chain.tables[i];
    std::vector<std::pair<double, int>> top;
    for (std::size_t c = 0; c < t.stationary.size(); ++c)
      top.emplace_back(t.stationary[c], static_cast<int>(c));
    std::sort(top.begin(), top.end(), [](const auto& a, const auto& b) {
      return a.first != b.first ? a.first > b.first : a.second < b.second;
    });
    if (top.size() > 10) top.resize(10);
    o << (i ? ", " : "") << "{\"table\": " << t.table << ", \"controllers\": " << t.controllers
      << ", \"expected_candidates_markov\": " << json_number(t.expected_candidates_markov)
      << ", \"expected_candidates_scan\": " << json_number(t.expected_candidates_scan)
      << ", \"residual\": " << json_number(t.residual)
      << ", \"recurrent_classes\": " << t.recurrent_classes.size()
      << ", \"largest_recurrent_class\": ";
    std::size_t largest = 0;
    for (const auto& c : t.recurrent_classes) largest = std::max(largest, c.size());
    o << largest << ", \"transient\": " << t.transient.size() << ", \"never_entered\": [";
    for (std::size_t k = 0; k < t.never_entered.size(); ++k)
      o << (k ? ", " : "") << t.never_entered[k];
    o << "], \"stationary_top\": [";
    for (std::size_t k = 0; k < top.size(); ++k)
      o << (k ? ", " : "") << "[" << top[k].second << ", " << json_number(top[k].first) << "]";
    o << "]}";
  }
  o << "]\n" << std::string(static_cast<std::size_t>(indent), ' ') << "}";
  return o.str();
}

}  // namespace epc::compiler
