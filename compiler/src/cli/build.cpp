// `epc build CONFIG.yaml -o DB.h5`: explore the config's trajectories in the closed-loop
// simulation (report Alg. 3), compile the controllers, Phi and Omega into an artifact, and
// evaluate it on the config's held-out set. Long builds checkpoint; --resume continues. The
// build is compiler::build_databases(); this file parses, shows the progress, catches the
// signals, joins an MPI job's ranks and prints.
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <memory>
#include <string>

#include "commands.hpp"
#include "epc/compiler/build/build.hpp"
#include "mpi_build.hpp"
#include "options.hpp"
#include "progress.hpp"
#include "summary.hpp"

namespace epc::cli {
namespace {

struct BuildOptions {
  compiler::BuildOptions build;
  bool quiet = false;
  bool no_evaluation = false;
};

BuildOptions g_build;
std::atomic<bool> g_cancel{false};
volatile std::sig_atomic_t g_signal = 0;

extern "C" void on_signal(int sig) {
  g_signal = sig;
  g_cancel.store(true);
}

void print_written(const compiler::BuildResult& r) {
  print_build_summary(stdout, r.output, r.database, r.stop_reason, r.figures);
  if (!r.has_inner) return;
  const compiler::InnerExplorationResult& inner = r.inner;
  std::printf(
      "  inner database      '%s': %d trajectories, %ld inner ticks, %ld QP failures, %.1f s\n",
      inner.database.name.c_str(), inner.flights, inner.ticks, inner.qp_failures, r.inner_seconds);
  std::printf("  inner controllers  ");
  for (std::size_t t = 0; t < inner.database.tables.size(); ++t)
    std::printf(" table %zu: %lld", t, static_cast<long long>(inner.database.tables[t].entries()));
  std::printf("   pruned %ld\n", inner.pruned);
}

void print_evaluated(const compiler::BuildResult& r) {
  print_evaluation(stdout, r.evaluation_file, r.evaluation, r.interval, r.evaluation_seconds);
  std::printf("  evaluation set      %s\n", r.evaluation_set.c_str());
  if (r.shared.empty())
    std::printf("  disjoint            no family seed or log shared with the exploration%s\n",
                r.refined ? " or the refinement" : "");
  else
    for (const std::string& s : r.shared)
      std::printf(
          "  warning             the evaluation shares %s with the exploration: the estimate "
          "is optimistic\n",
          s.c_str());
  print_size_curve(stdout, r.size_curve);
}

// What only a cluster job prints: per rank its time flying and the bytes it sent to rank 0
// (the reduce); rank 0's time waiting for them, the rest of the build's being its serial part.
void print_ranks(const RankSession& ranks, const compiler::BuildResult& r, double wall) {
  std::printf(
      "  ranks               rank 0 merged for %.1f s, waited for the ranks %.1f s of %.1f s; ",
      r.merge_seconds, ranks.wait_seconds(), wall);
  for (int k = 1; k < ranks.size(); ++k)
    std::printf("%s%d: busy %.1f s, sent %.2f MB", k > 1 ? "; " : "", k,
                ranks.busy_seconds()[static_cast<std::size_t>(k)],
                ranks.bytes()[static_cast<std::size_t>(k)] / 1e6);
  std::printf("\n");
  if (ranks.replay_traffic().replays > 0) {
    const RankSession::ReplayTraffic& t = ranks.replay_traffic();
    std::printf(
        "  rank replays        %d replays of %ld trajectories on the ranks: databases sent "
        "%.2f MB, figures received %.3f MB\n",
        t.replays, t.flights, t.database_bytes / 1e6, t.figure_bytes / 1e6);
  }
}

int run_build(const BuildOptions& cli) {
  const auto t0 = std::chrono::steady_clock::now();
  compiler::BuildOptions o = cli.build;
  o.evaluate = !cli.quiet && !cli.no_evaluation;
  o.cancel = &g_cancel;
  o.signal = &g_signal;
  // A cluster job: the session (MPI_Init .. MPI_Finalize) lives as long as this call.
  std::unique_ptr<RankSession> ranks;
  o.launched_as_ranks = launched_as_ranks();
  if (built_with_mpi())
    o.join_ranks = [&ranks]() -> compiler::BuildRanks* {
      ranks = std::make_unique<RankSession>();
      return ranks.get();
    };
  compiler::BuildEvents& ev = o.events;
  ev.warning = [](const std::string& line) {
    std::fprintf(stderr, "epc build: %s\n", line.c_str());
  };
  ev.catch_signals = [](bool on) {
    std::signal(SIGINT, on ? on_signal : SIG_DFL);
    std::signal(SIGTERM, on ? on_signal : SIG_DFL);
  };
  Progress progress(cli.quiet, isatty(STDERR_FILENO) != 0);
  ev.exploration_started = [&progress](int done) { progress.start(done); };
  ev.progress = [&progress](const compiler::ExplorationProgress& p, bool last) {
    progress.update(p, last);
    if (last) progress.end();
  };
  if (!cli.quiet) {
    ev.note = ev.warning;
    ev.written = print_written;
    ev.evaluated = print_evaluated;
  }
  const compiler::BuildResult r = compiler::build_databases(o);
  if (r.exit_code != 0) {
    if (!r.error.empty()) std::fprintf(stderr, "epc build: %s\n", r.error.c_str());
    return r.exit_code;
  }
  if (ranks && ranks->rank() != 0) return 0;
  if (r.evaluated && r.has_inner)
    std::printf(
        "  inner coverage      %.3f%%  (%ld of %ld inner queries from the database, %ld "
        "fallback)\n",
        100.0 * r.inner_evaluation.coverage(), r.inner_evaluation.hits, r.inner_evaluation.ticks,
        r.inner_evaluation.fallbacks);
  if (ranks && ranks->size() > 1 && !cli.quiet)
    print_ranks(*ranks, r,
                std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  return 0;
}

}  // namespace

void register_build(CLI::App& app) {
  CLI::App* sub = app.add_subcommand(
      "build", "Explore trajectories in closed-loop simulation and compile a controller database");
  sub->add_option("config", g_build.build.config,
                  "Build config naming vehicle, problem, exploration and evaluation")
      ->required()
      ->check(CLI::ExistingFile);
  sub->add_option("-o,--output", g_build.build.output, "Artifact to write (HDF5)")->required();
  sub->add_option("--threads", g_build.build.threads, "Worker threads (default: all cores)")
      ->check(IntegerIn(1, 1024));
  sub->add_option("--seed", g_build.build.seed,
                  "Seed of the flights' start offsets and estimate noise")
      ->check(Uint64Decimal())
      ->capture_default_str();
  sub->add_option("--shard", g_build.build.shard,
                  "Explore the deterministic slice I/N (trajectories i with i % N == I)")
      ->capture_default_str();
  sub->add_flag("--resume", g_build.build.resume,
                "Continue from the checkpoint of an interrupted build of the same inputs");
  sub->add_option("--checkpoint", g_build.build.checkpoint,
                  "Checkpoint file (default: OUTPUT.checkpoint)");
  sub->add_option("--checkpoint-interval", g_build.build.checkpoint_interval,
                  "Seconds between checkpoints (default: the exploration config's)")
      ->check(FiniteNumber(0, 1e9, true));
  sub->add_option("--name", g_build.build.name,
                  "Name of the database inside the artifact (default: the problem's model)");
  sub->add_option("--add-references", g_build.build.references,
                  "Also explore these logs (a CSV file, or a folder whose *.csv are taken in "
                  "name order), flown after the config's families; repeatable")
      ->expected(1)
      ->take_all();
  sub->add_option("--from", g_build.build.from,
                  "Grow this artifact's database: fly only the --add-references logs (and the "
                  "config's refinement) on top of its controllers, all of which are kept")
      ->check(CLI::ExistingFile);
  sub->add_flag("--no-evaluation", g_build.no_evaluation,
                "Skip the held-out evaluation after the build");
  sub->add_flag("-q,--quiet", g_build.quiet, "No progress and no summary");
  sub->callback([] { set_command([] { return run_build(g_build); }); });
}

}  // namespace epc::cli
