#include "epc/db/learning.hpp"

#include <algorithm>
#include <deque>
#include <random>

#include "epc/control/parameter_prediction.hpp"

namespace epc {
namespace {

// Single-writer counter: a relaxed load and store instead of a locked read-modify-write.
void bump(std::atomic<std::uint64_t>& c, std::uint64_t n = 1) {
  c.store(c.load(std::memory_order_relaxed) + n, std::memory_order_relaxed);
}

std::uint64_t elapsed_ns(std::chrono::steady_clock::time_point since) {
  return static_cast<std::uint64_t>(
      std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now() - since)
          .count());
}

}  // namespace

LearningController::MissRecord LearningController::miss_prototype(std::size_t blocks,
                                                                  const ParameterLayout& layout) {
  MissRecord m;
  m.theta = Vec::Zero(layout.theta_size());
  m.g = Vec::Zero(layout.bound_size());
  m.previous.assign(blocks, -1);
  return m;
}

struct LearningController::Snapshot {
  std::shared_ptr<const Database> db;
  std::unique_ptr<QueryWorkspace> ws;  // refers to *db; destroyed first
  std::uint64_t epoch = 0;
};

// Everything the worker thread owns.
struct LearningController::Worker {
  // `params` is sized from the problem before `initial` moves into the builder.
  Worker(DatabaseData initial, const QpSettings& qp, const MissRecord& prototype)
      : params(MpcParameters::nominal(initial.problem)),
        next(params),
        x1(initial.problem.nx),
        u0(initial.problem.nu),
        delta(initial.problem.nx),
        builder(std::move(initial), /*keep_tables=*/true),
        solver(builder.mpc().n(), builder.mpc().m(), qp),
        h(builder.mpc().n()),
        gamma(builder.mpc().m()),
        miss(prototype) {}

  /// The current id of controller `id` of table t as numbered in `from_epoch`: -1 for a
  /// removed controller or a negative id, -2 when the epoch is too old to translate.
  int translate(std::uint64_t from_epoch, int t, int id) const {
    if (id < 0) return -1;
    if (from_epoch == epoch) return id;
    for (const Translation& tr : translations) {
      if (tr.epoch != from_epoch) continue;
      const std::vector<int>& m = tr.to_current[static_cast<std::size_t>(t)];
      return static_cast<std::size_t>(id) < m.size() ? m[static_cast<std::size_t>(id)] : -1;
    }
    return -2;
  }

  /// After an eviction with `renumbering` (DatabaseBuilder::last_eviction_map): starts a new
  /// epoch and keeps the way back from the recent ones.
  void new_epoch(const std::vector<std::vector<int>>& renumbering) {
    for (Translation& tr : translations)
      for (std::size_t t = 0; t < tr.to_current.size(); ++t)
        for (int& id : tr.to_current[t])
          if (id >= 0) id = renumbering[t][static_cast<std::size_t>(id)];
    translations.push_back(Translation{epoch, renumbering});
    if (translations.size() > kKeptEpochs) translations.pop_front();
    ++epoch;
  }

  MpcParameters params;
  MpcParameters next;  // anticipated parameters (LearningOptions::anticipation_steps)
  Vec x1, u0, delta;   // their predicted state step, the plan's first input, an estimate error
  std::vector<int> miss_warm;
  DatabaseBuilder builder;
  DualActiveSetQp solver;
  Vec h, gamma;
  MissRecord miss;  // the record being folded in, copied out of its ring slot
  std::vector<int> warm, oriented;
  bool structure_changed = false;  // controllers added since the last publish
  bool counts_changed = false;     // visits or Phi changed since the last publish
  std::chrono::steady_clock::time_point last_publish = std::chrono::steady_clock::now();

