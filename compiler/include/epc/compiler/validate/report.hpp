#pragma once
// What `epc validate` finds: one result per named check, a verdict and the exit code that
// users' CI gates on (docs/validate.md). Plain values; building them allocates.
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <vector>

namespace epc::compiler {

/// The check names, stable across versions (CI scripts match on them).
namespace check_name {
inline constexpr const char* kSchema = "schema";             ///< version, groups, datasets, dtypes
inline constexpr const char* kDimensions = "dimensions";     ///< shapes, offsets, ids, problem
inline constexpr const char* kChecksums = "checksums";       ///< header, file length, digests
inline constexpr const char* kFinite = "finite";             ///< every floating value finite
inline constexpr const char* kProblemHash = "problem_hash";  ///< stored vs content vs config
inline constexpr const char* kHessian = "hessian";           ///< H symmetric positive definite
inline constexpr const char* kCachedMatrices = "cached_matrices";    ///< M_a vs recomputed
inline constexpr const char* kIndependence = "linear_independence";  ///< active rows (LICQ)
inline constexpr const char* kWitness = "witness";                   ///< Ipopt at each witness
inline constexpr const char* kOrdering = "markov_ordering";          ///< Omega vs Phi, cold order
inline constexpr const char* kSamples = "random_samples";            ///< query vs a fresh QP solve
inline constexpr const char* kModel = "model";  ///< A, B re-discretized; vehicle plausible
}  // namespace check_name

/// The worst case a check saw (its closest call when it passed). Fields that do not apply
/// stay at their defaults (-1, NaN, empty).
struct Offender {
  bool present = false;
  std::string database;
  int table = -1;
  long entry = -1;  ///< table entry, oriented controller or sample index (see `detail`)
  double value = std::numeric_limits<double>::quiet_NaN();  ///< the measured quantity
  double limit = std::numeric_limits<double>::quiet_NaN();  ///< what it was held to
  std::string detail;                                       ///< what was measured, where
};

struct CheckResult {
  std::string name;
  bool passed = true;
  /// Not evaluated (an earlier failure made it meaningless, e.g. the file did not load).
  bool skipped = false;
  long checked = 0;
  long failed = 0;
  Offender worst;
  std::string message;
};

struct DatabaseSummary {
  std::string name, model, vehicle;
  std::string hash;  ///< problem hash, 16 hex digits
  int tables = 0;
  long entries = 0;
  long oriented = 0;
};

/// Exit codes: 0 every check passed; 1 the artifact is there but wrong (a check failed);
/// 2 nothing could be judged (bad arguments, missing file, not an epc artifact).
enum class Verdict : int { kValid = 0, kInvalid = 1, kUnusable = 2 };

struct ValidationReport {
  std::string file;
  Verdict verdict = Verdict::kUnusable;
  std::string error;  ///< why the verdict is kUnusable; empty otherwise
  std::vector<CheckResult> checks;
  std::vector<DatabaseSummary> databases;

  bool valid() const { return verdict == Verdict::kValid; }
  int exit_code() const { return static_cast<int>(verdict); }
  /// The check of that name, or nullptr.
  const CheckResult* find(const std::string& name) const;
};

/// Tolerances of the recomputation checks (docs/validate.md explains each).
struct ValidationTolerances {
  double symmetry = 1e-10;      ///< max|H - H'| / max|H|
  double definiteness = 1e-12;  ///< lambda_min(H) / lambda_max(H) must exceed this
  double cached_matrix = 1e-8;  ///< max|M_stored - M| / max|M|
  double independence = 1e-10;  ///< smallest singular value of the normalized L^-1 Gamma_a'
  double ipopt = 1e-12;         ///< Ipopt's own tolerance at the witnesses
  double multiplier = 1e-6;     ///< lambda_i > this * max(1, max lambda): strongly active
  double tight = 1e-6;          ///< |Gamma_i U - gamma_i| <= this * max(1, |gamma_i|): tight
  double plan = 1e-6;           ///< max|U - U*| <= this * max(1, max|U*|)
  /// max|A - A_d|, max|B - B_d| <= this * max(1, max|A_d|) (resp. B_d): A_d, B_d the stored
  /// model re-discretized at the stored vehicle and dt.
  double model = 1e-9;
  double max_mass = 1e3;  ///< vehicle mass [kg] above which no multirotor is meant
};

/// A database a config builds: what it is (for messages) and the problem hash it must have.
struct ExpectedDatabase {
  std::string what;
  std::uint64_t hash = 0;
};

struct ValidateOptions {
  /// Random parameters near the witnesses compared against a fresh QP solve.
  int samples = 200;
  std::uint64_t seed = 0;
  /// Noise on theta: theta_i + perturbation * max(|theta_i|, 1e-3 max_j |theta_j|) * N(0, 1).
  double perturbation = 1e-3;
  /// The hash every database must have (from a config); none: only the stored hash is checked
  /// against the content.
  std::optional<std::uint64_t> expected_hash;
  std::string expected_hash_source;  ///< where it came from (a config path), for messages
  /// The databases a config builds (config_databases): when not empty, every one must be in
  /// the artifact and every database of the artifact must be one of them (by problem hash);
  /// replaces expected_hash.
  std::vector<ExpectedDatabase> expected_databases;
  ValidationTolerances tolerances;
};

}  // namespace epc::compiler
