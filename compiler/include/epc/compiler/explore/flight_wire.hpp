#pragma once
// A flight's experience as bytes, for a build whose flights are flown on other processes (the
// ranks of a cluster build, docs/exploration.md "Builds on a cluster"): the flight's tables,
// the first tick of each entry, the failed ticks and the counters. Decoding gives back the
// same values bit for bit, so merging decoded flights builds the same database.
#include <string>

#include "epc/compiler/explore/evaluate.hpp"
#include "epc/compiler/explore/flight.hpp"

namespace epc::compiler {

/// The bytes of `f` (a binary archive; the tables only of f.content). Allocates.
std::string encode_flight(const FlightExperience& f);

/// `f` from encode_flight()'s bytes, the tables into a copy of `base` (problem, model,
/// vehicle). Returns false (f unspecified) for bytes that do not decode. Allocates.
bool decode_flight(const std::string& bytes, const DatabaseData& base, FlightExperience& f);

/// The bytes of a flight's summary (evaluate.hpp), all of it. Allocates.
std::string encode_summary(const FlightSummary& s);
/// `s` from encode_summary()'s bytes; false for bytes that do not decode. Allocates.
bool decode_summary(const std::string& bytes, FlightSummary& s);

/// The bytes of what a database's flights depend on beyond its problem: its name, tables
/// (with their candidate budgets) and statistics, for ranks that fly a replay under it.
std::string encode_database(const DatabaseData& d);
/// `d` from encode_database()'s bytes on a copy of `base` (problem, model, vehicle, fallback,
/// limits); false for bytes that do not decode. Allocates.
bool decode_database(const std::string& bytes, const DatabaseData& base, DatabaseData& d);

}  // namespace epc::compiler