  // Id epochs. Records queued against an older snapshot are translated through the
  // renumberings since, so that an eviction does not lose the visits of the hits in flight
  // (without that, under churn, the controllers in heaviest use could be the ones evicted).
  struct Translation {
    std::uint64_t epoch = 0;
    std::vector<std::vector<int>> to_current;  // per table: id in `epoch` -> current id or -1
  };
  static constexpr std::size_t kKeptEpochs = 16;
  std::uint64_t epoch = 0;
  std::deque<Translation> translations;  // oldest first
};

LearningController::LearningController(const LearningOptions& options, std::size_t blocks,
                                       const ParameterLayout& layout)
    : options_(options),
      previous_(blocks, -1),
      misses_(options.miss_capacity, miss_prototype(blocks, layout)),
      transitions_(options.transition_capacity) {}

std::unique_ptr<LearningController> LearningController::create(DatabaseData initial,
                                                               const LearningOptions& options,
                                                               std::string* error) {
  auto fail = [&](const std::string& message) {
    if (error) *error = message;
    return std::unique_ptr<LearningController>();
  };
  if (options.miss_capacity < 1) return fail("options.miss_capacity: expected >= 1");
  if (options.transition_capacity < 1) return fail("options.transition_capacity: expected >= 1");
  if (options.max_misses_per_snapshot < 1)
    return fail("options.max_misses_per_snapshot: expected >= 1");
  if (options.eviction != LearningOptions::Eviction::kFewestVisits &&
      options.eviction != LearningOptions::Eviction::kLeastRecentlyUsed)
    return fail("options.eviction: expected kFewestVisits or kLeastRecentlyUsed");
  if (options.anticipation_steps < 0 || options.anticipation_steps > 100)
    return fail("options.anticipation_steps: expected 0..100 prediction steps");
  if (options.anticipation_substeps < 1 || options.anticipation_substeps > 100)
    return fail("options.anticipation_substeps: expected 1..100 per prediction step");
  if (options.perturbations < 0 || options.perturbations > 1000)
    return fail("options.perturbations: expected 0..1000 per miss");
  if (options.perturbations > 0) {
    const Vec& sig = options.perturbation_sigma;
    if (sig.size() != initial.problem.nx || !sig.allFinite() || (sig.array() < 0.0).any())
      return fail("options.perturbation_sigma: expected nx (" + std::to_string(initial.problem.nx) +
                  ") finite standard deviations >= 0 for the estimate errors");
  }
  if (options.publish_interval.count() < 0 || options.idle_wait.count() < 0)
    return fail("options.publish_interval, options.idle_wait: expected >= 0");

  std::string err;
  std::shared_ptr<const Database> db = Database::create(initial, &err, options.database);
  if (!db) return fail("initial database: " + err);

  const std::size_t blocks = db->blocks().blocks.size();
  std::unique_ptr<LearningController> lc(new LearningController(options, blocks, db->layout()));
  auto w = std::make_unique<Worker>(std::move(initial), options.qp,
                                    miss_prototype(blocks, db->layout()));
  if (options.eviction == LearningOptions::Eviction::kLeastRecentlyUsed)
    w->builder.use_last_use_importance();
  if (!w->solver.setup(w->builder.mpc().H(), w->builder.mpc().Gamma()))
    return fail("the condensed QP could not be set up (H not positive definite)");
  // The worker's ids must be the snapshot's: the builder keeps valid tables as they are.
  const std::vector<long> per_table = w->builder.entries_per_table();
  for (std::size_t t = 0; t < per_table.size(); ++t)
    if (per_table[t] != static_cast<long>(db->table(static_cast<int>(t)).oriented()))
      return fail("initial database: the builder renumbered table " + std::to_string(t));

  auto snap = std::make_unique<Snapshot>();
  snap->db = db;
  snap->ws = std::make_unique<QueryWorkspace>(*snap->db);
  snap->epoch = 0;
  lc->current_ = snap.release();
  lc->published_ = std::move(db);
  lc->worker_state_ = std::move(w);
  lc->running_.store(true);
  lc->worker_ = std::thread([p = lc.get()] { p->worker_main(); });
  return lc;
}

