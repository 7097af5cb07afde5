#pragma once
// The artifact's content as the schema sees it: flat element buffers per dataset, keyed by
// the generated identifiers. Both directions pass through this form, so the writer and the
// reader check dtypes, ranks and shape expressions with the same code (check_scope) before
// anything reaches HDF5 or the caller.
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "epc/db/database_data.hpp"
#include "epc/io/artifact.hpp"
#include "epc/io/detail/schema_v1_ids.hpp"
#include "epc/io/schema.hpp"

namespace epc::io::detail {

using schema_v1::Dim;
using schema_v1::Ds;

/// Elements of one dataset in storage (row-major) order, native byte order.
struct RawDataset {
  bool present = false;
  DType dtype = DType::kInt8;
  std::vector<std::uint64_t> extents;  ///< rank entries
  std::size_t element_size = 0;        ///< bytes per element (strings: the fixed size)
  std::vector<unsigned char> bytes;    ///< elements() * element_size

  std::uint64_t elements() const;
};

/// The datasets of one scope instance (a database or one of its tables), indexed by Ds.
using DatasetSet = std::array<RawDataset, static_cast<std::size_t>(Ds::kCount)>;

struct EncodedDatabase {
  std::string name;
  std::string model;
  std::string vehicle_name;
  std::string problem_hash;  ///< 16 hex digits
  DatasetSet datasets;       ///< database-scope entries
  std::vector<DatasetSet> tables;
};

/// Dimension values of a database and (while a table is checked) of one table.
struct DimValues {
  std::array<std::int64_t, static_cast<std::size_t>(Dim::kCount)> value{};
  std::array<bool, static_cast<std::size_t>(Dim::kCount)> known{};
};

const DatasetSpec& spec(Ds id);
std::size_t element_size(DType dtype);
const char* dtype_name(DType dtype);

/// "/databases/<db>", "/databases/<db>/tables/<t>", and a dataset's full path.
std::string database_path(const std::string& database);
std::string table_path(const std::string& database, std::size_t table);
std::string full_path(Ds id, const std::string& database, std::size_t table);

/// FNV-1a-64 of the elements, each little-endian (strings: raw bytes). No allocation.
std::uint64_t dataset_digest(const RawDataset& d);

/// "[5, 6, 6]" and "N x nx x nx" for messages. Allocate.
std::string format_extents(const std::vector<std::uint64_t>& extents);
std::string format_shape(const DatasetSpec& s);

/// Checks the datasets of `scope` in `set` against the schema: required ones present
/// (those introduced after `file_minor` may be absent), dtype and rank, every f64 element
/// finite, the scope's dimensions (resolved into `dims` from their source datasets, each
/// >= its minimum) and every shape expression. Returns "<path>: <what was expected>" for
/// the first problem, or empty. Allocates messages only.
std::string check_scope(Scope scope, const DatasetSet& set, const std::string& database,
                        std::size_t table, int file_minor, DimValues& dims);

/// DatabaseData -> datasets. The content must have passed check_content (sizes agree).
/// Returns an error for content the schema cannot hold. Allocates.
std::string encode(const DatabaseData& db, EncodedDatabase& out);
/// Datasets -> DatabaseData. `in` must have passed check_scope for every scope.
/// Allocates.
void decode(const EncodedDatabase& in, DatabaseData& out);

/// Checks a database's content beyond the schema's shapes: the problem, vehicle, fallback
/// and row metadata; the strings. "<path>: <what was expected>" or empty. Allocates.
std::string check_problem(const DatabaseData& db);
/// Checks every table against its own invariants and against the block structure of the
/// problem (which must have passed check_problem). The condensed problem rebuilt for that
/// is refused beyond `max_condensed_bytes`. Allocates.
std::string check_tables(const DatabaseData& db, std::uint64_t max_condensed_bytes);

}  // namespace epc::io::detail
