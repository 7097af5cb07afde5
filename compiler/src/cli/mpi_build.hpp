#pragma once
// `mpirun -np K epc build ...`: the ranks of one job explore one build. Rank 0 runs the build
// as a single process would (configs, checkpoints, merge, refinement, evaluation, the
// artifact); it hands the exploration's trajectories out in small batches to ranks 1..K-1 as
// they become free, and they fly them on their own threads and send the experiences back.
// Rank 0 merges them in trajectory order, so the artifact is byte-identical to `epc build
// --threads 1` whatever K and the threads per rank (docs/exploration.md, "Builds on a
// cluster").
#include <atomic>
#include <functional>
#include <memory>
#include <string>

#include "epc/compiler/explore/exploration.hpp"
#include "epc/compiler/explore/refinement.hpp"

namespace epc::cli {

/// Whether this process was started by an MPI launcher (mpirun, srun) as one of several
/// ranks, from the launcher's environment; false for a plain `epc build`.
bool launched_as_ranks();

/// Whether this program was built with MPI (EPC_WITH_MPI).
bool built_with_mpi();

/// The job's communicator for the duration of a build: MPI_Init on construction,
/// MPI_Finalize on destruction. Only with built_with_mpi().
class RankSession {
 public:
  RankSession();
  ~RankSession();
  RankSession(const RankSession&) = delete;
  RankSession& operator=(const RankSession&) = delete;
  int rank() const { return rank_; }
  int size() const { return size_; }

  /// Rank 0: a batch flier that spreads each batch over ranks 1..size-1, `chunk` items at a
  /// time per request. Per-rank figures accumulate in busy_seconds / bytes.
  compiler::BatchFlier coordinator(const DatabaseData& base, int chunk,
                                   const std::atomic<bool>* cancel);
  /// Rank 0: the same for the refinement's restart flights.
  compiler::RestartBatchFlier restart_coordinator(const DatabaseData& base, int chunk,
                                                  const std::atomic<bool>* cancel);
  /// Rank 0: tells every other rank that the exploration is over.
  void release_workers();
  /// Ranks 1..size-1: fly what rank 0 sends (trajectories of `ex`, restart flights of
  /// `restarts` when the build refines) until it releases them, on `threads` threads.
  int serve(const compiler::Exploration& ex, const compiler::RestartFlier* restarts,
            const DatabaseData& base, int threads, const std::atomic<bool>* cancel);

  /// Per rank (index = rank): seconds spent flying and bytes of experience sent, as rank 0
  /// saw them (rank 0 itself flies nothing).
  const std::vector<double>& busy_seconds() const { return busy_; }
  const std::vector<double>& bytes() const { return bytes_; }

 private:
  // Rank 0: hands out n flights, `chunk` at a time, through send(rank, first, count) and
  // collects the experiences in order. False when cancelled or a rank failed.
  bool spread(int n, int chunk, const std::function<void(int, int, int)>& send,
              const DatabaseData& base, std::vector<compiler::FlightExperience>& out,
              const std::atomic<bool>* cancel);
  int rank_ = 0, size_ = 1;
  bool released_ = false;
  std::vector<double> busy_, bytes_;
};

}  // namespace epc::cli
