#pragma once
// Writing and loading controller-database artifacts: one HDF5 file holding any number of
// named databases in the layout of schema/artifact_v1.json (described for h5py users in
// schema/README.md).
//
// The file is protected twice. Its first 512 bytes are an HDF5 user block holding a
// header (magic, length, FNV-1a-64 digest of everything after the header) that the loader
// checks on the raw bytes before libhdf5 parses anything: libhdf5 is not hardened against
// corrupted metadata. Every dataset also carries the digest of its own elements. Both are
// 64-bit non-cryptographic digests: they catch corruption (storage, transfer, truncation),
// not a deliberate forger, who can recompute them.
//
// Loading treats the file as untrusted: every extent is checked against the file size and
// the limits in LoadOptions before anything is allocated, every value against the schema
// and against the problem it claims to belong to. Failures come back as a LoadResult
// naming the file, the HDF5 path and what was expected; nothing throws or aborts.
//
// libhdf5 (serial build) is not thread-safe; these functions serialize themselves with a
// process-wide lock, so they are safe to call from several threads but do not run in
// parallel. Both allocate (offline or at load, never on the query path); loading holds the
// file's bytes in memory about twice (our verified copy and libhdf5's image of it).
#include <cstddef>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "epc/db/database_data.hpp"

namespace epc::io {

struct WriteOptions {
  /// The root attribute epc_generator: program and version that wrote the file. Empty:
  /// "epc <version of this library>".
  std::string generator;
  /// The root attribute created_utc, "YYYY-MM-DDTHH:MM:SSZ". Empty: the current time. The
  /// timestamp is the only time-dependent byte range of the file; fix it here to make two
  /// writes of the same databases byte-identical.
  std::string created_utc;
};

/// Writes `databases` to `path` (schema v1). Every database is checked first with the
/// loader's own rules (names unique, 1..64 characters of [A-Za-z0-9_-] not starting with
/// '-'; strings without NUL; the problem validating; the tables consistent with the
/// problem's block structure); nothing is written if one fails.
///
/// The file is built in memory, written under an exclusive, unique temporary name in the
/// same directory (epc/io/output_file.hpp), synced, and renamed onto `path`, so `path`
/// holds either its previous content or the complete new file, never a partial one. A
/// `path` that exists and is not a regular file (a directory, FIFO, device, socket) is
/// refused. On failure (also ENOSPC, EFBIG) the temporary file is removed, `path` is left
/// untouched, false is returned and `*error` (if non-null) says why, naming `path`.
/// Allocates.
bool write_artifact(const std::string& path, const std::vector<DatabaseData>& databases,
                    std::string* error, const WriteOptions& options = {});

/// The size in bytes of the file write_artifact() would write for `databases` (the same
/// checks, the same encoding, nothing written): what a table budget in bytes is measured
/// against. Returns 0 and sets `*error` (if non-null) when a database fails the checks.
/// Allocates.
std::uint64_t artifact_size(const std::vector<DatabaseData>& databases, std::string* error,
                            const WriteOptions& options = {});

/// Bounds on what a loader accepts from an untrusted file; each is checked before the
/// corresponding allocation.
struct LoadLimits {
  std::uint64_t max_file_bytes = std::uint64_t{1} << 30;     ///< whole file
  std::uint64_t max_dataset_bytes = std::uint64_t{1} << 30;  ///< one dataset's elements
  std::size_t max_databases = 256;
  std::size_t max_tables = 4096;           ///< per database
  std::size_t max_links_per_group = 1024;  ///< children of any other group
  std::size_t max_string_bytes = 4096;     ///< one string attribute or string element
  /// Memory of the condensed problem the loader rebuilds to check the tables
  /// (CondensedMpc: H, Gamma, the prediction matrices), estimated from N, nx, nu, mx, mu.
  /// A small file can describe a long horizon whose condensed matrices are large.
  std::uint64_t max_condensed_bytes = std::uint64_t{1} << 30;
};

struct LoadOptions {
  /// Problem hash (epc::problem_hash) each named database must have been built for, from
  /// the caller's configuration. A name missing from the file is an error.
  std::map<std::string, std::uint64_t> expected_hashes;
  /// A hash every database of the file must have (for single-database files).
  std::optional<std::uint64_t> expected_hash;
  LoadLimits limits;
};

struct LoadResult {
  bool ok = false;
  /// Empty when ok; else "<file>: <HDF5 path>: <what was expected>".
  std::string error;
  /// In file order (the root attribute 'databases'); empty unless ok.
  std::vector<DatabaseData> databases;
  /// Root attributes, filled once read (also on some failures).
  std::string schema_version;
  std::string generator;
  std::string created_utc;
};

/// Loads every database of the artifact at `path` and checks it completely (header and
/// dataset digests, schema version, dtypes, shapes, finiteness, the consistency of every
/// table, the stored problem's validity, its hash and block structure, and the expected
/// hashes of `options`). Never throws. Allocates.
LoadResult read_artifact(const std::string& path, const LoadOptions& options = {});

/// Empty if `name` is a valid database name (1..64 characters of [A-Za-z0-9_-], not
/// starting with '-'), else why not. Allocates the returned string.
std::string check_database_name(const std::string& name);

}  // namespace epc::io
