// Exploration throughput (report Alg. 3): simulated ticks per second (each tick one exact
// QP solve, one simulator outer period of RK4 at 1 kHz with the attitude loop, one
// builder observation) for one flight, and for a whole exploration against the thread
// count. The flights are the first 32 of the default exploration config.
#include <benchmark/benchmark.h>

#include "epc/compiler/explore/build_config.hpp"
#include "epc/compiler/explore/exploration.hpp"

namespace {

using namespace epc;
using namespace epc::compiler;

const BuildConfig& config() {
  static const BuildConfig c = load_build_config(EPC_SOURCE_DIR "/datasets/configs/default.yaml");
  return c;
}

TrajectorySource first(int n) {
  TrajectorySource s = interleave(config().trajectories);
  s.count = std::min(s.count, n);
  return s;
}

// One flight of the rigid-body plant under the exact MPC, ticks per second.
void BM_ExplorationFlight(benchmark::State& state) {
  const BuildConfig& c = config();
  const DatabaseData base = database_data(c.project.vehicle, c.project.problem);
  ExperienceFlier flier(base);
  const auto plants = make_plants(c);
  const TrajectorySource src = first(8);
  long ticks = 0;
  int i = 0;
  for (auto _ : state) {
    const auto traj = src.make(i % src.count);
    const auto plant = plants->make(static_cast<std::uint64_t>(i));
    const FlightExperience f = flier.fly(*traj, *plant, c.settings.flight, 1);
    ticks += f.ticks;
    ++i;
  }
  state.counters["ticks_per_s"] =
      benchmark::Counter(static_cast<double>(ticks), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_ExplorationFlight)->Unit(benchmark::kMillisecond)->MinTime(2.0);

// A whole exploration of 32 trajectories (merge included) on state.range(0) threads.
void BM_Exploration(benchmark::State& state) {
  const BuildConfig& c = config();
  const DatabaseData base = database_data(c.project.vehicle, c.project.problem);
  const int threads = static_cast<int>(state.range(0));
  long ticks = 0;
  for (auto _ : state) {
    ExplorationSettings s = c.settings;
    s.target_coverage = 0;  // fly all 32
    Exploration ex(base, first(32), make_plants(c), s);
    while (ex.step(threads, 4 * threads)) {
    }
    ticks += ex.progress().ticks;
  }
  state.counters["ticks_per_s"] =
      benchmark::Counter(static_cast<double>(ticks), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_Exploration)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
