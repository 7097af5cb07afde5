#pragma once
// Miss-driven refinement of an explored database. The database as the build would write it
// (pruned to its budget) flies a validation set of references under the runtime's query;
// where it misses, exploration flies again: short flights restarted at the reference time
// of the miss from the state the vehicle was in (and from perturbed copies of that state,
// with the reference played slightly faster or slower), their optimal active sets merged
// into the database. Rounds repeat until the validation coverage reaches its target or the
// rounds are spent. Everything is a pure function of the inputs and the seed: flights run in
// parallel and merge in a fixed order, so the result does not depend on the thread count.
//
// The validation set is fitted by this loop, so its final coverage is optimistic; the
// estimate a build prints comes from its evaluation set, which refinement never sees.
#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "epc/compiler/explore/exploration.hpp"
#include "epc/compiler/explore/table_budget.hpp"
#include "epc/compiler/trajectory_family.hpp"

namespace epc::compiler {

struct RefinementSettings {
  std::string validation_file;  ///< where the set came from, for the summary
  std::vector<TrajectoryFamily> validation;
  FlightOptions validation_flight;  ///< start offsets and settle time of the validation flights
  std::uint64_t validation_seed = 0;
  double target_coverage = 0.9995;  ///< of the validation set's ticks
  int max_rounds = 3;               ///< rounds of restart flights
  int max_restarts = 300;           ///< restart points per round (evenly thinned beyond)
  int perturbations = 3;            ///< flights per restart point: the miss state, then perturbed
  double restart_duration = 3.0;    ///< s flown from a restart point
  double restart_spacing = 1.0;     ///< s: at most one restart point per this much of a flight
  double position_perturbation = 0.3;  ///< m, uniform per axis
  double velocity_perturbation = 0.5;  ///< m/s, uniform per axis
  double speed_perturbation = 0.15;    ///< the reference played at 1 +- this speed
};

struct RefinementRound {
  long ticks = 0, hits = 0;  ///< the validation replay before this round's flights
  int missed_trajectories = 0;
  int restarts = 0, flights = 0;
  long added = 0;  ///< entries new to the (unpruned) database after the flights
  double coverage() const {
    return ticks ? static_cast<double>(hits) / static_cast<double>(ticks) : 0.0;
  }
};

struct RefinementResult {
  DatabaseData explored;   ///< the grown content, unpruned
  BudgetedDatabase final;  ///< `explored` pruned to the budget: what the validation last flew
  std::vector<RefinementRound> rounds;  ///< the last one has no flights: the final replay
  bool target_met = false;
  bool cancelled = false;
};

/// A restart point: the reference `trajectory` of the validation set at time `t`, the vehicle
/// at position p and velocity v.
struct RestartPoint {
  int trajectory = 0;
  double t = 0;
  Vec3 p = Vec3::Zero(), v = Vec3::Zero();
};

/// The restart points of flown logs: the first missed tick of each flight and every later
/// one at least `spacing` seconds after the previous point, in trajectory and tick order,
/// thinned evenly to at most `max_points`.
std::vector<RestartPoint> restart_points(const std::vector<TrajectoryLog>& logs, double spacing,
                                         int max_points);
/// The same from the flights' summaries (summarize_flight() with the spacing): their missed
/// ticks in trajectory order, thinned evenly to at most `max_points`.
std::vector<RestartPoint> restart_points(const std::vector<FlightSummary>& flights, int max_points);

/// The validation set as each round flies it: its references, the validation flight options
/// with the exploration's feedforward switch, the validation seed, and the restart spacing.
ReplaySet validation_set(const RefinementSettings& settings, const PlantFactory& plants,
                         const FlightOptions& flight);

/// One restart flight, all that makes it: the validation reference, the time it restarts at,
/// its time scale, the start state and the flight's stream. Plain data (sent between the
/// ranks of a cluster build as bytes).
struct RestartFlight {
  std::int32_t trajectory = 0;
  double t = 0.0, scale = 1.0;
  double p[3] = {0, 0, 0}, v[3] = {0, 0, 0};
  std::uint64_t stream = 0;
};

/// How a refinement's restart flights fly: its validation references (made once) and the
/// restart flight options. Shared read-only by worker threads (and built alike on every rank).
class RestartFlier {
 public:
  /// `flight` carries the exploration's feedforward switch. Allocates.
  RestartFlier(const RefinementSettings& settings, const PlantFactory& plants,
               const FlightOptions& flight);
  FlightExperience fly(const RestartFlight& r, ExperienceFlier& flier,
                       const std::atomic<bool>* cancel = nullptr) const;
  const std::vector<std::shared_ptr<const Trajectory>>& references() const { return refs_; }

 private:
  const PlantFactory& plants_;
  std::vector<std::shared_ptr<const Trajectory>> refs_;
  FlightOptions restart_;
  double duration_;
};

/// Flies restart flights elsewhere (a cluster's ranks) and returns one experience per flight in
/// the order given; false when cancelled.
using RestartBatchFlier =
    std::function<bool(const std::vector<RestartFlight>&, std::vector<FlightExperience>&)>;

/// Called after each validation replay and after each round's flights.
using RefinementProgress = std::function<void(const RefinementRound&, int round, bool flown)>;

/// Refines `explored` (a builder's unpruned content of `base`'s problem). With `remote`, the
/// restart flights fly there instead of on local threads, and with `remote_replay` the
/// validation replays (the same flights, so the same result). `flight` carries
/// the exploration's feedforward switch; `seed` the build's. `threads` >= 1. Once `cancel`
/// is set the loop stops between flights (result.cancelled, nothing of that round merged).
/// Allocates.
RefinementResult refine(const DatabaseData& base, DatabaseData explored,
                        const RefinementSettings& settings, const TableBudget& budget,
                        const PlantFactory& plants, const FlightOptions& flight, std::uint64_t seed,
                        int threads, const std::atomic<bool>* cancel = nullptr,
                        const RefinementProgress& progress = {},
                        const RestartBatchFlier& remote = {},
                        const RemoteReplay& remote_replay = {});

/// Records the refinement among `data`'s statistics ("refinement.*": rounds, validation
/// coverage before and after, flights, controllers added).
void record_refinement(const RefinementSettings& settings, const RefinementResult& result,
                       DatabaseData& data);

}  // namespace epc::compiler
