#pragma once
// The compiler's build entry point: what `epc build` does, as a library call. One call loads
// the build config, explores its trajectories in the closed-loop simulation (report Alg. 3),
// refines, prunes to the budget, writes the artifact (outer database, and a cascaded build's
// inner one), evaluates it on the held-out set and writes it again with the evaluation's
// figures. Long builds checkpoint and resume; `from` grows an existing database; a cluster
// job (BuildRanks) spreads the flights over its ranks. The command line and the Python module
// call this; they parse, present the progress and print the result.
//
//   compiler::BuildOptions o;
//   o.config = "datasets/configs/ci_small.yaml";
//   o.output = "db.h5";
//   o.threads = 4;
//   const compiler::BuildResult r = compiler::build_databases(o);
//   if (r.exit_code != 0) std::fprintf(stderr, "epc build: %s\n", r.error.c_str());
#include <atomic>
#include <csignal>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "epc/compiler/explore/cascaded_plants.hpp"
#include "epc/compiler/explore/evaluate.hpp"
#include "epc/compiler/explore/exploration.hpp"
#include "epc/compiler/explore/inner_exploration.hpp"
#include "epc/compiler/explore/refinement.hpp"
#include "epc/compiler/explore/table_budget.hpp"
#include "epc/compiler/timestamp.hpp"
#include "epc/db/database_data.hpp"

