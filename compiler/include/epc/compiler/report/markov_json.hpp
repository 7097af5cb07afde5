#pragma once
// The Markov-chain part of a report: per table the analysis of Phi (markov.hpp) and, for
// the whole query, the predicted candidates per hit (the sum over blocks of their table's
// expectation) against the mean measured on the evaluation set.
#include <string>
#include <vector>

#include "epc/compiler/explore/replay.hpp"
#include "epc/db/database.hpp"

namespace epc::compiler {

std::string markov_json(const Database& db, const std::vector<TrajectoryLog>& logs, int indent);

}  // namespace epc::compiler