LearningController::~LearningController() {
  stop();
  delete current_;
  delete pending_.exchange(nullptr);
  delete retired_.exchange(nullptr);
}

// ---- control thread -------------------------------------------------------------------

void LearningController::adopt_pending() {
  if (pending_.load(std::memory_order_relaxed) == nullptr) return;
  // The retired slot holds at most one snapshot; until the worker has freed the last one,
  // keep querying the current snapshot rather than free anything here.
  if (retired_.load(std::memory_order_acquire) != nullptr) return;
  Snapshot* next = pending_.exchange(nullptr, std::memory_order_acq_rel);
  if (next == nullptr) return;
  retired_.store(current_, std::memory_order_release);
  current_ = next;
  bump(control_counters_.snapshots_adopted);
}

QueryResult LearningController::query(const MpcParameters& p, const QueryOptions& options,
                                      VecRef u0) {
  adopt_pending();
  Snapshot& s = *current_;
  const std::vector<int>& used = s.ws->controllers();
  std::copy(used.begin(), used.end(), previous_.begin());
  const QueryResult r = s.ws->query(p, options, u0);
  bump(control_counters_.queries);
  const std::uint64_t now_time = ++clock_;
  if (r.status == QueryStatus::kRejectedInput) return r;  // nothing to learn from
  const Database& db = *s.db;
  if (r.status == QueryStatus::kDatabase) {
    const std::vector<int>& now = s.ws->controllers();
    for (std::size_t b = 0; b < now.size(); ++b) {
      const bool ok = transitions_.try_push([&](TransitionRecord& t) {
        t.table = db.blocks().blocks[b].table;
        t.from = previous_[b];
        t.to = now[b];
        t.epoch = s.epoch;
        t.time = now_time;
      });
      bump(ok ? control_counters_.transitions_queued : control_counters_.transitions_dropped);
    }
    return r;
  }
  const bool ok = misses_.try_push([&](MissRecord& m) {
    db.layout().stack(p, m.theta, m.g);
    std::copy(previous_.begin(), previous_.end(), m.previous.begin());
    m.epoch = s.epoch;
    m.time = now_time;
  });
  bump(ok ? control_counters_.misses_queued : control_counters_.misses_dropped);
  return r;
}

const Database& LearningController::database() const {
  return *current_->db;
}

const QueryWorkspace& LearningController::workspace() const {
  return *current_->ws;
}

// ---- any thread ---------------------------------------------------------------------

std::shared_ptr<const Database> LearningController::snapshot() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return published_;
}

LearningStatistics LearningController::statistics() const {
  LearningStatistics s;
  const auto get = [](const std::atomic<std::uint64_t>& c) {
    return c.load(std::memory_order_relaxed);
  };
  const ControlCounters& c = control_counters_;
  s.queries = get(c.queries);
  s.misses_queued = get(c.misses_queued);
  s.misses_dropped = get(c.misses_dropped);
  s.transitions_queued = get(c.transitions_queued);
  s.transitions_dropped = get(c.transitions_dropped);
  s.snapshots_adopted = get(c.snapshots_adopted);
  const WorkerCounters& w = worker_counters_;
  s.misses_solved = get(w.misses_solved);
  s.solve_failures = get(w.solve_failures);
  s.stale_records = get(w.stale_records);
  s.controllers_added = get(w.controllers_added);
  s.anticipated_added = get(w.anticipated_added);
  s.controllers_evicted = get(w.controllers_evicted);
  s.snapshots_published = get(w.snapshots_published);
  s.publish_failures = get(w.publish_failures);
  s.largest_table_published = get(w.largest_table_published);
  s.solve_ns = get(w.solve_ns);
  s.publish_ns = get(w.publish_ns);
  return s;
}

std::string LearningController::last_error() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return last_error_;
}

