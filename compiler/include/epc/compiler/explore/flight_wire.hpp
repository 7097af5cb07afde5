#pragma once
// A flight's experience as bytes, for a build whose flights are flown on other processes (the
// ranks of a cluster build, docs/exploration.md "Builds on a cluster"): the flight's tables,
// the first tick of each entry, the failed ticks and the counters. Decoding gives back the
// same values bit for bit, so merging decoded flights builds the same database.
#include <string>

#include "epc/compiler/explore/flight.hpp"

namespace epc::compiler {

/// The bytes of `f` (a binary archive; the tables only of f.content). Allocates.
std::string encode_flight(const FlightExperience& f);

/// `f` from encode_flight()'s bytes, the tables into a copy of `base` (problem, model,
/// vehicle). Returns false (f unspecified) for bytes that do not decode. Allocates.
bool decode_flight(const std::string& bytes, const DatabaseData& base, FlightExperience& f);

}  // namespace epc::compiler
