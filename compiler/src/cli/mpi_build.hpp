#pragma once
// `mpirun -np K epc build ...`: the ranks of one job explore one build. Rank 0 runs the build
// as a single process would (configs, checkpoints, merge, refinement, evaluation, the
// artifact); it hands the exploration's trajectories out in small batches to ranks 1..K-1 as
// they become free, and they fly them on their own threads and send the experiences back.
// The refinement's restart flights and the replays of a set under a database (the
// refinement's validation rounds, the evaluation and its size curve) are handed out the same
// way: for a replay rank 0 sends each rank the database once, the rank sends back per
// trajectory only what rank 0 needs (FlightSummary). Rank 0 merges everything in trajectory
// order, so the artifact is byte-identical to `epc build --threads 1` whatever K and the
// threads per rank (docs/exploration.md, "Builds on a cluster").
#include <atomic>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "epc/compiler/build/build.hpp"

namespace epc::cli {

/// Whether this process was started by an MPI launcher (mpirun, srun) as one of several
/// ranks, from the launcher's environment; false for a plain `epc build`.
bool launched_as_ranks();

/// Whether this program was built with MPI (EPC_WITH_MPI).
bool built_with_mpi();

using compiler::ReplaySetId;

/// The job's communicator for the duration of a build: MPI_Init on construction,
/// MPI_Finalize on destruction. Only with built_with_mpi(). compiler::build_databases() uses
/// it through compiler::BuildRanks.
class RankSession : public compiler::BuildRanks {
 public:
  RankSession();
  ~RankSession() override;
  RankSession(const RankSession&) = delete;
  RankSession& operator=(const RankSession&) = delete;
  int rank() const override { return rank_; }
  int size() const override { return size_; }

  /// Rank 0: a batch flier that spreads each batch over ranks 1..size-1, `chunk` items at a
  /// time per request. Per-rank figures accumulate in busy_seconds / bytes.
  /// A rank that fails (interrupted, or its results do not decode) sets `cancel`: the build
  /// then stops as on a signal.
  compiler::BatchFlier coordinator(const DatabaseData& base, int chunk,
                                   std::atomic<bool>* cancel) override;
  /// Rank 0: the same for the refinement's restart flights.
  compiler::RestartBatchFlier restart_coordinator(const DatabaseData& base, int chunk,
                                                  std::atomic<bool>* cancel) override;
  /// Rank 0: replays of the set `set` (of `count` trajectories) under the database given to
  /// each call, spread over the ranks `chunk` trajectories at a time.
  compiler::RemoteReplay replay_coordinator(ReplaySetId set, int count, int chunk,
                                            std::atomic<bool>* cancel) override;
  /// Rank 0: tells every other rank that the build is over.
  void release_workers();
  /// Rank 0, once the build stops early (a signal, a failed rank): asks every other rank to
  /// stop and waits up to `grace_s` for each to answer. Returns what went wrong on the
  /// ranks, naming them ("rank 2 of 3 stopped answering: ...", "rank 1 of 3 was
  /// interrupted"), or "" when every rank answered and none failed; with `signalled_here`
  /// (a signal reached rank 0 too: the whole job's) only ranks that did not answer count.
  std::string account_for_ranks(bool signalled_here, double grace_s);
  std::string account_for_ranks(bool signalled_here) override {
    return account_for_ranks(signalled_here, 0.5);
  }
  /// Ranks 1..size-1: fly what rank 0 sends (trajectories of `ex`, restart flights of
  /// `restarts` when the build refines, replays of `sets[id]` where given) until it releases
  /// them, on `threads` threads.
  int serve(const compiler::Exploration& ex, const compiler::RestartFlier* restarts,
            const std::vector<const compiler::ReplaySet*>& sets, const DatabaseData& base,
            int threads, const std::atomic<bool>* cancel) override;

  /// Per rank (index = rank): seconds spent flying and bytes of experience and replay figures
  /// sent, as rank 0 saw them (rank 0 itself flies nothing).
  const std::vector<double>& busy_seconds() const { return busy_; }
  const std::vector<double>& bytes() const { return bytes_; }
  /// Rank 0's replays: how many, the trajectories flown, the bytes of databases sent and of
  /// figures received (all ranks).
  struct ReplayTraffic {
    int replays = 0;
    long flights = 0;
    double database_bytes = 0, figure_bytes = 0;
  };
  const ReplayTraffic& replay_traffic() const { return traffic_; }
  /// Rank 0: seconds spent handing out work and waiting for it (the rest of its time is the
  /// build's serial part).
  double wait_seconds() const { return wait_seconds_; }

 private:
  // Rank 0: hands out n items, `chunk` at a time, through send(rank, first, count); each
  // answer's item bytes go to accept(position, bytes). False when cancelled or a rank
  // failed (failure_ says which).
  bool spread(int n, int chunk, const std::function<void(int, int, int)>& send,
              const std::function<bool(int, const std::string&)>& accept, std::atomic<bool>* cancel,
              double* received = nullptr);
  int rank_ = 0, size_ = 1;
  bool released_ = false, accounted_ = false;
  std::string failure_;
  std::vector<double> busy_, bytes_;
  ReplayTraffic traffic_;
  double wait_seconds_ = 0.0;
  int generation_ = 0;                // of the database a replay flies under
  std::vector<int> generation_sent_;  // per rank: the last generation it was sent
};

}  // namespace epc::cli
