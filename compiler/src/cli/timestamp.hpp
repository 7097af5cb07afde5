#pragma once
// SOURCE_DATE_EPOCH (the reproducible-builds convention) fixes an artifact's created_utc,
// the only time-dependent bytes of the file: compiler::fixed_timestamp(), for every command
// that writes an artifact.
#include "epc/compiler/timestamp.hpp"

namespace epc::cli {

using compiler::fixed_timestamp;

}  // namespace epc::cli
