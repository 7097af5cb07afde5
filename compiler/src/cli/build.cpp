// `epc build CONFIG.yaml -o DB.h5`: explore the config's trajectories in the closed-loop
// simulation (report Alg. 3), compile the controllers, Phi and Omega into an artifact, and
// evaluate it on the config's held-out set. Long builds checkpoint; --resume continues.
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "commands.hpp"
#include "epc/compiler/explore/build_config.hpp"
#include "epc/compiler/explore/checkpoint.hpp"
#include "epc/compiler/explore/evaluate.hpp"
#include "epc/compiler/explore/inner_exploration.hpp"
#include "epc/compiler/explore/refinement.hpp"
#include "epc/compiler/explore/table_budget.hpp"
#include "epc/compiler/report/cascaded_plants.hpp"
#include "epc/db/problem_hash.hpp"
#include "epc/io/artifact.hpp"
#include "epc/io/output_file.hpp"
#include "mpi_build.hpp"
#include "options.hpp"
#include "progress.hpp"
#include "summary.hpp"
#include "timestamp.hpp"

namespace epc::cli {
namespace {

struct BuildOptions {
  std::string config;
  std::string output;
  int threads = 0;
  std::uint64_t seed = 0;
  std::string shard = "0/1";
  bool resume = false;
  bool quiet = false;
  bool no_evaluation = false;
  std::string checkpoint;
  double checkpoint_interval = 0;
  std::string name;                     // empty: the problem's model name
  std::vector<std::string> references;  // --add-references: CSV logs or folders of them
  std::string from;                     // --from: an artifact to grow
};

BuildOptions g_build;
std::atomic<bool> g_cancel{false};
volatile std::sig_atomic_t g_signal = 0;

extern "C" void on_signal(int sig) {
  g_signal = sig;
  g_cancel.store(true);
}

// The exit of a build stopped by a signal once its artifact was complete.
int interrupted_after_writing(const std::string& output) {
  std::fprintf(stderr, "epc build: interrupted (signal %d) after writing %s\n",
               static_cast<int>(g_signal), output.c_str());
  return 128 + static_cast<int>(g_signal);
}

// Why a build stops early: the signal, or in an MPI job what went wrong on the ranks (a rank
// that died or was killed, named). The exit code goes to `code`.
std::string stop_reason(RankSession* ranks, int& code) {
  code = g_signal ? 128 + static_cast<int>(g_signal) : 1;
  const std::string failed = ranks ? ranks->account_for_ranks(g_signal != 0) : std::string();
  if (!failed.empty()) return failed;
  return "interrupted (signal " + std::to_string(static_cast<int>(g_signal)) + ")";
}

// The held-out evaluation's flight options, the same on every rank.
compiler::EvaluationOptions evaluation_options(const compiler::BuildConfig& cfg, int threads) {
  compiler::EvaluationOptions eo;
  eo.flight = cfg.evaluation.flight;
  eo.seed = cfg.evaluation.seed;
  eo.threads = threads;
  return eo;
}

bool parse_shard(const std::string& s, int& index, int& count) {
  const auto slash = s.find('/');
  if (slash == std::string::npos) return false;
  try {
    std::size_t a = 0, b = 0;
    index = std::stoi(s.substr(0, slash), &a);
    count = std::stoi(s.substr(slash + 1), &b);
    if (a != slash || b != s.size() - slash - 1) return false;
  } catch (...) {
    return false;
  }
  return count >= 1 && index >= 0 && index < count;
}

// Every file a build reads: an output must be none of them.
std::vector<std::string> build_inputs(const compiler::BuildConfig& cfg) {
  std::vector<std::string> in{cfg.file, cfg.project.vehicle_file, cfg.project.problem_file,
                              cfg.exploration_file, cfg.inner_problem_file};
  for (const auto& f : cfg.trajectories)
    in.insert(in.end(), f.spec().files.begin(), f.spec().files.end());
  if (cfg.has_evaluation) {
    in.push_back(cfg.evaluation.file);
    for (const auto& f : cfg.evaluation.trajectories)
      in.insert(in.end(), f.spec().files.begin(), f.spec().files.end());
  }
  return in;
}

// The artifact and the checkpoint against the rules of io::check_output_path and each
// other; prints the first problem.
bool outputs_usable(const std::string& output, const std::string& ckpt,
                    std::vector<std::string> inputs) {
  inputs.push_back(ckpt);
  std::string bad = io::check_output_path(output, inputs);
  inputs.back() = output;
  if (bad.empty()) bad = io::check_output_path(ckpt, inputs);
  if (bad.empty()) return true;
  std::fprintf(stderr, "epc build: %s\n", bad.c_str());
  return false;
}

// The database a build grows (--from).
struct GrownFrom {
  std::vector<ControllerTableData> tables;
  std::vector<std::int64_t> kept;  // entries per table, never pruned
  long entries = 0;
  std::uint64_t digest = 0;  // of the file's bytes: a checkpoint resumes only this growth
};

bool load_grown(const BuildOptions& o, const compiler::BuildConfig& cfg, const DatabaseData& base,
                int added_references, GrownFrom& out) {
  if (cfg.has_inner) {
    std::fprintf(stderr,
                 "epc build: --from: a cascaded build (%s names an inner_problem) is built from "
                 "the start; --from grows outer-loop and full-state databases\n",
                 o.config.c_str());
    return false;
  }
  if (added_references == 0 && !cfg.has_refinement) {
    std::fprintf(stderr,
                 "epc build: --from %s: nothing new to fly: give --add-references logs (or a "
                 "config with a refinement block)\n",
                 o.from.c_str());
    return false;
  }
  const io::LoadResult r = io::read_artifact(o.from);
  if (!r.ok) {
    std::fprintf(stderr, "epc build: --from: %s\n", r.error.c_str());
    return false;
  }
  const DatabaseData* pick = nullptr;
  std::string names;
  for (const DatabaseData& d : r.databases) {
    if (d.name == base.name) pick = &d;
    names += (names.empty() ? "" : ", ") + d.name;
  }
  if (!pick) {
    std::fprintf(stderr,
                 "epc build: --from %s: no database named '%s' (it holds %s; pick one with "
                 "--name)\n",
                 o.from.c_str(), base.name.c_str(), names.c_str());
    return false;
  }
  if (problem_hash(*pick) != problem_hash(base)) {
    std::fprintf(stderr,
                 "epc build: --from %s: database '%s' was built for another vehicle or problem "
                 "than %s; grow it with the config it was built with\n",
                 o.from.c_str(), pick->name.c_str(), o.config.c_str());
    return false;
  }
  out.tables = pick->tables;
  for (const ControllerTableData& t : out.tables) {
    out.kept.push_back(t.entries());
    out.entries += static_cast<long>(t.entries());
  }
  out.digest = compiler::file_digest(o.from);
  return true;
}

int run_build(const BuildOptions& o) {
  using namespace epc::compiler;
  const auto t0 = std::chrono::steady_clock::now();
  int shard_index = 0, shard_count = 1;
  if (!parse_shard(o.shard, shard_index, shard_count)) {
    std::fprintf(stderr, "epc build: --shard '%s': expected I/N with 0 <= I < N\n",
                 o.shard.c_str());
    return 2;
  }
  // A cluster job: every rank reads the same inputs; rank 0 builds, the others fly for it.
  std::unique_ptr<RankSession> ranks;
  if (launched_as_ranks()) {
    if (!built_with_mpi()) {
      std::fprintf(stderr,
                   "epc build: started as one of several MPI ranks, but this epc was built "
                   "without MPI (configure with -DEPC_WITH_MPI=ON)\n");
      return 2;
    }
    if (shard_count != 1) {
      std::fprintf(stderr,
                   "epc build: --shard %s in an MPI job: the ranks already split the "
                   "trajectories; give one or the other\n",
                   o.shard.c_str());
      return 2;
    }
    ranks = std::make_unique<RankSession>();
  }
  const std::string ckpt = o.checkpoint.empty() ? o.output + ".checkpoint" : o.checkpoint;
  // The outputs before anything is read or flown: a missing folder, a device or folder at
  // the output, or an output that is an input would otherwise surface after the build.
  if (!outputs_usable(o.output, ckpt, {o.config})) return 2;
  BuildConfig cfg = load_build_config(o.config);
  // Growing a database flies what is new only: the added logs (and the refinement); the
  // config's families made the database being grown.
  if (!o.from.empty()) cfg.trajectories.clear();
  const int added_references = add_reference_logs(cfg, o.references);
  std::vector<std::string> inputs = build_inputs(cfg);
  if (!o.from.empty()) inputs.push_back(o.from);
  if (!outputs_usable(o.output, ckpt, inputs)) return 2;
  ExplorationSettings settings = cfg.settings;
  settings.seed = o.seed;
  settings.shard_index = shard_index;
  settings.shard_count = shard_count;
  std::uint64_t digest =
      cfg.digest ^ mix_stream(o.seed, static_cast<std::uint64_t>(shard_index) * 65599u +
                                          static_cast<std::uint64_t>(shard_count));
  DatabaseData base = database_data(cfg.project.vehicle, cfg.project.problem);
  const std::string name = o.name.empty() ? cfg.project.problem.model : o.name;
  if (const std::string bad = io::check_database_name(name); !bad.empty()) {
    std::fprintf(stderr, "epc build: --name: %s\n", bad.c_str());
    return 2;
  }
  base.name = name;
  GrownFrom grown;
  if (!o.from.empty()) {
    if (!load_grown(o, cfg, base, added_references, grown)) return 2;
    digest ^= grown.digest;
  }
  const std::shared_ptr<PlantFactory> plants = make_plants(cfg);
  Exploration ex(base, interleave(cfg.trajectories), plants, settings);
  const int threads = o.threads > 0 ? o.threads : std::max(1u, std::thread::hardware_concurrency());
  if (ranks && ranks->rank() != 0) {
    // A signal stops this rank's flights at their next tick; rank 0 then merges nothing of
    // the batch and ends the job with a checkpoint.
    std::signal(SIGINT, on_signal);
    std::signal(SIGTERM, on_signal);
    std::unique_ptr<RestartFlier> restarts;
    // The replay sets rank 0 hands out: the refinement's validation set, and the evaluation
    // (a cascaded build's flies on rank 0: its plants carry the inner database).
    std::vector<const ReplaySet*> sets(2, nullptr);
    ReplaySet validation, evaluation;
    if (cfg.has_refinement) {
      restarts = std::make_unique<RestartFlier>(cfg.refinement, *plants, settings.flight);
      validation = validation_set(cfg.refinement, *plants, settings.flight);
      sets[kValidationSet] = &validation;
    }
    if (cfg.has_evaluation && !cfg.has_inner) {
      evaluation = evaluation_set(interleave(cfg.evaluation.trajectories), *plants,
                                  evaluation_options(cfg, threads));
      sets[kEvaluationSet] = &evaluation;
    }
    return ranks->serve(ex, restarts.get(), sets, base, threads, &g_cancel);
  }
  const int flying_ranks = ranks ? std::max(1, ranks->size() - 1) : 1;
  const bool spread_out = ranks && ranks->size() > 1;
  if (spread_out) ex.set_batch_flier(ranks->coordinator(base, threads, &g_cancel));

  const double interval =
      o.checkpoint_interval > 0 ? o.checkpoint_interval : cfg.checkpoint_interval_s;
  bool resumed = false;
  if (o.resume) {
    // Temporaries of a build that was killed while writing (its process is gone).
    io::remove_stale_temporaries(o.output);
    io::remove_stale_temporaries(ckpt);
    if (!std::filesystem::exists(ckpt)) {
      // Said even with --quiet: a resume that starts over should not go unnoticed.
      std::fprintf(stderr, "epc build: no checkpoint at %s; starting from the beginning\n",
                   ckpt.c_str());
    } else {
      ExplorationState st;
      std::string error;
      if (!load_checkpoint(ckpt, &st, &error)) {
        std::fprintf(stderr, "epc build: --resume: %s\n", error.c_str());
        return 2;
      }
      if (st.config_digest != digest) {
        std::fprintf(stderr,
                     "epc build: --resume: %s was written for another config, reference logs, seed "
                     "or shard; "
                     "remove it or build with the same inputs\n",
                     ckpt.c_str());
        return 2;
      }
      if (const std::string e = ex.resume(st); !e.empty()) {
        std::fprintf(stderr, "epc build: --resume: %s: %s\n", ckpt.c_str(), e.c_str());
        return 2;
      }
      if (!o.quiet)
        std::fprintf(stderr, "epc build: resuming at trajectory %d of %zu from %s\n", st.next,
                     ex.items().size(), ckpt.c_str());
      resumed = true;
    }
  }
  if (!o.from.empty() && !resumed) {
    ExplorationState st;
    st.tables = grown.tables;
    if (const std::string e = ex.resume(st); !e.empty()) {
      std::fprintf(stderr, "epc build: --from %s: %s\n", o.from.c_str(), e.c_str());
      return 2;
    }
  }

  if (!o.quiet) {
    std::fprintf(stderr, "epc build: %s: %zu trajectories (shard %d/%d), %s, %d threads\n",
                 o.config.c_str(), ex.items().size(), shard_index, shard_count,
                 plants->describe().c_str(), threads);
    if (ranks && ranks->size() > 1)
      std::fprintf(stderr, "epc build: MPI job of %d ranks: %d fly with %d threads each\n",
                   ranks->size(), ranks->size() - 1, threads);
  }
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  Progress progress(o.quiet, isatty(STDERR_FILENO) != 0);
  progress.start(ex.progress().done);
  auto last_ckpt = std::chrono::steady_clock::now();
  auto save = [&]() {
    ExplorationState st = ex.state();
    st.config_digest = digest;
    std::string error;
    if (!save_checkpoint(ckpt, st, &error))
      std::fprintf(stderr, "epc build: warning: checkpoint not written: %s\n", error.c_str());
    last_ckpt = std::chrono::steady_clock::now();
  };
  const auto explore_start = std::chrono::steady_clock::now();
  const int done_before = ex.progress().done;
  const long ticks_before = ex.progress().ticks;
  // Batches of several flights per worker keep the workers busy across flights of unequal
  // length; merging stays in trajectory order.
  while (ex.step(threads, 4 * threads * flying_ranks, &g_cancel)) {
    progress.update(ex.progress());
    if (g_cancel.load()) break;
    if (std::chrono::duration<double>(std::chrono::steady_clock::now() - last_ckpt).count() >=
        interval)
      save();
  }
  progress.update(ex.progress(), true);
  progress.end();
  if (g_cancel.load()) {
    int code = 0;
    const std::string why = stop_reason(ranks.get(), code);
    if (spread_out) std::fprintf(stderr, "epc build: %s\n", why.c_str());
    save();
    std::fprintf(stderr,
                 "epc build: %s after %d trajectories; checkpoint %s; continue with --resume%s\n",
                 spread_out ? "stopped" : why.c_str(), ex.progress().done, ckpt.c_str(),
                 spread_out ? " (the same command; any number of ranks, or one process)" : "");
    return code;
  }
  const double explore_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - explore_start).count();

