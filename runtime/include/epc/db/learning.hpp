#pragma once
// Learning mode (report Alg. 1 lines 15-23, Alg. 3): the database grows while the vehicle
// flies, without ever making the control thread wait, lock or allocate.
//
//   control thread                         worker thread
//   --------------                         -------------
//   adopt a published snapshot             pop misses: solve the full condensed QP exactly,
//   query it (QueryWorkspace::query)         DatabaseBuilder::observe (blocks, mirrors, dedup)
//   miss     -> miss ring (theta, g)       pop transitions: visits and Phi (Alg. 3 line 12)
//   database -> transition ring            evict to the maximum table size, finish(),
//                                            Database::create, a QueryWorkspace for it
//                                          publish; destroy what the control thread retired
//
// Both rings are fixed-capacity single-producer/single-consumer queues allocated at
// creation; when one is full the record is dropped and counted. A snapshot (a Database and a
// QueryWorkspace sized for it) is handed over through two atomic pointer slots:
//   pending   worker -> control: the newest snapshot, replaced by the worker until taken;
//   retired   control -> worker: the snapshot the control thread stopped using.
// The control thread takes `pending` only when `retired` is empty, so it never has to free
// anything; the worker empties `retired` on every pass.
//
// Controller ids. The control thread tags every record with the id epoch of the snapshot it
// queried. Adding controllers only appends ids, so every snapshot of one epoch numbers its
// controllers like the worker's builder; an eviction renumbers them and starts a new epoch.
// The worker keeps the renumberings of the last 16 epochs and translates older records
// through them, so that hits in flight during an eviction still count; a record of a removed
// controller or of an older epoch is dropped (counted as stale). A tick is counted once: a
// database tick by its transition records, a miss by the worker's observe() of the exact
// optimum (visits of every block, and Phi from the block's previous controller).
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "epc/db/builder.hpp"
#include "epc/db/query.hpp"
#include "epc/qp/dual_active_set.hpp"

namespace epc {

/// Bounded lock-free single-producer/single-consumer queue of preallocated slots of T.
/// Exactly one thread may push and exactly one (other) thread may pop; size() and empty()
/// may be called from any thread. Records are written and read in place, so a T holding
/// dynamic storage (an Eigen vector sized at construction) moves through the ring without
/// allocating.
template <class T>
class SpscRing {
 public:
  /// `capacity` (>= 1) slots, each a copy of `prototype`. Allocates.
  explicit SpscRing(std::size_t capacity, const T& prototype = T{})
      : slots_(capacity < 1 ? 1 : capacity, prototype) {}
  SpscRing(const SpscRing&) = delete;
  SpscRing& operator=(const SpscRing&) = delete;

  /// Producer only. Calls write(T&) on the next free slot and publishes it; returns false,
  /// without calling write, when the ring is full. Never blocks; does not allocate unless
  /// `write` does.
  template <class F>
  bool try_push(F&& write) {
    const std::size_t h = head_.load(std::memory_order_relaxed);
    if (h - tail_cache_ == slots_.size()) {
      tail_cache_ = tail_.load(std::memory_order_acquire);
      if (h - tail_cache_ == slots_.size()) return false;
    }
    write(slots_[h % slots_.size()]);
    head_.store(h + 1, std::memory_order_release);
    return true;
  }

  /// Consumer only. Calls read(T&) on the oldest record and frees its slot; returns false,
  /// without calling read, when the ring is empty. Never blocks; does not allocate unless
  /// `read` does.
  template <class F>
  bool try_pop(F&& read) {
    const std::size_t t = tail_.load(std::memory_order_relaxed);
    if (t == head_cache_) {
      head_cache_ = head_.load(std::memory_order_acquire);
      if (t == head_cache_) return false;
    }
    read(slots_[t % slots_.size()]);
    tail_.store(t + 1, std::memory_order_release);
    return true;
  }

