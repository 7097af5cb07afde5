#pragma once
// The checks a build makes on its inputs and outputs before it flies anything.
#include <cstdint>
#include <string>
#include <vector>

#include "epc/compiler/explore/build_config.hpp"
#include "epc/db/database_data.hpp"

namespace epc::compiler {

struct BuildOptions;

/// "I/N" with 0 <= I < N.
bool parse_shard(const std::string& s, int& index, int& count);

/// Every file a build reads: an output must be none of them.
std::vector<std::string> build_inputs(const BuildConfig& cfg);

/// The artifact and the checkpoint against the rules of io::check_output_path and each
/// other: the first problem, or "".
std::string unusable_outputs(const std::string& output, const std::string& ckpt,
                             std::vector<std::string> inputs);

/// The database a build grows (BuildOptions::from).
struct GrownFrom {
  std::vector<ControllerTableData> tables;
  std::vector<std::int64_t> kept;  // entries per table, never pruned
  long entries = 0;
  std::uint64_t digest = 0;  // of the file's bytes: a checkpoint resumes only this growth
};

/// Reads the database `o.from` grows into `out`; the reason it cannot be grown, or "".
std::string load_grown(const BuildOptions& o, const BuildConfig& cfg, const DatabaseData& base,
                       int added_references, GrownFrom& out);

}  // namespace epc::compiler