void LearningController::stop() {
  std::lock_guard<std::mutex> serial(stop_mutex_);
  if (!worker_.joinable()) return;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_requested_ = true;
  }
  cv_.notify_all();
  worker_.join();
  running_.store(false);
}

bool LearningController::running() const {
  return running_.load();
}

void LearningController::pause_worker() {
  std::unique_lock<std::mutex> lock(mutex_);
  if (!running_.load()) return;
  pause_requested_ = true;
  cv_.notify_all();
  cv_.wait(lock, [&] { return paused_ || stop_requested_; });
}

void LearningController::resume_worker() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    pause_requested_ = false;
  }
  cv_.notify_all();
}

bool LearningController::flush(std::chrono::milliseconds timeout) {
  std::unique_lock<std::mutex> lock(mutex_);
  if (!running_.load() || pause_requested_) return false;
  const std::uint64_t ticket = ++flush_requested_;
  cv_.notify_all();
  cv_.wait_for(lock, timeout, [&] { return flush_done_ >= ticket || stop_requested_; });
  return flush_done_ >= ticket;
}

// ---- worker thread ------------------------------------------------------------------

void LearningController::destroy_retired() {
  delete retired_.exchange(nullptr, std::memory_order_acq_rel);
}

bool LearningController::fold_misses(Worker& w) {
  const ParameterLayout& L = w.builder.layout();
  const std::vector<BlockStructure::Block>& blocks = w.builder.blocks().blocks;
  bool any = false;
  for (int i = 0; i < options_.max_misses_per_snapshot; ++i) {
    // Copy the record out so that its slot is free again before the (long) solve.
    MissRecord& m = w.miss;
    const bool popped = misses_.try_pop([&](const MissRecord& slot) {
      m.theta = slot.theta;
      m.g = slot.g;
      m.previous = slot.previous;
      m.epoch = slot.epoch;
      m.time = slot.time;
    });
    if (!popped) break;
    any = true;
    const auto t0 = std::chrono::steady_clock::now();
    L.unstack(m.theta, m.g, w.params);
    w.builder.mpc().linear_term(w.params, w.h);
    w.builder.mpc().bounds(w.params, w.gamma);
    const IndexSpan warm = options_.warm_start
                               ? IndexSpan{w.warm.data(), static_cast<int>(w.warm.size())}
                               : IndexSpan{};
    const QpStatus st = w.solver.solve(w.h, w.gamma, warm);
    if (st != QpStatus::kOptimal) {
      bump(worker_counters_.solve_failures);
      w.warm.clear();
      bump(worker_counters_.solve_ns, elapsed_ns(t0));
      continue;
    }
    const IndexSpan active = w.solver.active_set();
    w.warm.assign(active.begin(), active.end());
    // Misses are isolated ticks: the builder's own chain would link unrelated ones. The
    // transitions into this tick come from the control thread's previous controllers.
    w.builder.break_chain();
    const int added = w.builder.observe(w.params, active, &w.oriented);
    bump(worker_counters_.misses_solved);
    if (added > 0) {
      bump(worker_counters_.controllers_added, static_cast<std::uint64_t>(added));
      w.structure_changed = true;
    }
    w.counts_changed = true;
    // Alg. 1 line 22: the new (or found) controller's importance is the time of the miss.
    if (w.builder.last_use_importance())
      for (std::size_t b = 0; b < blocks.size(); ++b)
        if (w.oriented[b] >= 0)
          w.builder.set_last_use(blocks[b].table, w.oriented[b], static_cast<double>(m.time));
    bool stale = false;
    for (std::size_t b = 0; b < blocks.size(); ++b) {
      const int from = w.translate(m.epoch, blocks[b].table, m.previous[b]);
      stale = stale || from == -2;
      if (from >= 0 && w.oriented[b] >= 0)
        w.builder.add_transition(blocks[b].table, from, w.oriented[b]);
    }
    if (stale) bump(worker_counters_.stale_records);
    anticipate(w, m.time);
    bump(worker_counters_.solve_ns, elapsed_ns(t0));
  }
  return any;
}

