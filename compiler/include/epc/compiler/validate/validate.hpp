#pragma once
// Validation of compiled controller databases (`epc validate`, docs/validate.md): the
// loader's verdict sorted into named checks, then independent recomputations of what the
// artifact claims: H positive definite, every cached M_a, linear independence of every
// active set, every witness re-solved by Ipopt, Omega against Phi, the query against a
// fresh QP solve on random parameters near the witnesses, and A, B against the stored model.
// Offline; allocates; never throws for a bad database (only config_problem_hash throws, for a bad
// config).
#include <cstdint>
#include <string>
#include <vector>

#include "epc/compiler/validate/report.hpp"
#include "epc/db/database_data.hpp"

namespace epc::compiler {

/// Checks databases that loaded (the loader's checks are reported as passed) and sets the
/// verdict: kValid when every check passed, else kInvalid.
ValidationReport validate_databases(const std::string& file,
                                    const std::vector<DatabaseData>& databases,
                                    const ValidateOptions& options = {});

/// The report for a file the loader rejected with `error` ("<file>: <where>: <what>"): the
/// loader check the message belongs to fails, naming the database, table and HDF5 path;
/// every later check is skipped. `magic` is the artifact's first 8 bytes
/// (io::artifact_schema().magic): a short file that starts with it was truncated (invalid),
/// one that does not is not an artifact (unusable). Reads at most 8 bytes of `file`.
ValidationReport load_failure_report(const std::string& file, const std::string& error,
                                     const char* magic);

/// The problem hash a config gives: a build config (datasets/configs/*.yaml with an
/// exploration) or a project config (vehicle and problem only); either is accepted.
/// Throws ConfigError when the file is neither.
std::uint64_t config_problem_hash(const std::string& path);

/// The databases a build or project config builds: the problem's, and with an
/// `inner_problem` the inner (attitude) one as well. Throws ConfigError like
/// config_problem_hash.
std::vector<ExpectedDatabase> config_databases(const std::string& path);

}  // namespace epc::compiler