  std::size_t capacity() const { return slots_.size(); }
  /// Records pushed and not yet popped; exact when neither side is active. Any thread.
  std::size_t size() const {
    const std::size_t t = tail_.load(std::memory_order_acquire);
    return head_.load(std::memory_order_acquire) - t;
  }
  bool empty() const { return size() == 0; }

 private:
  std::vector<T> slots_;
  // Monotonic counters (slot = counter % capacity); producer and consumer state on separate
  // cache lines so that the two threads do not invalidate each other's line on every call.
  alignas(64) std::atomic<std::size_t> head_{0};  // written by the producer
  std::size_t tail_cache_ = 0;                    // producer's last view of tail_
  alignas(64) std::atomic<std::size_t> tail_{0};  // written by the consumer
  std::size_t head_cache_ = 0;                    // consumer's last view of head_
};

struct LearningOptions {
  /// Misses the ring holds until the worker takes them (one record: theta, g and the
  /// previous controller of every block). A miss that finds the ring full is dropped.
  std::size_t miss_capacity = 1024;
  /// Per-block observations of database ticks the ring holds (one per block and tick).
  std::size_t transition_capacity = 16384;
  /// Most entries (stored active sets) per table in any published snapshot; 0 = unbounded.
  std::size_t max_table_entries = 0;
  /// Which entries go when a table is over max_table_entries.
  enum class Eviction : int {
    /// Fewest visits, with one new entry admitted (DatabaseBuilder::evict_to).
    kFewestVisits = 0,
    /// Report Alg. 1: importance is the time of the last use (line 10), the least important
    /// goes (lines 19-20). The time is the control thread's count of queries: every record
    /// carries it, the worker keeps the latest per controller
    /// (DatabaseBuilder::use_last_use_importance), and every published Database's importance
    /// (its importance order, where a snapshot's QueryOrder::kLastUse list starts) is it.
    kLeastRecentlyUsed = 1,
  };
  Eviction eviction = Eviction::kFewestVisits;
  /// Most misses folded in before a snapshot is published (bounds how stale it gets).
  int max_misses_per_snapshot = 64;
  /// When only visits and transitions changed (the ordering follows them), publish at most
  /// this often; zero publishes only when controllers were added or evicted (and on flush()).
  std::chrono::milliseconds publish_interval{250};
  /// How long the idle worker waits before it looks at the rings again. The control
  /// thread never signals the worker (that would be a system call on the tick).
  std::chrono::microseconds idle_wait{1000};
  /// Warm-start each of the worker's exact solves from the previous miss's active set.
  bool warm_start = true;
  /// Anticipation beyond Alg. 1 (0: off, Alg. 1 as the report states it): after a miss the
  /// worker also solves the QPs of the next `anticipation_steps` prediction steps along the
  /// miss's optimal plan (epc/control/parameter_prediction.hpp) and stores their active sets
  /// too, so that a manoeuvre's next sets are in the database before the vehicle first meets
  /// them. Each step costs one exact solve on the worker; the control thread is unchanged.
  int anticipation_steps = 0;
  /// Solves per prediction step along the plan (the step divided evenly; the reference and
  /// the state interpolated within it), for active sets that change faster than the step.
  int anticipation_substeps = 1;
  /// Also after a miss: this many QPs at the miss's parameters with the estimate moved by a
  /// seeded Gaussian error of standard deviations perturbation_sigma (nx), the neighbourhood
  /// the next ticks' estimates fall in (epc/control/parameter_prediction.hpp).
  int perturbations = 0;
  Vec perturbation_sigma;
  QpSettings qp;             ///< the worker's exact solver
  DatabaseOptions database;  ///< for every published Database
};

/// Counters of a LearningController. Each is written by one thread and read by any.
struct LearningStatistics {
  // Control thread.
  std::uint64_t queries = 0;              ///< query() calls
  std::uint64_t misses_queued = 0;        ///< ticks not answered by the database, queued
  std::uint64_t misses_dropped = 0;       ///< ... dropped because the miss ring was full
  std::uint64_t transitions_queued = 0;   ///< per-block observations of database ticks, queued
  std::uint64_t transitions_dropped = 0;  ///< ... dropped because the transition ring was full
  std::uint64_t snapshots_adopted = 0;    ///< snapshots the control thread switched to
  // Worker.
  std::uint64_t misses_solved = 0;        ///< misses whose exact QP was optimal and folded in
  std::uint64_t solve_failures = 0;       ///< misses whose exact QP was not optimal (infeasible)
  std::uint64_t stale_records = 0;        ///< records of removed controllers or too old epochs
  std::uint64_t controllers_added = 0;    ///< table entries added
  std::uint64_t anticipated_added = 0;    ///< ... of them from anticipated parameters
  std::uint64_t controllers_evicted = 0;  ///< table entries removed by eviction
  std::uint64_t snapshots_published = 0;
  std::uint64_t publish_failures = 0;  ///< Database::create rejected a build (see last_error)
  std::uint64_t largest_table_published = 0;  ///< most entries of one table in any snapshot
  /// Wall time [ns] of the worker's exact solves of the misses and of folding them in (Alg. 1
  /// line 18, the report's "PE add" without the hand-over), and of building the snapshots
  /// (eviction, finish(), Database::create, the workspace).
  std::uint64_t solve_ns = 0;
  std::uint64_t publish_ns = 0;
};

/// The control thread's view of a database that grows online (learning mode, see the top of
/// this file). Owns the current snapshot, the control thread's QueryWorkspace, the two
/// rings and the worker thread.
///
/// Thread-safety: query(), database() and workspace() belong to one control thread (one at
/// a time: handing it to another thread needs the caller's own synchronization);
/// snapshot(), statistics() and last_error() may be called from any thread; stop(),
/// pause_worker(), resume_worker() and flush() block and must not be called from the
/// worker (they are not meant for a real-time tick either).
class LearningController {
 public:
  /// Starts from `initial` (its tables may be empty: growth from nothing; or an artifact's
  /// content: growth of an existing database) and starts the worker. Returns nullptr and a
  /// message when `initial` does not make a valid Database or an option is out of range.
  /// Allocates everything the control thread will ever use.
  static std::unique_ptr<LearningController> create(DatabaseData initial,
                                                    const LearningOptions& options,
                                                    std::string* error);
  /// Stops and joins the worker, then frees every snapshot.
  ~LearningController();
  LearningController(const LearningController&) = delete;
  LearningController& operator=(const LearningController&) = delete;