  TableBudget budget;
  budget.max_per_table = settings.max_per_table;
  budget.max_bytes = cfg.max_bytes;
  budget.keep_first = grown.kept;
  BudgetedDatabase final;
  RefinementResult refined;
  const bool refine_now = cfg.has_refinement && shard_count == 1;
  const auto r0 = std::chrono::steady_clock::now();
  if (refine_now) {
    if (!o.quiet)
      std::fprintf(stderr, "epc build: refinement on %s (target %.3f%%, at most %d rounds)\n",
                   cfg.refinement.validation_file.c_str(), 100.0 * cfg.refinement.target_coverage,
                   cfg.refinement.max_rounds);
    auto report_round = [&](const RefinementRound& r, int round, bool flown) {
      if (o.quiet) return;
      if (!flown)
        std::fprintf(stderr,
                     "epc build: refinement round %d: validation coverage %.3f%% (%ld misses, "
                     "%d trajectories with misses)\n",
                     round, 100.0 * r.coverage(), r.ticks - r.hits, r.missed_trajectories);
      else
        std::fprintf(stderr,
                     "epc build: refinement round %d: %d restart points, %d flights, %ld new "
                     "controllers\n",
                     round, r.restarts, r.flights, r.added);
    };
    RestartBatchFlier remote;
    RemoteReplay remote_replay;
    if (spread_out) {
      remote = ranks->restart_coordinator(base, threads, &g_cancel);
      remote_replay = ranks->replay_coordinator(
          kValidationSet, interleave(cfg.refinement.validation).count, threads, &g_cancel);
    }
    refined = refine(base, ex.explored(), cfg.refinement, budget, *plants, settings.flight, o.seed,
                     threads, &g_cancel, report_round, remote, remote_replay);
    if (refined.cancelled || g_cancel.load()) {
      int code = 0;
      const std::string why = stop_reason(ranks.get(), code);
      save();
      std::fprintf(stderr,
                   "epc build: %s in the refinement; checkpoint %s (the refinement starts again "
                   "on --resume)\n",
                   why.c_str(), ckpt.c_str());
      return code;
    }
    final = std::move(refined.final);
  } else {
    if (cfg.has_refinement && !o.quiet)
      std::fprintf(stderr,
                   "epc build: note: no refinement in a shard (it needs the whole database)\n");
    final = apply_budget(ex.explored(), budget);
  }
  const double refine_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - r0).count();
  DatabaseData data = std::move(final.data);
  ex.add_statistics(data, final.pruned);
  record_budget(budget, final, data);
  if (refine_now) record_refinement(cfg.refinement, refined, data);
  if (!o.from.empty()) {
    data.statistics.emplace_back("exploration.grown_from_entries", grown.entries);
  }
  if (added_references > 0)
    data.statistics.emplace_back("exploration.added_references", added_references);
  record_plant(cfg.plant, data);
  record_feedforward(cfg.project.problem.feedforward, data);
  std::vector<DatabaseData> databases{data};
  InnerExplorationResult inner;
  double inner_s = 0.0;
  if (cfg.has_inner) {
    // The inner (attitude) database: the exploration's trajectories flown again by the
    // exact outer MPC over the exact inner MPC (section 2.2), into the same artifact.
    DatabaseData inner_base = database_data(cfg.project.vehicle, cfg.inner_problem);
    inner_base.name = "inner_loop";
    InnerExplorationSettings is;
    is.flights = cfg.inner_flights;
    is.max_per_table = cfg.inner_max_per_table;
    is.seed = o.seed;
    is.flight = settings.flight;
    const TrajectorySource src = interleave(cfg.trajectories);
    if (!o.quiet)
      std::fprintf(stderr, "epc build: inner loop: %d trajectories under the exact MPCs\n",
                   is.flights > 0 ? std::min(is.flights, src.count) : src.count);
    const auto i0 = std::chrono::steady_clock::now();
    DatabaseData outer_base = base;
    outer_base.tables.clear();
    inner = explore_inner(outer_base, inner_base, src, cfg.plant, cfg.project.vehicle, is, threads,
                          &g_cancel);
    inner_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - i0).count();
    if (g_cancel.load()) {
      int code = 0;
      const std::string why = stop_reason(ranks.get(), code);
      save();
      std::fprintf(stderr,
                   "epc build: %s in the inner-loop exploration; checkpoint %s; continue with "
                   "--resume\n",
                   why.c_str(), ckpt.c_str());
      return code;
    }
    record_plant(cfg.plant, inner.database);
    record_feedforward(cfg.project.problem.feedforward, inner.database);
    databases.push_back(inner.database);
  }
  io::WriteOptions wo;
  wo.created_utc = fixed_timestamp();
  std::string error;
  if (!io::write_artifact(o.output, databases, &error, wo)) {
    std::fprintf(stderr, "epc build: %s\n", error.c_str());
    return 1;
  }
  std::error_code ec;
  std::filesystem::remove(ckpt, ec);
  // The artifact is complete: from here a signal needs no checkpoint, so it ends the process
  // at once (the evaluation flights below write nothing) instead of waiting for them.
  std::signal(SIGINT, SIG_DFL);
  std::signal(SIGTERM, SIG_DFL);
  if (g_cancel.load()) return interrupted_after_writing(o.output);
  const double total_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (o.quiet) return 0;

  BuildFigures fig;
  fig.trajectories = ex.progress().done - done_before;
  fig.ticks = ex.progress().ticks - ticks_before;
  fig.explore_seconds = explore_s;
  fig.total_seconds = total_s;
  fig.threads = threads;
  fig.refine_seconds = refine_now ? refine_s : 0.0;
  fig.from = o.from;
  fig.validation = refine_now ? cfg.refinement.validation_file : std::string();
  print_build_summary(stdout, o.output, data, ex.state().stop_reason, fig);
  if (cfg.has_inner) {
    std::printf(
        "  inner database      '%s': %d trajectories, %ld inner ticks, %ld QP failures, "
        "%.1f s\n",
        inner.database.name.c_str(), inner.flights, inner.ticks, inner.qp_failures, inner_s);
    std::printf("  inner controllers  ");
    for (std::size_t t = 0; t < inner.database.tables.size(); ++t)
      std::printf(" table %zu: %lld", t,
                  static_cast<long long>(inner.database.tables[t].entries()));
    std::printf("   pruned %ld\n", inner.pruned);
  }
  if (cfg.has_evaluation && !o.no_evaluation) {
    std::string e;
    const auto db = Database::create(data, &e);
    if (!db) {
      std::fprintf(stderr, "epc build: the built database does not load: %s\n", e.c_str());
      return 1;
    }
    const EvaluationOptions eo = evaluation_options(cfg, threads);
    const auto e0 = std::chrono::steady_clock::now();
    // A cascaded build is evaluated as it flies: the outer database over the inner one.
    std::shared_ptr<const Database> inner_db;
    if (cfg.has_inner) {
      inner_db = Database::create(inner.database, &e);
      if (!inner_db) {
        std::fprintf(stderr, "epc build: the inner database does not load: %s\n", e.c_str());
        return 1;
      }
    }
    std::shared_ptr<PlantFactory> eval_plants = plants;
    std::shared_ptr<InnerLoopRecord> inner_record;
    if (inner_db) {
      const CascadedPlants cp =
          cascaded_plants(cfg.plant, cfg.project.vehicle, inner_db,
                          inner_database_options(cfg.project.problem.feedforward));
      eval_plants = cp.plants;
      inner_record = cp.inner;
    }
    // Under MPI the ranks fly it (not a cascaded build's: its plants carry the inner database).
    const TrajectorySource eval_source = interleave(cfg.evaluation.trajectories);
    RemoteReplay remote;
    if (spread_out && !inner_db)
      remote = ranks->replay_coordinator(kEvaluationSet, eval_source.count, threads, &g_cancel);
    EvaluationResult r;
    if (remote) {
      std::vector<FlightSummary> flown;
      if (!remote(data, flown)) {
        std::fprintf(stderr,
                     "epc build: the evaluation did not complete: %s; %s holds the database "
                     "without its evaluation figures\n",
                     ranks->account_for_ranks(false).c_str(), o.output.c_str());
        return 1;
      }
      r = evaluation_of(flown);
    } else {
      r = evaluate_database(*db, eval_source, *eval_plants, eo);
    }
    const double es = std::chrono::duration<double>(std::chrono::steady_clock::now() - e0).count();
    // The inner counts of this evaluation, before the size curve flies the set again.
    const InnerLoopCounts inner_eval = inner_record ? inner_record->total() : InnerLoopCounts{};
    const CoverageInterval ci = coverage_interval(r);
    print_evaluation(stdout, cfg.evaluation.file, r, ci, es);
    // Which references the estimate rests on, and whether any was explored (or refined on):
    // a shared one makes the estimate optimistic.
    std::printf("  evaluation set      %s\n",
                describe_families(cfg.evaluation.trajectories).c_str());
    std::vector<TrajectoryFamily> seen = cfg.trajectories;
    if (cfg.has_refinement)
      seen.insert(seen.end(), cfg.refinement.validation.begin(), cfg.refinement.validation.end());
    const std::vector<std::string> shared = shared_references(seen, cfg.evaluation.trajectories);
    if (shared.empty())
      std::printf("  disjoint            no family seed or log shared with the exploration%s\n",
                  cfg.has_refinement ? " or the refinement" : "");
    else
      for (const std::string& s : shared)
        std::printf(
            "  warning             the evaluation shares %s with the exploration: the "
            "estimate is optimistic\n",
            s.c_str());
    // The estimate travels with the artifact: written again (atomically, like the first
    // time) with the held-out coverage and its interval among the outer database's figures.
    databases.front().statistics.emplace_back("evaluation.coverage", r.coverage());
    databases.front().statistics.emplace_back("evaluation.coverage_ci_low", ci.low);
    databases.front().statistics.emplace_back("evaluation.coverage_ci_high", ci.high);
    databases.front().statistics.emplace_back("evaluation.trajectories", ci.trajectories);
    // Coverage against size on the same flights, for a user choosing max_bytes.
    const std::vector<SizePoint> curve = size_curve(data, eval_source, *eval_plants, eo, 8, remote);
    print_size_curve(stdout, curve);
    record_size_curve(curve, databases.front());
    // Signals wait for this write (a kill in it would leave its temporary behind); the
    // artifact written before stays until the new one is renamed over it.
    std::signal(SIGINT, on_signal);
    std::signal(SIGTERM, on_signal);
    if (!io::write_artifact(o.output, databases, &error, wo)) {
      std::fprintf(stderr, "epc build: %s\n", error.c_str());
      return 1;
    }
    std::signal(SIGINT, SIG_DFL);
    std::signal(SIGTERM, SIG_DFL);
    if (g_cancel.load()) return interrupted_after_writing(o.output);
    if (inner_db)
      std::printf(
          "  inner coverage      %.3f%%  (%ld of %ld inner queries from the database, "
          "%ld fallback)\n",
          100.0 * inner_eval.coverage(), inner_eval.hits, inner_eval.ticks, inner_eval.fallbacks);
  }
  if (spread_out) {
    // Per rank: time spent flying and the bytes it sent to rank 0 (the reduce); rank 0's time
    // waiting for them, the rest of the build's being its serial part.
    const double wall =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::printf(
        "  ranks               rank 0 merged for %.1f s, waited for the ranks %.1f s of %.1f s; ",
        ex.progress().merge_seconds, ranks->wait_seconds(), wall);
    for (int r = 1; r < ranks->size(); ++r)
      std::printf("%s%d: busy %.1f s, sent %.2f MB", r > 1 ? "; " : "", r,
                  ranks->busy_seconds()[static_cast<std::size_t>(r)],
                  ranks->bytes()[static_cast<std::size_t>(r)] / 1e6);
    std::printf("\n");
  }
  if (spread_out && ranks->replay_traffic().replays > 0) {
    const RankSession::ReplayTraffic& t = ranks->replay_traffic();
    std::printf(
        "  rank replays        %d replays of %ld trajectories on the ranks: databases sent "
        "%.2f MB, figures received %.3f MB\n",
        t.replays, t.flights, t.database_bytes / 1e6, t.figure_bytes / 1e6);
  }
  return 0;
}

}  // namespace

