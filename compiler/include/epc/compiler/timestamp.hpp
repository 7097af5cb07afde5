#pragma once
// SOURCE_DATE_EPOCH (the reproducible-builds convention) fixes an artifact's created_utc, the
// only time-dependent bytes of the file: one function for every tool that writes an artifact
// (build, merge, a database grown by simulate or report).
#include <string>

namespace epc::compiler {

/// "YYYY-MM-DDTHH:MM:SSZ" of SOURCE_DATE_EPOCH, or empty (the current time) when unset or not
/// a non-negative integer.
std::string fixed_timestamp();

}  // namespace epc::compiler