  /// Control thread. One tick: first switches to the newest published snapshot if there is
  /// one and the worker has freed the one retired before (a few atomic operations; the
  /// previous controllers and fallback warm starts restart, because ids change), then
  /// exactly QueryWorkspace::query on it (p: MpcParameters::nominal sizes; u0 (nu) receives
  /// the command). On a miss (status kFallback or kLastResort) the
  /// tick's stacked theta and g and every block's previous controller go to the miss ring;
  /// on a database hit every block's transition (previous -> current controller) goes to the
  /// transition ring. A full ring drops the record and counts it. Never blocks, never
  /// allocates, never frees.
  QueryResult query(const MpcParameters& p, const QueryOptions& options, VecRef u0);

  /// Control thread: the database the last query() used (valid until the next query()).
  const Database& database() const;
  /// Control thread: its workspace on that database (previous controllers, plan).
  const QueryWorkspace& workspace() const;

  /// Any thread: the most recently published database (the control thread switches to it
  /// at its next query), or the initial one. Write it back as an artifact through data().
  /// Takes a mutex the control thread never takes. Allocates nothing; copies a shared_ptr.
  std::shared_ptr<const Database> snapshot() const;
  /// Any thread. Does not allocate.
  LearningStatistics statistics() const;
  /// Any thread: the message of the last rejected build (empty if none). Allocates.
  std::string last_error() const;