void register_build(CLI::App& app) {
  CLI::App* sub = app.add_subcommand(
      "build", "Explore trajectories in closed-loop simulation and compile a controller database");
  sub->add_option("config", g_build.config,
                  "Build config naming vehicle, problem, exploration and evaluation")
      ->required()
      ->check(CLI::ExistingFile);
  sub->add_option("-o,--output", g_build.output, "Artifact to write (HDF5)")->required();
  sub->add_option("--threads", g_build.threads, "Worker threads (default: all cores)")
      ->check(IntegerIn(1, 1024));
  sub->add_option("--seed", g_build.seed, "Seed of the flights' start offsets and estimate noise")
      ->check(Uint64Decimal())
      ->capture_default_str();
  sub->add_option("--shard", g_build.shard,
                  "Explore the deterministic slice I/N (trajectories i with i % N == I)")
      ->capture_default_str();
  sub->add_flag("--resume", g_build.resume,
                "Continue from the checkpoint of an interrupted build of the same inputs");
  sub->add_option("--checkpoint", g_build.checkpoint,
                  "Checkpoint file (default: OUTPUT.checkpoint)");
  sub->add_option("--checkpoint-interval", g_build.checkpoint_interval,
                  "Seconds between checkpoints (default: the exploration config's)")
      ->check(FiniteNumber(0, 1e9, true));
  sub->add_option("--name", g_build.name,
                  "Name of the database inside the artifact (default: the problem's model)");
  sub->add_option("--add-references", g_build.references,
                  "Also explore these logs (a CSV file, or a folder whose *.csv are taken in "
                  "name order), flown after the config's families; repeatable")
      ->expected(1)
      ->take_all();
  sub->add_option("--from", g_build.from,
                  "Grow this artifact's database: fly only the --add-references logs (and the "
                  "config's refinement) on top of its controllers, all of which are kept")
      ->check(CLI::ExistingFile);
  sub->add_flag("--no-evaluation", g_build.no_evaluation,
                "Skip the held-out evaluation after the build");
  sub->add_flag("-q,--quiet", g_build.quiet, "No progress and no summary");
  sub->callback([] { set_command([] { return run_build(g_build); }); });
}

}  // namespace epc::cli
