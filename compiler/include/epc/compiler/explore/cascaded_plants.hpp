#pragma once
// The cascade as it flies (docs/cascaded.md): outer-loop plants on the rigid body whose
// attitude loop is an inner-loop database queried onboard-style, one AttitudeMpcController
// (database mode) per plant, and the counters of those controllers after the flights, which
// give the inner database's coverage. What `epc report` replays for a cascaded artifact and
// what a cascaded build's evaluation flies.
//
// Typical use:
//   const CascadedPlants cp = cascaded_plants(plant, vehicle, inner_db,
//                                             inner_database_options(feedforward));
//   ... replay or evaluate_database(outer_db, source, *cp.plants, ...) ...
//   const InnerLoopCounts all = cp.inner->total();
//   const InnerLoopCounts first = cp.inner->of_stream(mix_stream(seed, 0));  // trajectory 0
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

#include "epc/compiler/control/attitude_mpc.hpp"
#include "epc/compiler/explore/build_config.hpp"
#include "epc/compiler/explore/plant.hpp"

namespace epc::compiler {

/// The databases of an artifact a report flies. `subject` indexes the database replayed (an
/// outer-loop or full-state one), `inner` the inner-loop database flown under it as the
/// attitude loop, or -1. On failure subject is -1 and `error` says why.
struct ReportSelection {
  int subject = -1;
  int inner = -1;
  std::string note;   ///< something the user should know about the choice, or empty
  std::string error;  ///< empty on success
};

/// With `name` empty: the first database that is not an inner-loop one and, when it is an
/// outer-loop database and the artifact holds an inner-loop database, the first of those under
/// it (a cascaded artifact flies as it was built, outer over inner). With `name`: that database;
/// an outer-loop one then flies alone, over the simulator's attitude PD (with a note when the
/// artifact has an inner loop). An inner-loop database is never a subject: it is an attitude
/// loop. Allocates.
ReportSelection select_report_databases(const std::vector<DatabaseData>& databases,
                                        const std::string& name);

/// Summed AttitudeMpcCounters of database-mode inner controllers.
struct InnerLoopCounts {
  long controllers = 0;  ///< flights (one controller each)
  long ticks = 0, hits = 0, fallbacks = 0, rejected = 0, candidates = 0;
  /// hits / ticks; 0 without ticks.
  double coverage() const {
    return ticks ? static_cast<double>(hits) / static_cast<double>(ticks) : 0.0;
  }
};

/// The inner controllers the plants of a CascadedPlants made, each with the stream of the plant
/// it flies in (PlantFactory::make). Thread-safe; read the counts once the flights are over.
class InnerLoopRecord {
 public:
  void add(std::uint64_t stream, std::shared_ptr<AttitudeMpcController> controller);
  InnerLoopCounts total() const;
  /// The controllers of the plants made with `stream` (one per flight of that stream).
  InnerLoopCounts of_stream(std::uint64_t stream) const;

 private:
  mutable std::mutex mutex_;
  std::vector<std::pair<std::uint64_t, std::shared_ptr<AttitudeMpcController>>> made_;
};

struct CascadedPlants {
  std::shared_ptr<PlantFactory> plants;
  std::shared_ptr<InnerLoopRecord> inner;
};

/// The attitude controllers' options of a cascaded flight: database mode, no experience
/// recorded, the parameters formed with the feedforward the databases were built with
/// (input feedforward as uref, rate references from the state feedforward).
AttitudeMpcOptions inner_database_options(const FeedforwardSwitch& feedforward);

/// Outer-loop plants (make_plants(plant, vehicle, "outer_loop", ...)) flying `inner` (an
/// inner_loop database, shared read-only) as each plant's attitude loop, with `options`
/// (record and record_capacity are forced off). Throws std::invalid_argument for a null or
/// non-inner-loop database and for a plant other than the rigid body. Allocates.
CascadedPlants cascaded_plants(const PlantConfig& plant, const VehicleConfig& vehicle,
                               std::shared_ptr<const Database> inner,
                               const AttitudeMpcOptions& options);

}  // namespace epc::compiler