void LearningController::anticipate(Worker& w, std::uint64_t time) {
  const LearningOptions& o = options_;
  if (o.anticipation_steps == 0 && o.perturbations == 0) return;
  const std::vector<BlockStructure::Block>& blocks = w.builder.blocks().blocks;
  const MpcProblem& problem = w.builder.data().problem;
  // Solves p (warm from w.warm) and stores its optimal set; false if the QP has no optimum.
  auto solve_and_store = [&](const MpcParameters& p) {
    w.builder.mpc().linear_term(p, w.h);
    w.builder.mpc().bounds(p, w.gamma);
    if (w.solver.solve(w.h, w.gamma, IndexSpan{w.warm.data(), static_cast<int>(w.warm.size())}) !=
        QpStatus::kOptimal)
      return false;
    const IndexSpan active = w.solver.active_set();
    // No transitions: the vehicle has not flown these ticks. The entry's last use is the
    // miss's time, so that among its own kind an anticipated controller nobody needs goes first.
    w.builder.break_chain();
    const int added = w.builder.observe(p, active, &w.oriented);
    if (added > 0) {
      bump(worker_counters_.controllers_added, static_cast<std::uint64_t>(added));
      bump(worker_counters_.anticipated_added, static_cast<std::uint64_t>(added));
      w.structure_changed = true;
    }
    if (w.builder.last_use_importance())
      for (std::size_t b = 0; b < blocks.size(); ++b)
        if (w.oriented[b] >= 0)
          w.builder.set_last_use(blocks[b].table, w.oriented[b], static_cast<double>(time));
    return true;
  };
  // The miss's optimum, before the solves below overwrite the solver's.
  w.u0 = w.solver.solution().head(problem.nu);
  w.miss_warm = w.warm;
  // Estimate errors about the miss: seeded by the miss's time, so that a growth is a
  // function of its flights.
  std::mt19937_64 rng(time);
  std::normal_distribution<double> normal(0.0, 1.0);
  for (int k = 0; k < o.perturbations; ++k) {
    for (Index i = 0; i < w.delta.size(); ++i) w.delta(i) = o.perturbation_sigma(i) * normal(rng);
    perturb_parameters(problem, w.params, w.delta, w.next);
    w.warm = w.miss_warm;
    solve_and_store(w.next);
  }
  // The plan ahead: each step from the optimum of the one before.
  w.warm = w.miss_warm;
  const double fraction = 1.0 / o.anticipation_substeps;
  for (int j = 0; j < o.anticipation_steps * o.anticipation_substeps; ++j) {
    predict_next_parameters(problem, w.params, w.u0, fraction, w.x1, w.next);
    std::swap(w.params, w.next);
    if (!solve_and_store(w.params)) break;
    const IndexSpan active = w.solver.active_set();
    w.warm.assign(active.begin(), active.end());
    w.u0 = w.solver.solution().head(problem.nu);
  }
  w.warm = w.miss_warm;  // the next miss starts from this one's set, as without anticipation
}

bool LearningController::fold_transitions(Worker& w) {
  bool any = false;
  // At most one ring's worth per pass, so that a busy control thread cannot starve misses.
  for (std::size_t i = 0; i < transitions_.capacity(); ++i) {
    TransitionRecord t;
    if (!transitions_.try_pop([&](TransitionRecord& slot) { t = slot; })) break;
    any = true;
    const int to = w.translate(t.epoch, t.table, t.to);
    const int from = w.translate(t.epoch, t.table, t.from);
    if (to < 0) {  // removed since, or too old to translate
      bump(worker_counters_.stale_records);
      continue;
    }
    w.builder.add_visits(t.table, to);
    if (w.builder.last_use_importance())  // Alg. 1 line 10
      w.builder.set_last_use(t.table, to, static_cast<double>(t.time));
    if (from >= 0) w.builder.add_transition(t.table, from, to);
    w.counts_changed = true;
  }
  return any;
}

