#pragma once
// The artifact schema as data: groups, attributes, dimensions and datasets of one schema
// version, generated at build time from schema/artifact_v1.json by
// schema/generate_schema.py. The reader and writer of epc::io follow these tables, and a
// validator can list, check or print them without parsing the JSON. Static storage; no
// allocation.
#include <cstddef>
#include <cstdint>
#include <string>

namespace epc::io {

/// Element types on disk: little-endian integers and IEEE doubles, fixed-length strings.
enum class DType : std::uint8_t { kInt8, kInt32, kInt64, kFloat64, kString };

/// Where an object lives: the file root, /databases/<name>, or
/// /databases/<name>/tables/<t>. Each scope encloses the next.
enum class Scope : std::uint8_t { kFile, kDatabase, kTable };

/// coefficient * dims[0] * ... * dims[ndims - 1]; dims index ArtifactSchema::dims.
struct ShapeTerm {
  std::int64_t coefficient;
  int ndims;
  int dims[4];
};

/// A sum of product terms over named dimensions, e.g. "N*nx+nx+N*nu" or "E+1".
struct ShapeExpr {
  const char* text;
  const ShapeTerm* terms;
  int nterms;
};

/// How a dimension gets its value.
enum class DimSource : std::uint8_t {
  kValue,       ///< the value of a scalar integer dataset
  kSum,         ///< the sum of a 1-D integer dataset
  kExtent,      ///< extent `axis` of a dataset, plus `offset`
  kExpression,  ///< an expression in dimensions defined before it
  kCount,       ///< counted by the reader (number of databases)
};

struct DimSpec {
  const char* name;
  Scope scope;
  DimSource source;
  int dataset;          ///< kValue, kSum, kExtent: index into ArtifactSchema::datasets; else -1
  int axis;             ///< kExtent
  std::int64_t offset;  ///< kExtent: added to the extent
  ShapeExpr expr;       ///< kExpression
  std::int64_t min;     ///< smallest accepted value
  const char* counted;  ///< kCount: what is counted; else nullptr
  const char* description;
};

struct DatasetSpec {
  const char* path;   ///< relative to the scope's group, e.g. "problem/A"
  const char* group;  ///< parent group relative to the scope's group ("" = the scope's group)
  const char* name;   ///< link name in that group
  Scope scope;
  DType dtype;
  int rank;                ///< 0 = scalar dataspace
  const ShapeExpr* shape;  ///< rank entries (nullptr when rank is 0)
  const char* unit;        ///< the 'unit' attribute; nullptr when dimensionless or mixed
  bool required;
  int since_minor;    ///< schema minor version that introduced it
  const char* field;  ///< the C++ field it holds (documentation)
  const char* description;
};

/// A string attribute of a group (scope kFile: the root; kDatabase: /databases/<name>), or
/// one that every dataset carries (ArtifactSchema::dataset_attributes).
struct AttributeSpec {
  const char* name;
  Scope scope;
  DType dtype;
  int rank;  ///< 0 scalar, 1 list
  bool required;
  const char* description;
};

struct GroupSpec {
  const char* path;    ///< relative to the scope's group
  const char* parent;  ///< "" = the scope's group
  const char* name;
  Scope scope;
  const char* description;
};

/// A read-only view of a static table.
template <class T>
struct SchemaList {
  const T* data;
  std::size_t size;
  const T* begin() const { return data; }
  const T* end() const { return data + size; }
  const T& operator[](std::size_t i) const { return data[i]; }
};

struct ArtifactSchema {
  const char* format;   ///< "epc.artifact"
  int major;            ///< schema major version this build reads and writes
  int minor;            ///< schema minor version this build writes
  const char* version;  ///< "major.minor"
  const char* magic;    ///< first 8 bytes of the file
  std::size_t user_block_size;
  std::uint32_t header_version;
  SchemaList<GroupSpec> groups;
  SchemaList<AttributeSpec> attributes;
  SchemaList<AttributeSpec> dataset_attributes;
  SchemaList<DimSpec> dims;
  SchemaList<DatasetSpec> datasets;
  const char* json;  ///< the schema file the tables were generated from
};

/// The schema this build reads and writes. Static; does not allocate.
const ArtifactSchema& artifact_schema();

/// Full HDF5 path of a dataset: "/" + path (file scope), "/databases/<database>/" + path,
/// or "/databases/<database>/tables/<table>/" + path. Allocates the returned string.
std::string dataset_path(const DatasetSpec& spec, const std::string& database, int table);

}  // namespace epc::io
