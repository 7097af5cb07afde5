// build_databases(): load, check, explore (with its checkpoints), refine or prune, write,
// evaluate, write again. Rank 0 of a cluster job runs all of it; the other ranks serve the
// flights it hands out.
#include "epc/compiler/build/build.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "build_inputs.hpp"
#include "epc/compiler/explore/build_config.hpp"
#include "epc/compiler/explore/checkpoint.hpp"
#include "epc/compiler/explore/inner_exploration.hpp"
#include "epc/compiler/random_stream.hpp"
#include "epc/io/artifact.hpp"
#include "epc/io/output_file.hpp"

namespace epc::compiler {
namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

// The held-out evaluation's flight options, the same on every rank.
EvaluationOptions evaluation_options(const BuildConfig& cfg, int threads) {
  EvaluationOptions eo;
  eo.flight = cfg.evaluation.flight;
  eo.seed = cfg.evaluation.seed;
  eo.threads = threads;
  return eo;
}

// One build in progress: the options, the events and the state shared by its phases.
class Builder {
 public:
  explicit Builder(const BuildOptions& o) : o_(o), cancel_(o.cancel ? o.cancel : &own_cancel_) {}
  BuildResult run();

 private:
  void note(const std::string& line) const {
    if (o_.events.note) o_.events.note(line);
  }
  void warning(const std::string& line) const {
    if (o_.events.warning) o_.events.warning(line);
  }
  void catch_signals(bool on) const {
    if (o_.events.catch_signals) o_.events.catch_signals(on);
  }
  int signal() const { return o_.signal ? static_cast<int>(*o_.signal) : 0; }
  bool cancelled() const { return cancel_->load(); }
  BuildResult& fail(int code, std::string error) {
    r_.exit_code = code;
    r_.error = std::move(error);
    return r_;
  }
  // Why the build stops early: the signal, or in a cluster job what went wrong on the ranks
  // (a rank that died or was killed, named); the exit code goes to `code`.
  std::string stop_reason(int& code) const {
    code = signal() ? 128 + signal() : 1;
    const std::string failed = ranks_ ? ranks_->account_for_ranks(signal() != 0) : std::string();
    if (!failed.empty()) return failed;
    return "interrupted (signal " + std::to_string(signal()) + ")";
  }
  BuildResult& interrupted_after_writing() {
    return fail(128 + signal(),
                "interrupted (signal " + std::to_string(signal()) + ") after writing " + o_.output);
  }
  void save(const Exploration& ex) {
    ExplorationState st = ex.state();
    st.config_digest = digest_;
    std::string error;
    if (!save_checkpoint(ckpt_, st, &error)) warning("warning: checkpoint not written: " + error);
    last_ckpt_ = Clock::now();
  }
  bool resume(Exploration& ex);
  bool explore(Exploration& ex);
  bool refine_or_prune(const Exploration& ex, BudgetedDatabase& final);
  bool explore_inner_loop(const Exploration& ex);
  bool evaluate();
  int serve_as_rank(const Exploration& ex);

