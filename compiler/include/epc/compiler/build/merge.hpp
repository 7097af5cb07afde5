#pragma once
// The compiler's merge entry point, what `epc merge A.h5 B.h5 ... -o OUT.h5` does: the union
// of databases built for the same problem (shards of one build, or builds over different
// trajectory sets), entries deduplicated by active set, visits and Phi summed, Omega and the
// cold order recomputed. Databases are matched by name; every input must hold the same names
// with the same problem hash.
#include <string>
#include <vector>

#include "epc/db/database_data.hpp"

namespace epc::compiler {

struct MergeOptions {
  std::vector<std::string> inputs;  ///< artifacts, merged in this order (at least two)
  std::string output;               ///< the artifact to write
  int max_per_table = 0;            ///< keep at most this many entries per table; 0: all
  /// The artifact's created_utc; empty: SOURCE_DATE_EPOCH's (fixed_timestamp()), else now.
  std::string created_utc;
};

/// What a merge did. `exit_code` is the command line's: 0 written, 1 the write failed, 2 an
/// input that cannot be merged; `error` says why.
struct MergeResult {
  int exit_code = 0;
  std::string error;
  std::vector<DatabaseData> databases;  ///< as written
  int inputs = 0;
};

/// Merges `options.inputs` into `options.output`. The additive exploration counts
/// (trajectories, ticks, misses, QP failures) are summed; the other statistics describe one
/// build and are dropped; "merge.inputs" records the number of inputs. Allocates.
MergeResult merge_databases(const MergeOptions& options);

}  // namespace epc::compiler
