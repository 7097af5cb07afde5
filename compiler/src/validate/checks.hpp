#pragma once
// The recomputation checks of validate_databases(), one function per check, each adding
// what it examined to a Tally. Internal to the compiler library.
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "epc/compiler/validate/report.hpp"
#include "epc/db/database.hpp"

namespace epc::compiler::detail {

/// Counts a check's cases and keeps its worst: any failure outranks every pass, then the
/// larger score (each check defines its score so that larger is closer to failing).
class Tally {
 public:
  explicit Tally(const char* name) { result_.name = name; }
  void add(bool ok, double score, Offender offender);
  /// A case that could not be evaluated at all (always a failure).
  void fail(Offender offender) { add(false, std::numeric_limits<double>::infinity(), offender); }
  CheckResult& result() { return result_; }

 private:
  CheckResult result_;
  bool worst_failed_ = false;
  double worst_score_ = -std::numeric_limits<double>::infinity();
};

/// An offender in database `db` (table, entry, value, limit, detail).
Offender offender(const Database& db, int table, long entry, double value, double limit,
                  std::string detail);

void check_hessian(const Database& db, const ValidationTolerances& tol, Tally& tally);
void check_cached_matrices(const Database& db, const ValidationTolerances& tol, Tally& tally);
void check_independence(const Database& db, const ValidationTolerances& tol, Tally& tally);
void check_witnesses(const Database& db, const ValidationTolerances& tol, Tally& tally);
void check_ordering(const Database& db, Tally& tally);
/// options.samples random parameters near the witnesses of db, drawn from `seed`; counts
/// the samples the database answered (hits) and those that fell back.
void check_samples(const Database& db, const ValidateOptions& options, std::uint64_t seed,
                   Tally& tally, long& hits, long& fallbacks);

/// A, B against the stored model re-discretized at the stored vehicle and dt; the vehicle
/// physically plausible.
void check_model(const Database& db, const ValidationTolerances& tol, Tally& tally);

/// The query's magnitude limits (parameter_limits): each in (0, kMaxParameterLimit], and
/// every witness tick within them.
constexpr double kMaxParameterLimit = 1e9;
void check_parameter_limits(const Database& db, Tally& tally);

/// A number for a message: three significant digits. Allocates.
std::string fmt(double v);

/// The rows of entry e of table t as the law orders them.
std::vector<int> entry_rows(const ControllerTableData& table, long e);

}  // namespace epc::compiler::detail