  const BuildOptions& o_;
  std::atomic<bool> own_cancel_{false};
  std::atomic<bool>* cancel_;
  BuildResult r_;
  Clock::time_point t0_ = Clock::now();
  BuildRanks* ranks_ = nullptr;
  bool spread_out_ = false;
  int shard_index_ = 0, shard_count_ = 1;
  std::string ckpt_;
  BuildConfig cfg_;
  ExplorationSettings settings_;
  std::uint64_t digest_ = 0;
  DatabaseData base_;
  GrownFrom grown_;
  int added_references_ = 0;
  std::shared_ptr<PlantFactory> plants_;
  int threads_ = 1;
  Clock::time_point last_ckpt_;
  RefinementResult refined_;
  bool refine_now_ = false;
  io::WriteOptions write_options_;
};

// Ranks 1..K-1 of a cluster job: every rank read the same inputs; these fly for rank 0.
int Builder::serve_as_rank(const Exploration& ex) {
  // A signal stops this rank's flights at their next tick; rank 0 then merges nothing of the
  // batch and ends the job with a checkpoint.
  catch_signals(true);
  std::unique_ptr<RestartFlier> restarts;
  // The replay sets rank 0 hands out: the refinement's validation set, and the evaluation (a
  // cascaded build's flies on rank 0: its plants carry the inner database).
  std::vector<const ReplaySet*> sets(2, nullptr);
  ReplaySet validation, evaluation;
  if (cfg_.has_refinement) {
    restarts = std::make_unique<RestartFlier>(cfg_.refinement, *plants_, settings_.flight);
    validation = validation_set(cfg_.refinement, *plants_, settings_.flight);
    sets[kValidationSet] = &validation;
  }
  if (cfg_.has_evaluation && !cfg_.has_inner) {
    evaluation = evaluation_set(interleave(cfg_.evaluation.trajectories), *plants_,
                                evaluation_options(cfg_, threads_));
    sets[kEvaluationSet] = &evaluation;
  }
  return ranks_->serve(ex, restarts.get(), sets, base_, threads_, cancel_);
}

// --resume, and the start of a --from growth; false (with the result's error) when neither
// can continue.
bool Builder::resume(Exploration& ex) {
  bool resumed = false;
  if (o_.resume) {
    // Temporaries of a build that was killed while writing (its process is gone).
    io::remove_stale_temporaries(o_.output);
    io::remove_stale_temporaries(ckpt_);
    if (!std::filesystem::exists(ckpt_)) {
      // Said even without progress lines: a resume that starts over should not go unnoticed.
      warning("no checkpoint at " + ckpt_ + "; starting from the beginning");
    } else {
      ExplorationState st;
      std::string error;
      if (!load_checkpoint(ckpt_, &st, &error)) {
        fail(2, "--resume: " + error);
        return false;
      }
      if (st.config_digest != digest_) {
        fail(2, "--resume: " + ckpt_ +
                    " was written for another config, reference logs, seed or shard; remove it "
                    "or build with the same inputs");
        return false;
      }
      if (const std::string e = ex.resume(st); !e.empty()) {
        fail(2, "--resume: " + ckpt_ + ": " + e);
        return false;
      }
      note("resuming at trajectory " + std::to_string(st.next) + " of " +
           std::to_string(ex.items().size()) + " from " + ckpt_);
      resumed = true;
    }
  }
  if (!o_.from.empty() && !resumed) {
    ExplorationState st;
    st.tables = grown_.tables;
    if (const std::string e = ex.resume(st); !e.empty()) {
      fail(2, "--from " + o_.from + ": " + e);
      return false;
    }
  }
  return true;
}

// The exploration loop with its checkpoints; false when stopped (checkpoint written).
bool Builder::explore(Exploration& ex) {
  const double interval =
      o_.checkpoint_interval > 0 ? o_.checkpoint_interval : cfg_.checkpoint_interval_s;
  catch_signals(true);
  if (o_.events.exploration_started) o_.events.exploration_started(ex.progress().done);
  last_ckpt_ = Clock::now();
  const auto explore_start = Clock::now();
  const int done_before = ex.progress().done;
  const long ticks_before = ex.progress().ticks;
  const int flying_ranks = ranks_ ? std::max(1, ranks_->size() - 1) : 1;
  // Batches of several flights per worker keep the workers busy across flights of unequal
  // length; merging stays in trajectory order.
  while (ex.step(threads_, 4 * threads_ * flying_ranks, cancel_)) {
    if (o_.events.progress) o_.events.progress(ex.progress(), false);
    if (cancelled()) break;
    if (seconds_since(last_ckpt_) >= interval) save(ex);
  }
  if (o_.events.progress) o_.events.progress(ex.progress(), true);
  if (cancelled()) {
    int code = 0;
    const std::string why = stop_reason(code);
    if (spread_out_) warning(why);
    save(ex);
    fail(code, (spread_out_ ? std::string("stopped") : why) + " after " +
                   std::to_string(ex.progress().done) + " trajectories; checkpoint " + ckpt_ +
                   "; continue with --resume" +
                   (spread_out_ ? " (the same command; any number of ranks, or one process)" : ""));
    return false;
  }
  r_.figures.explore_seconds = seconds_since(explore_start);
  r_.figures.trajectories = ex.progress().done - done_before;
  r_.figures.ticks = ex.progress().ticks - ticks_before;
  return true;
}

// The refinement (whole builds with a refinement block) or the budget alone, into `final`;
// false when stopped (checkpoint written).
bool Builder::refine_or_prune(const Exploration& ex, BudgetedDatabase& final) {
  TableBudget budget;
  budget.max_per_table = settings_.max_per_table;
  budget.max_bytes = cfg_.max_bytes;
  budget.keep_first = grown_.kept;
  refine_now_ = cfg_.has_refinement && shard_count_ == 1;
  const auto r0 = Clock::now();
  if (refine_now_) {
    char line[256];
    std::snprintf(line, sizeof line, "refinement on %s (target %.3f%%, at most %d rounds)",
                  cfg_.refinement.validation_file.c_str(), 100.0 * cfg_.refinement.target_coverage,
                  cfg_.refinement.max_rounds);
    note(line);
    auto report_round = [&](const RefinementRound& r, int round, bool flown) {
      if (!o_.events.note) return;
      char l[256];
      if (!flown)
        std::snprintf(l, sizeof l,
                      "refinement round %d: validation coverage %.3f%% (%ld misses, %d "
                      "trajectories with misses)",
                      round, 100.0 * r.coverage(), r.ticks - r.hits, r.missed_trajectories);
      else
        std::snprintf(l, sizeof l,
                      "refinement round %d: %d restart points, %d flights, %ld new controllers",
                      round, r.restarts, r.flights, r.added);
      note(l);
    };
    RestartBatchFlier remote;
    RemoteReplay remote_replay;
    if (spread_out_) {
      remote = ranks_->restart_coordinator(base_, threads_, cancel_);
      remote_replay = ranks_->replay_coordinator(
          kValidationSet, interleave(cfg_.refinement.validation).count, threads_, cancel_);
    }
    refined_ = refine(base_, ex.explored(), cfg_.refinement, budget, *plants_, settings_.flight,
                      o_.seed, threads_, cancel_, report_round, remote, remote_replay);
    if (refined_.cancelled || cancelled()) {
      int code = 0;
      const std::string why = stop_reason(code);
      save(ex);
      fail(code, why + " in the refinement; checkpoint " + ckpt_ +
                     " (the refinement starts again on --resume)");
      return false;
    }
    final = std::move(refined_.final);
  } else {
    if (cfg_.has_refinement) note("note: no refinement in a shard (it needs the whole database)");
    final = apply_budget(ex.explored(), budget);
  }
  r_.figures.refine_seconds = refine_now_ ? seconds_since(r0) : 0.0;
  DatabaseData& data = r_.database;
  data = std::move(final.data);
  ex.add_statistics(data, final.pruned);
  record_budget(budget, final, data);
  if (refine_now_) record_refinement(cfg_.refinement, refined_, data);
  if (!o_.from.empty())
    data.statistics.emplace_back("exploration.grown_from_entries", grown_.entries);
  if (added_references_ > 0)
    data.statistics.emplace_back("exploration.added_references", added_references_);
  record_plant(cfg_.plant, data);
  record_feedforward(cfg_.project.problem.feedforward, data);
  return true;
}

// A cascaded build's inner (attitude) database: the exploration's trajectories flown again by
// the exact outer MPC over the exact inner MPC (section 2.2), into the same artifact. False
// when stopped (checkpoint written).
bool Builder::explore_inner_loop(const Exploration& ex) {
  DatabaseData inner_base = database_data(cfg_.project.vehicle, cfg_.inner_problem);
  inner_base.name = "inner_loop";
  InnerExplorationSettings is;
  is.flights = cfg_.inner_flights;
  is.max_per_table = cfg_.inner_max_per_table;
  is.seed = o_.seed;
  is.flight = settings_.flight;
  const TrajectorySource src = interleave(cfg_.trajectories);
  note("inner loop: " +
       std::to_string(is.flights > 0 ? std::min(is.flights, src.count) : src.count) +
       " trajectories under the exact MPCs");
  const auto i0 = Clock::now();
  DatabaseData outer_base = base_;
  outer_base.tables.clear();
  r_.has_inner = true;
  r_.inner = explore_inner(outer_base, inner_base, src, cfg_.plant, cfg_.project.vehicle, is,
                           threads_, cancel_);
  r_.inner_seconds = seconds_since(i0);
  if (cancelled()) {
    int code = 0;
    const std::string why = stop_reason(code);
    save(ex);
    fail(code,
         why + " in the inner-loop exploration; checkpoint " + ckpt_ + "; continue with --resume");
    return false;
  }
  record_plant(cfg_.plant, r_.inner.database);
  record_feedforward(cfg_.project.problem.feedforward, r_.inner.database);
  r_.databases.push_back(r_.inner.database);
  return true;
}

// The held-out evaluation and the coverage-versus-size curve, recorded among the outer
// database's figures; false with the result's error when it cannot complete.
bool Builder::evaluate() {
  const DatabaseData& data = r_.database;
  std::string e;
  const auto db = Database::create(data, &e);
  if (!db) {
    fail(1, "the built database does not load: " + e);
    return false;
  }
  const EvaluationOptions eo = evaluation_options(cfg_, threads_);
  const auto e0 = Clock::now();
  // A cascaded build is evaluated as it flies: the outer database over the inner one.
  std::shared_ptr<const Database> inner_db;
  if (cfg_.has_inner) {
    inner_db = Database::create(r_.inner.database, &e);
    if (!inner_db) {
      fail(1, "the inner database does not load: " + e);
      return false;
    }
  }
  std::shared_ptr<PlantFactory> eval_plants = plants_;
  std::shared_ptr<InnerLoopRecord> inner_record;
  if (inner_db) {
    const CascadedPlants cp =
        cascaded_plants(cfg_.plant, cfg_.project.vehicle, inner_db,
                        inner_database_options(cfg_.project.problem.feedforward));
    eval_plants = cp.plants;
    inner_record = cp.inner;
  }
  // In a cluster job the ranks fly it (not a cascaded build's: its plants carry the inner
  // database).
  const TrajectorySource eval_source = interleave(cfg_.evaluation.trajectories);
  RemoteReplay remote;
  if (spread_out_ && !inner_db)
    remote = ranks_->replay_coordinator(kEvaluationSet, eval_source.count, threads_, cancel_);
  EvaluationResult& r = r_.evaluation;
  if (remote) {
    std::vector<FlightSummary> flown;
    if (!remote(data, flown)) {
      fail(1, "the evaluation did not complete: " + ranks_->account_for_ranks(false) + "; " +
                  o_.output + " holds the database without its evaluation figures");
      return false;
    }
    r = evaluation_of(flown);
  } else {
    r = evaluate_database(*db, eval_source, *eval_plants, eo);
  }
  r_.evaluation_seconds = seconds_since(e0);
  // The inner counts of this evaluation, before the size curve flies the set again.
  if (inner_record) r_.inner_evaluation = inner_record->total();
  const CoverageInterval ci = coverage_interval(r);
  r_.interval = ci;
  r_.evaluated = true;
  r_.evaluation_file = cfg_.evaluation.file;
  // Which references the estimate rests on, and whether any was explored (or refined on): a
  // shared one makes the estimate optimistic.
  r_.evaluation_set = describe_families(cfg_.evaluation.trajectories);
  std::vector<TrajectoryFamily> seen = cfg_.trajectories;
  if (cfg_.has_refinement)
    seen.insert(seen.end(), cfg_.refinement.validation.begin(), cfg_.refinement.validation.end());
  r_.refined = cfg_.has_refinement;
  r_.shared = shared_references(seen, cfg_.evaluation.trajectories);
  // The estimate travels with the artifact: written again (atomically, like the first time)
  // with the held-out coverage and its interval among the outer database's figures.
  DatabaseData& outer = r_.databases.front();
  outer.statistics.emplace_back("evaluation.coverage", r.coverage());
  outer.statistics.emplace_back("evaluation.coverage_ci_low", ci.low);
  outer.statistics.emplace_back("evaluation.coverage_ci_high", ci.high);
  outer.statistics.emplace_back("evaluation.trajectories", ci.trajectories);
  // Coverage against size on the same flights, for a user choosing max_bytes.
  r_.size_curve = size_curve(data, eval_source, *eval_plants, eo, 8, remote);
  record_size_curve(r_.size_curve, outer);
  return true;
}

BuildResult Builder::run() {
  r_.output = o_.output;
  if (!parse_shard(o_.shard, shard_index_, shard_count_))
    return fail(2, "--shard '" + o_.shard + "': expected I/N with 0 <= I < N");
  // A cluster job: every rank reads the same inputs; rank 0 builds, the others fly for it.
  if (o_.launched_as_ranks) {
    if (!o_.join_ranks)
      return fail(2,
                  "started as one of several MPI ranks, but this epc was built without MPI "
                  "(configure with -DEPC_WITH_MPI=ON)");
    if (shard_count_ != 1)
      return fail(2, "--shard " + o_.shard +
                         " in an MPI job: the ranks already split the trajectories; give one or "
                         "the other");
    ranks_ = o_.join_ranks();
  }
  ckpt_ = o_.checkpoint.empty() ? o_.output + ".checkpoint" : o_.checkpoint;
  // The outputs before anything is read or flown: a missing folder, a device or folder at the
  // output, or an output that is an input would otherwise surface after the build.
  if (const std::string bad = unusable_outputs(o_.output, ckpt_, {o_.config}); !bad.empty())
    return fail(2, bad);
  cfg_ = load_build_config(o_.config);
  // Growing a database flies what is new only: the added logs (and the refinement); the
  // config's families made the database being grown.
  if (!o_.from.empty()) cfg_.trajectories.clear();
  added_references_ = add_reference_logs(cfg_, o_.references);
  std::vector<std::string> inputs = build_inputs(cfg_);
  if (!o_.from.empty()) inputs.push_back(o_.from);
  if (const std::string bad = unusable_outputs(o_.output, ckpt_, inputs); !bad.empty())
    return fail(2, bad);
  settings_ = cfg_.settings;
  settings_.seed = o_.seed;
  settings_.shard_index = shard_index_;
  settings_.shard_count = shard_count_;
  digest_ = cfg_.digest ^ mix_stream(o_.seed, static_cast<std::uint64_t>(shard_index_) * 65599u +
                                                  static_cast<std::uint64_t>(shard_count_));
  base_ = database_data(cfg_.project.vehicle, cfg_.project.problem);
  const std::string name = o_.name.empty() ? cfg_.project.problem.model : o_.name;
  if (const std::string bad = io::check_database_name(name); !bad.empty())
    return fail(2, "--name: " + bad);
  base_.name = name;
  if (!o_.from.empty()) {
    if (std::string bad = load_grown(o_, cfg_, base_, added_references_, grown_); !bad.empty())
      return fail(2, std::move(bad));
    digest_ ^= grown_.digest;
  }
  plants_ = make_plants(cfg_);
  Exploration ex(base_, interleave(cfg_.trajectories), plants_, settings_);
  threads_ = o_.threads > 0 ? o_.threads
                            : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  r_.figures.threads = threads_;
  if (ranks_ && ranks_->rank() != 0) {
    r_.exit_code = serve_as_rank(ex);
    return r_;
  }
  spread_out_ = ranks_ && ranks_->size() > 1;
  r_.ranks = ranks_ ? ranks_->size() : 1;
  if (spread_out_) ex.set_batch_flier(ranks_->coordinator(base_, threads_, cancel_));
  if (!resume(ex)) return r_;
  note(o_.config + ": " + std::to_string(ex.items().size()) + " trajectories (shard " +
       std::to_string(shard_index_) + "/" + std::to_string(shard_count_) + "), " +
       plants_->describe() + ", " + std::to_string(threads_) + " threads");
  if (ranks_ && ranks_->size() > 1)
    note("MPI job of " + std::to_string(ranks_->size()) +
         " ranks: " + std::to_string(ranks_->size() - 1) + " fly with " + std::to_string(threads_) +
         " threads each");
  if (!explore(ex)) return r_;
  BudgetedDatabase final;
  if (!refine_or_prune(ex, final)) return r_;
  r_.databases = {r_.database};
  if (cfg_.has_inner && !explore_inner_loop(ex)) return r_;
  r_.stop_reason = ex.state().stop_reason;
  r_.merge_seconds = ex.progress().merge_seconds;
  r_.figures.from = o_.from;
  r_.figures.validation = refine_now_ ? cfg_.refinement.validation_file : std::string();
  write_options_.created_utc = o_.created_utc.empty() ? fixed_timestamp() : o_.created_utc;
  std::string error;
  if (!io::write_artifact(o_.output, r_.databases, &error, write_options_)) return fail(1, error);
  std::error_code ec;
  std::filesystem::remove(ckpt_, ec);
  // The artifact is complete: from here a signal needs no checkpoint, so it may end the
  // process at once (the evaluation flights write nothing) instead of waiting for them.
  catch_signals(false);
  if (cancelled()) return interrupted_after_writing();
  r_.figures.total_seconds = seconds_since(t0_);
  if (o_.events.written) o_.events.written(r_);
  if (!cfg_.has_evaluation || !o_.evaluate) return r_;
  if (!evaluate()) return r_;
  if (o_.events.evaluated) o_.events.evaluated(r_);
  // Signals wait for this write (a kill in it would leave its temporary behind); the artifact
  // written before stays until the new one is renamed over it.
  catch_signals(true);
  if (!io::write_artifact(o_.output, r_.databases, &error, write_options_)) return fail(1, error);
  catch_signals(false);
  if (cancelled()) return interrupted_after_writing();
  return r_;
}

}  // namespace

BuildResult build_databases(const BuildOptions& options) {
  Builder b(options);
  return b.run();
}

}  // namespace epc::compiler