bool LearningController::publish(Worker& w) {
  const auto t0 = std::chrono::steady_clock::now();
  if (options_.max_table_entries > 0) {
    const std::size_t evicted = w.builder.evict_to(options_.max_table_entries);
    if (evicted > 0) {
      w.new_epoch(w.builder.last_eviction_map());  // ids were renumbered
      bump(worker_counters_.controllers_evicted, evicted);
    }
  }
  w.structure_changed = false;
  w.counts_changed = false;
  w.last_publish = std::chrono::steady_clock::now();
  std::string err;
  std::shared_ptr<const Database> db =
      Database::create(w.builder.finish(), &err, options_.database);
  if (!db) {
    bump(worker_counters_.publish_failures);
    bump(worker_counters_.publish_ns, elapsed_ns(t0));
    std::lock_guard<std::mutex> lock(mutex_);
    last_error_ = err;
    return false;
  }
  auto snap = std::make_unique<Snapshot>();
  snap->db = db;
  snap->ws = std::make_unique<QueryWorkspace>(*snap->db);
  snap->epoch = w.epoch;
  std::uint64_t largest = worker_counters_.largest_table_published.load(std::memory_order_relaxed);
  for (const ControllerTableData& tb : db->data().tables)
    largest = std::max(largest, static_cast<std::uint64_t>(tb.entries()));
  worker_counters_.largest_table_published.store(largest, std::memory_order_relaxed);
  {
    std::lock_guard<std::mutex> lock(mutex_);
    published_ = std::move(db);
  }
  // A snapshot the control thread has not taken yet is superseded; it is still ours to free.
  bump(worker_counters_.publish_ns, elapsed_ns(t0));
  delete pending_.exchange(snap.release(), std::memory_order_acq_rel);
  bump(worker_counters_.snapshots_published);
  return true;
}

void LearningController::worker_main() {
  Worker& w = *worker_state_;
  std::uint64_t flush_seen = 0;
  for (;;) {
    std::uint64_t flush_ticket = 0;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      while (pause_requested_ && !stop_requested_) {
        paused_ = true;
        cv_.notify_all();
        cv_.wait(lock);
      }
      paused_ = false;
      if (stop_requested_) break;
      flush_ticket = flush_requested_;
    }
    const bool flushing = flush_ticket != flush_seen;
    // After reading the ticket: a snapshot retired before flush() was called is freed here.
    destroy_retired();
    // A flush folds in everything queued before it; the rings held at most their capacity
    // then, which bounds the passes even if the control thread keeps pushing meanwhile.
    const std::size_t passes =
        flushing
            ? misses_.capacity() / static_cast<std::size_t>(options_.max_misses_per_snapshot) + 2
            : 1;
    bool worked = false;
    for (std::size_t pass = 0; pass < passes; ++pass) {
      if (pass > 0 && misses_.empty() && transitions_.empty()) break;
      worked = fold_misses(w) | worked;
      worked = fold_transitions(w) | worked;
      const bool due =
          options_.publish_interval.count() > 0 &&
          std::chrono::steady_clock::now() - w.last_publish >= options_.publish_interval;
      if (w.structure_changed || (w.counts_changed && (flushing || due))) publish(w);
    }
    std::unique_lock<std::mutex> lock(mutex_);
    if (flushing) {
      flush_seen = flush_ticket;
      flush_done_ = flush_ticket;
      cv_.notify_all();
    }
    if (!worked)
      cv_.wait_for(lock, options_.idle_wait, [&] {
        return stop_requested_ || pause_requested_ || flush_requested_ != flush_seen;
      });
  }
  destroy_retired();
}

}  // namespace epc
