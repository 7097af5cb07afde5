#pragma once
// Exploration of the cascaded EPC's inner (attitude) database (report Alg. 3 for the inner
// loop, section 2.2): trajectories flown on the rigid body by the outer loop's exact MPC over
// the inner loop's exact attitude MPC (AttitudeMpcController, 200 Hz, its reference horizon
// built from the outer plan), every inner tick's optimal active set recorded. Flights run in
// parallel, each with its own controllers, and merge in trajectory order, so the result does
// not depend on the thread count. The outer database is explored separately (Exploration);
// `epc build` with an `inner_problem` writes both into one artifact.
#include <cstdint>

#include "epc/compiler/config.hpp"
#include "epc/compiler/explore/build_config.hpp"
#include "epc/compiler/explore/exploration.hpp"

namespace epc::compiler {

struct InnerExplorationSettings {
  int flights = 0;        ///< trajectories of the source flown, from its start (0 = all)
  int max_per_table = 0;  ///< final bound on entries per table (least visited pruned); 0 = off
  std::uint64_t seed = 0;
  FlightOptions flight;
};

struct InnerExplorationResult {
  DatabaseData database;  ///< the inner database (tables pruned, statistics "inner.*")
  int flights = 0;
  long ticks = 0;          ///< inner ticks flown
  long qp_failures = 0;    ///< inner ticks flown by the fallback
  long dropped_ticks = 0;  ///< optimal ticks not recorded (log full)
  long pruned = 0;
};

/// `outer`: the outer-loop problem (the exact MPC flown above the inner loop); `inner`: the
/// inner-loop problem to explore. `cancel` (optional) is polled between flights; a cancelled
/// run returns an empty result. Throws std::invalid_argument for wrong models or an unusable
/// plant. Allocates.
InnerExplorationResult explore_inner(const DatabaseData& outer, const DatabaseData& inner,
                                     const TrajectorySource& source, const PlantConfig& plant,
                                     const VehicleConfig& vehicle,
                                     const InnerExplorationSettings& settings, int threads,
                                     const std::atomic<bool>* cancel = nullptr);

}  // namespace epc::compiler
