#include "epc/compiler/explore/inner_exploration.hpp"

#include <cmath>
#include <memory>
#include <stdexcept>
#include <vector>

#include "epc/compiler/control/attitude_mpc.hpp"
#include "epc/compiler/explore/flight.hpp"
#include "epc/compiler/explore/parallel.hpp"

namespace epc::compiler {

InnerExplorationResult explore_inner(const DatabaseData& outer, const DatabaseData& inner,
                                     const TrajectorySource& source, const PlantConfig& plant,
                                     const VehicleConfig& vehicle,
                                     const InnerExplorationSettings& settings, int threads,
                                     const std::atomic<bool>* cancel) {
  if (outer.model != "outer_loop" || inner.model != "inner_loop")
    throw std::invalid_argument("inner exploration: needs an outer_loop and an inner_loop problem");
  if (plant.kind != "rigid_body")
    throw std::invalid_argument("inner exploration: the attitude loop needs the rigid body plant");
  const int n = settings.flights > 0 ? std::min(settings.flights, source.count) : source.count;
  const int workers = std::max(1, threads);
  std::vector<std::unique_ptr<ExperienceFlier>> fliers;
  for (int w = 0; w < workers; ++w) fliers.push_back(std::make_unique<ExperienceFlier>(outer));

  // Inner ticks per flight: the log holds the whole flight, so nothing is dropped.
  const double inner_per_outer = plant.simulator.inner_rate_hz / plant.simulator.outer_rate_hz;
  struct Flown {
    DatabaseData content;
    AttitudeMpcCounters counters;
  };
  std::vector<Flown> flown(static_cast<std::size_t>(n));
  parallel_for(
      n, workers,
      [&](int i, int w) {
        const auto traj = source.make(i);
        const std::uint64_t stream = mix_stream(settings.seed, static_cast<std::uint64_t>(i));
        AttitudeMpcOptions ao;
        ao.parameters.input_feedforward = settings.flight.feedforward.input;
        ao.parameters.rate_reference = settings.flight.feedforward.state;
        const long outer_ticks =
            flight_ticks(*traj, settings.flight, 1.0 / plant.simulator.outer_rate_hz);
        ao.record_capacity =
            static_cast<int>(std::ceil(static_cast<double>(outer_ticks) * inner_per_outer)) + 8;
        auto ctl = std::make_shared<AttitudeMpcController>(inner, ao);
        const auto plants = rigid_body_plants(vehicle, plant.simulator, [ctl] { return ctl; });
        const auto pl = plants->make(stream);
        // A signal stops the flight at its next tick; everything flown is then discarded.
        fliers[static_cast<std::size_t>(w)]->fly(*traj, *pl, settings.flight, stream, cancel);
        Flown& f = flown[static_cast<std::size_t>(i)];
        f.content = ctl->experience();
        f.counters = ctl->counters();
      },
      cancel);
  if (cancel && cancel->load()) return {};

  InnerExplorationResult out;
  DatabaseBuilder builder(inner);
  for (const Flown& f : flown) {
    const std::string e = builder.absorb(f.content);
    if (!e.empty()) throw std::invalid_argument("inner exploration: " + e);
    out.ticks += f.counters.ticks;
    out.qp_failures += f.counters.qp_failures;
    out.dropped_ticks += f.counters.dropped_ticks;
  }
  out.flights = n;
  DatabaseData d = builder.finish();
  if (settings.max_per_table > 0) {
    DatabaseBuilder pruner(d, true);
    out.pruned =
        static_cast<long>(pruner.evict_to(static_cast<std::size_t>(settings.max_per_table), false));
    d = pruner.finish();
  }
  auto stat = [&](const std::string& k, double v) { d.statistics.emplace_back(k, v); };
  stat("inner.flights", n);
  stat("inner.ticks", static_cast<double>(out.ticks));
  stat("inner.qp_failures", static_cast<double>(out.qp_failures));
  stat("inner.dropped_ticks", static_cast<double>(out.dropped_ticks));
  stat("inner.pruned_entries", static_cast<double>(out.pruned));
  out.database = std::move(d);
  return out;
}

}  // namespace epc::compiler