  /// Stops the worker after its current step and joins it; idempotent. Queued records are
  /// left unprocessed; query() keeps answering from the current snapshot (misses are then
  /// dropped once the ring is full).
  void stop();
  /// True until stop().
  bool running() const;

  /// Parks the worker between two steps and returns once it is parked (at once if it is
  /// stopped). While parked it neither allocates nor publishes: a test can count the control
  /// thread's allocations with the allocation counter, which sees every thread.
  void pause_worker();
  void resume_worker();
  /// Blocks until the worker has folded in every record queued before the call and
  /// published a snapshot that holds them (visits and transitions included), and has freed
  /// the snapshot the control thread retired. Call it while the control thread is not
  /// querying (e.g. from the control thread between ticks). Returns false after `timeout`,
  /// or when the worker is paused or stopped.
  bool flush(std::chrono::milliseconds timeout);

 private:
  struct Snapshot;
  struct Worker;
  /// One miss: the tick's stacked parameters and the controller each block used on the tick
  /// before (in the id epoch `epoch`).
  struct MissRecord {
    Vec theta;  ///< theta_size
    Vec g;      ///< bound_size
    std::vector<int> previous;
    std::uint64_t epoch = 0;
    std::uint64_t time = 0;  ///< the control thread's query count at this tick (>= 1)
  };
  /// One block of one database tick: a visit of `to` and, if from >= 0, a transition.
  struct TransitionRecord {
    int table = 0;
    int from = -1;
    int to = -1;
    std::uint64_t epoch = 0;
    std::uint64_t time = 0;  ///< as MissRecord::time
  };
  // Single-writer counters; the writer increments with a relaxed load and store.
  struct alignas(64) ControlCounters {
    std::atomic<std::uint64_t> queries{0}, misses_queued{0}, misses_dropped{0},
        transitions_queued{0}, transitions_dropped{0}, snapshots_adopted{0};
  };
  struct alignas(64) WorkerCounters {
    std::atomic<std::uint64_t> misses_solved{0}, solve_failures{0}, stale_records{0},
        controllers_added{0}, anticipated_added{0}, controllers_evicted{0}, snapshots_published{0},
        publish_failures{0}, largest_table_published{0}, solve_ns{0}, publish_ns{0};
  };

  static MissRecord miss_prototype(std::size_t blocks, const ParameterLayout& layout);
  LearningController(const LearningOptions& options, std::size_t blocks,
                     const ParameterLayout& layout);
  void adopt_pending();
  void worker_main();
  void destroy_retired();
  bool fold_misses(Worker& w);
  void anticipate(Worker& w, std::uint64_t time);
  bool fold_transitions(Worker& w);
  bool publish(Worker& w);

  const LearningOptions options_;

  // Control thread only.
  Snapshot* current_ = nullptr;
  std::vector<int> previous_;  // per block: controller of the tick before this one
  std::uint64_t clock_ = 0;    // queries so far: the time of Alg. 1's importance

  // Shared, lock-free.
  SpscRing<MissRecord> misses_;
  SpscRing<TransitionRecord> transitions_;
  std::atomic<Snapshot*> pending_{nullptr};
  std::atomic<Snapshot*> retired_{nullptr};
  ControlCounters control_counters_;
  WorkerCounters worker_counters_;

  // Worker thread only (created before it starts).
  std::unique_ptr<Worker> worker_state_;

  // Coordination with the threads that are not the control thread.
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  bool stop_requested_ = false;
  bool pause_requested_ = false;
  bool paused_ = false;
  std::uint64_t flush_requested_ = 0;
  std::uint64_t flush_done_ = 0;
  std::shared_ptr<const Database> published_;
  std::string last_error_;
  std::mutex stop_mutex_;  // serializes stop() callers around join()
  std::thread worker_;
  std::atomic<bool> running_{false};
};

}  // namespace epc
