#pragma once
// epc export: a controller database as dependency-free C99 for flight controllers
// (docs/export.md). The export is a second back end of the same database: its tables, laws,
// Markov order and cold order become static const arrays (NAME_data.c), and a fixed C query
// (NAME.c) answers a tick with the runtime's semantics -- stacking and input checks, per-block
// Markov-ordered compact checks, the soft-constrained fallback QP (report eq. 2.36-2.37) as a
// dense dual active-set solver with a fixed iteration bound, the final box check -- over a
// caller-owned workspace whose size is a compile-time constant (NAME.h).
//
// Double precision reproduces the runtime's arithmetic; float precision rounds every stored
// value to float and computes in float with the tolerances of export_tolerances().
#include <cstdint>
#include <string>
#include <vector>

#include "epc/db/database.hpp"

namespace epc::compiler {

enum class ExportPrecision : int {
  kDouble = 0,  ///< double data and arithmetic: the runtime's results
  kFloat = 1,   ///< float data and arithmetic, for single-precision FPUs (Cortex-M4F)
};

/// The tolerances an export is generated with (NAME.h's _PRIMAL_TOL ... _EPS).
struct ExportTolerances {
  double primal = 1e-9;                ///< inactive rows: Gamma_i U - gamma_i <= primal
  double dual = 1e-9;                  ///< active multipliers: lambda_i >= -dual
  double qp_feasibility = 1e-9;        ///< fallback QP: violated above this * max(1, |gamma_i|)
  double qp_dependency = 1e-12;        ///< fallback QP: a row is dependent below this sine
  double qp_stationarity = 1e-7;       ///< fallback QP's verification of its own answer
  double eps = 2.220446049250313e-16;  ///< machine epsilon of the precision
  /// The final box check and the constant rows: an answer outside the box by more than
  /// max(primal, rounding_tol) x max(1, |bound|) is a last resort (0 in double: the runtime's).
  double rounding_tol = 0.0;
};
/// The runtime's tolerances (KktTolerances, QpSettings) for double; for float the scaled
/// ones of docs/export.md ("Precision"). A guarded float export (ExportOptions::guard) decides
/// its checks at the runtime's primal and dual tolerances and keeps the scaled ones for the
/// fallback QP and the final box check (rounding_tol).
ExportTolerances export_tolerances(ExportPrecision precision, bool guard = false);

struct ExportOptions {
  /// Prefix of every file and external symbol: a C identifier of 1..32 characters of
  /// [a-z0-9_] starting with a letter (NAME.h, NAME_query, NAME_workspace, ...).
  std::string name = "epc_db";
  ExportPrecision precision = ExportPrecision::kDouble;
  /// Float only: guarded checks (docs/export.md, "Guarded checks"). Every check is evaluated in
  /// float with a running bound on its rounding error; a controller whose decisive margin lies
  /// within that bound of the threshold is checked again in double from a second float array of
  /// the residuals of its data (hi + lo), so that the float export takes the double runtime's
  /// hit/miss decisions. Doubles the flash of the laws and tables.
  bool guard = false;
  /// Free text for the generated files' header comment (e.g. the artifact and database).
  std::string provenance;
};

struct ExportFile {
  std::string name;  ///< file name, no directory
  std::string text;
};

/// What an export holds (printed by epc export).
struct ExportSummary {
  int blocks = 0;
  int tables = 0;
  int fallback_blocks = 0;
  long oriented_controllers = 0;  ///< over all tables
  long entries = 0;               ///< stored table entries (an entry is two oriented laws when
                                  ///< its table is sign-symmetric)
  /// Bytes of the static const arrays (after identical arrays are merged), per part.
  std::uint64_t table_bytes = 0;     ///< active rows, M_a, offsets
  std::uint64_t markov_bytes = 0;    ///< Omega and the cold order
  std::uint64_t block_bytes = 0;     ///< per-block laws (K, W, Gamma, bounds, sweep)
  std::uint64_t fallback_bytes = 0;  ///< fallback QP data (L, L^-1 Gamma', H, Gamma, maps)
  std::uint64_t guard_bytes = 0;     ///< the residual (lo) arrays of a guarded export
  std::uint64_t data_bytes = 0;      ///< all of the above and the small global arrays
  /// Sum of the workspace's fields (sizeof(NAME_workspace) adds at most alignment padding).
  std::uint64_t workspace_bytes = 0;
  int fallback_max_iterations = 0;  ///< add/drop steps per fallback block and tick
  int max_active_rows = 0;          ///< largest stored active set
};

struct CExport {
  std::vector<ExportFile> files;  ///< NAME.h, NAME.c, NAME_data.c
  ExportSummary summary;
};

/// Generates the export of `db`. Returns false and sets *error (if non-null) when the name is
/// not a valid prefix or a dimension exceeds what the C types hold (more than 32767 rows in a
/// block). Allocates.
bool generate_c_export(const Database& db, const ExportOptions& options, CExport* out,
                       std::string* error);

/// Writes the files of `e` into the existing folder `dir` (each file atomically, by
/// epc/io/output_file.hpp's rules). Returns false and sets *error naming the file on failure.
bool write_c_export(const CExport& e, const std::string& dir, std::string* error);

/// NAME_database.cpp: the database as C++ source for the epc runtime on a target without HDF5
/// (an ARM64 companion computer): `epc::DatabaseData NAME_database_data()` returns the data bit
/// for bit (hexadecimal floating literals), for Database::create. Allocates.
ExportFile generate_cpp_database(const DatabaseData& data, const std::string& name);

/// Empty if `name` is a valid export name, else why not.
std::string check_export_name(const std::string& name);

}  // namespace epc::compiler
