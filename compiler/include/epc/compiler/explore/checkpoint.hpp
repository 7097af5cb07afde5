#pragma once
// Checkpoints of a long build (Boost.Serialization): the exploration state at a trajectory
// boundary. Written to a temporary file, synced and renamed, so a checkpoint on disk is
// always complete, whatever kills the build; a digest of the payload catches a damaged file.
#include <string>

#include "epc/compiler/explore/exploration.hpp"

namespace epc::compiler {

/// Writes `state` to `path` atomically. Returns false and sets *error on failure.
bool save_checkpoint(const std::string& path, const ExplorationState& state, std::string* error);

/// Reads a checkpoint. Returns false and sets *error (naming the file and what is wrong:
/// missing, not a checkpoint, another format version, damaged) on failure.
bool load_checkpoint(const std::string& path, ExplorationState* state, std::string* error);

}  // namespace epc::compiler
