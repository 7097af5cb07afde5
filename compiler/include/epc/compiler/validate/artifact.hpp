#pragma once
// Validation of an artifact file: load it with epc::io, then validate_databases(). Header
// only because the compiler library does not depend on epc::io; a target that includes
// this links epc::io (the epc CLI and the tests do).
#include <string>

#include "epc/compiler/validate/validate.hpp"
#include "epc/io/artifact.hpp"
#include "epc/io/schema.hpp"

namespace epc::compiler {

/// Loads `path` (no expected hashes: a hash that differs from the config's is reported by
/// the problem_hash check, not as a load failure) and validates what it holds.
/// Allocates; never throws.
inline ValidationReport validate_artifact(const std::string& path,
                                          const ValidateOptions& options = {}) {
  const io::LoadResult loaded = io::read_artifact(path);
  if (!loaded.ok) return load_failure_report(path, loaded.error, io::artifact_schema().magic);
  return validate_databases(path, loaded.databases, options);
}

}  // namespace epc::compiler