namespace epc::compiler {

/// The replay sets of a cluster build, the same on every rank (ReplaySet).
enum ReplaySetId : int { kValidationSet = 0, kEvaluationSet = 1 };

/// The ranks of a cluster job, as a build uses them: rank 0 builds and hands flights out, the
/// others fly them (the command line implements it over MPI, cli/mpi_build.hpp). The build
/// stays byte-identical to a one-process build whatever the number of ranks.
class BuildRanks {
 public:
  virtual ~BuildRanks() = default;
  virtual int rank() const = 0;
  virtual int size() const = 0;
  /// Rank 0: a batch flier that spreads the exploration's batches over the other ranks.
  /// A rank that fails sets `cancel`: the build then stops as on a signal.
  virtual BatchFlier coordinator(const DatabaseData& base, int chunk,
                                 std::atomic<bool>* cancel) = 0;
  /// Rank 0: the same for the refinement's restart flights.
  virtual RestartBatchFlier restart_coordinator(const DatabaseData& base, int chunk,
                                                std::atomic<bool>* cancel) = 0;
  /// Rank 0: replays of the set `set` (of `count` trajectories) under a database.
  virtual RemoteReplay replay_coordinator(ReplaySetId set, int count, int chunk,
                                          std::atomic<bool>* cancel) = 0;
  /// Rank 0, once the build stops early: what went wrong on the ranks, or "" when nothing
  /// did (with `signalled_here`, a signal reached rank 0 too: only silent ranks count).
  virtual std::string account_for_ranks(bool signalled_here) = 0;
  /// Ranks 1..size-1: fly what rank 0 sends until it releases them; the process's exit code.
  virtual int serve(const Exploration& ex, const RestartFlier* restarts,
                    const std::vector<const ReplaySet*>& sets, const DatabaseData& base,
                    int threads, const std::atomic<bool>* cancel) = 0;
};

struct BuildResult;

/// What a build tells its caller while it runs; every member may be left empty.
struct BuildEvents {
  /// A progress line (without the "epc build: " the command line puts before it).
  std::function<void(const std::string&)> note;
  /// A line the caller shows even when it shows no progress (a checkpoint not written).
  std::function<void(const std::string&)> warning;
  /// The exploration starts, with `already_done` trajectories merged (a resumed build).
  std::function<void(int already_done)> exploration_started;
  /// After each merged batch, and once more with `last` when the exploration ends.
  std::function<void(const ExplorationProgress&, bool last)> progress;
  /// `true`: a signal should set BuildOptions::cancel (the build then stops with a checkpoint,
  /// or finishes the write in progress); `false`: nothing is left to save, a signal may end
  /// the process at once.
  std::function<void(bool)> catch_signals;
  /// The artifact is written (its databases without the evaluation's figures yet).
  std::function<void(const BuildResult&)> written;
  /// The held-out evaluation and its size curve are done; the artifact is written again next.
  std::function<void(const BuildResult&)> evaluated;
};

struct BuildOptions {
  std::string config;  ///< the build config (datasets/configs/*.yaml)
  std::string output;  ///< the artifact to write
  int threads = 0;     ///< 0: every core
  std::uint64_t seed = 0;
  std::string shard = "0/1";            ///< "I/N": explore the trajectories i with i % N == I
  bool resume = false;                  ///< continue from the checkpoint
  std::string checkpoint;               ///< empty: OUTPUT.checkpoint
  double checkpoint_interval = 0;       ///< seconds; 0: the exploration config's
  std::string name;                     ///< the database's name; empty: the problem's model
  std::vector<std::string> references;  ///< logs explored after the config's families
  std::string from;                     ///< an artifact whose database this build grows
  bool evaluate = true;                 ///< the held-out evaluation after the first write
  /// The artifact's created_utc; empty: SOURCE_DATE_EPOCH's (fixed_timestamp()), else now.
  std::string created_utc;
  /// Stops the build at its next safe point (the caller's signal handler sets it); the
  /// number of the signal that set it, if one did (else 0), goes into the messages.
  std::atomic<bool>* cancel = nullptr;
  const volatile std::sig_atomic_t* signal = nullptr;
  /// A cluster job: set when this process is one of several ranks. `join_ranks` (empty when
  /// the program has no cluster support) joins them; the caller owns what it returns.
  bool launched_as_ranks = false;
  std::function<BuildRanks*()> join_ranks;
  BuildEvents events;
};

/// The figures of the exploration part, for the summary.
struct BuildFigures {
  int trajectories = 0;  ///< flown by this process (not counting a resumed part)
  long ticks = 0;
  double explore_seconds = 0, total_seconds = 0;
  int threads = 1;
  double refine_seconds = 0;  ///< 0: no refinement
  std::string from;           ///< the artifact grown, or empty
  std::string validation;     ///< the refinement's validation set, or empty
};

/// What a build did. `exit_code` is the command line's: 0 built, 1 failed, 2 unusable input,
/// 128 + signal when interrupted (the checkpoint then holds the progress); `error` says why.
struct BuildResult {
  int exit_code = 0;
  std::string error;
  std::string output;
  /// The outer database as the summary describes it (without the evaluation's figures).
  DatabaseData database;
  /// As written last: the outer database (with the evaluation's figures once evaluated) and a
  /// cascaded build's inner database.
  std::vector<DatabaseData> databases;
  std::string stop_reason;  ///< why the exploration stopped
  BuildFigures figures;
  bool has_inner = false;
  InnerExplorationResult inner;
  double inner_seconds = 0;
  /// The held-out evaluation (only when `evaluated`).
  bool evaluated = false;
  std::string evaluation_file;
  EvaluationResult evaluation;
  CoverageInterval interval;
  double evaluation_seconds = 0;
  std::string evaluation_set;  ///< describe_families() of the evaluation set
  /// References the evaluation shares with the exploration (or refinement): each makes the
  /// estimate optimistic.
  std::vector<std::string> shared;
  bool refined = false;  ///< the refinement's validation set counts as explored
  std::vector<SizePoint> size_curve;
  InnerLoopCounts inner_evaluation;  ///< a cascaded build's inner counts of the evaluation
  int ranks = 1;                     ///< ranks of the job (1: one process)
  double merge_seconds = 0;          ///< rank 0's time merging the ranks' flights
};

/// Builds `options.config` into `options.output` (see the top of this header). Throws
/// ConfigError for a config or a reference log that does not load; every other problem is
/// in the result. Allocates.
BuildResult build_databases(const BuildOptions& options);

}  // namespace epc::compiler
