#pragma once
// The exploration of report Alg. 3 over a list of trajectories: flights in parallel
// (ExperienceFlier, one per worker thread), merged in trajectory order into one
// DatabaseBuilder, so that the result depends on the configs and the seed only, not on
// the thread count or the batch size. Stop criteria are checked after each merged
// trajectory, in order: the list is exhausted, the coverage of the last K ticks reached a
// target, or the database reached a size. State at a trajectory boundary can be saved
// (ExplorationState, checkpoint.hpp) and resumed bit-exactly.
#include <atomic>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "epc/compiler/explore/flight.hpp"
#include "epc/compiler/explore/plant.hpp"
#include "epc/db/builder.hpp"

namespace epc::compiler {

/// The trajectories to explore, addressed by index: make(i) must be a pure function of i.
struct TrajectorySource {
  int count = 0;
  std::function<std::unique_ptr<Trajectory>(int)> make;
  std::function<std::string(int)> describe;
  /// Optional: adjusts the flight options of item i (a given start state); a pure function
  /// of i like make.
  std::function<void(int, FlightOptions&)> adjust;
};

struct ExplorationSettings {
  FlightOptions flight;
  std::uint64_t seed = 0;  ///< mixed into every flight's stream (start offsets, noise)
  int shard_index = 0;     ///< explore items i with i % shard_count == shard_index
  int shard_count = 1;
  double target_coverage = 0.0;  ///< stop once the last `coverage_window` ticks reach it; 0 = off
  long coverage_window = 0;      ///< ticks
  int min_trajectories = 0;      ///< never stop on coverage before this many were merged
  long max_controllers = 0;      ///< stop once the tables hold this many entries; 0 = off
  int max_per_table = 0;  ///< final bound on entries per table (least visited pruned); 0 = off
};

/// Everything needed to continue an exploration at a trajectory boundary.
struct ExplorationState {
  std::uint64_t config_digest = 0;  ///< of the configs, seed and shard it belongs to
  int next = 0;                     ///< position in the shard's item list
  bool stopped = false;
  std::string stop_reason;
  long ticks = 0, misses = 0, qp_failures = 0, qp_iterations = 0, saturated_steps = 0;
  double tracking_sq_sum = 0.0;
  std::vector<double> max_abs_velocity = {0, 0, 0};
  std::deque<char> window;  ///< miss flags of the last coverage_window ticks, oldest first
  long window_misses = 0;
  /// Entries per table after each merged trajectory (saturation of the exploration).
  std::vector<std::vector<long>> saturation;
  std::vector<ControllerTableData> tables;  ///< builder content (finish()), empty at start
};

struct ExplorationProgress {
  int done = 0, total = 0;  ///< trajectories merged / in this shard
  long ticks = 0, misses = 0, controllers = 0;
  double window_coverage = 0.0;  ///< over the last coverage_window ticks (all, if 0)
  bool stopped = false;
  double merge_seconds = 0.0;  ///< wall time spent merging flights by this process (not saved)
};

/// Flies the trajectory items `items` (indices into the source) and returns one experience
/// per item, in the order given; false when cancelled (nothing of the batch is merged).
/// Exploration::step() uses local worker threads unless another flier is set (a cluster's
/// ranks, cli/mpi_build.hpp).
using BatchFlier =
    std::function<bool(const std::vector<int>& items, std::vector<FlightExperience>& out)>;

class Exploration {
 public:
  /// `base`: problem, model, vehicle, fallback (tables ignored). Allocates.
  Exploration(DatabaseData base, TrajectorySource source, std::shared_ptr<PlantFactory> plants,
              ExplorationSettings settings);

  /// Continues from a saved state instead of the start. Returns an error message (and
  /// changes nothing) when the state does not fit this database.
  std::string resume(const ExplorationState& state);

  /// Flies and merges up to `batch` further trajectories on `threads` workers (>= 1).
  /// Returns false once exploration is over (list exhausted or a stop criterion met).
  /// `cancel` (optional) is polled between flights; a cancelled batch merges nothing.
  bool step(int threads, int batch, const std::atomic<bool>* cancel = nullptr);

  /// Flies the batches of step() through `flier` instead of local threads. The merge, and so
  /// the result, is the same: experiences are merged in item order.
  void set_batch_flier(BatchFlier flier) { batch_flier_ = std::move(flier); }
  /// One flight of trajectory item `item` exactly as step() flies it (for a remote worker):
  /// a pure function of the configs, the seed and the item. Allocates.
  FlightExperience fly_item(int item, ExperienceFlier& flier,
                            const std::atomic<bool>* cancel = nullptr) const;

  ExplorationProgress progress() const;
  /// The state at the current trajectory boundary, for a checkpoint. Allocates.
  ExplorationState state() const;
  /// The final database: the merged tables, pruned to max_per_table, with Omega, cold
  /// order and the exploration statistics. Allocates.
  DatabaseData finish() const;
  /// The merged tables as they are, unpruned (what refinement grows). Allocates.
  DatabaseData explored() const;
  /// Appends the exploration statistics to `d` (`pruned`: entries the final bound removed).
  void add_statistics(DatabaseData& d, long pruned) const;

  const std::vector<int>& items() const { return items_; }
  const ExplorationSettings& settings() const { return settings_; }

 private:
  void merge(const FlightExperience& f);

  DatabaseData base_;
  TrajectorySource source_;
  std::shared_ptr<PlantFactory> plants_;
  ExplorationSettings settings_;
  std::vector<int> items_;  // trajectory indices of this shard, in order
  std::unique_ptr<DatabaseBuilder> builder_;
  std::vector<std::unique_ptr<ExperienceFlier>> fliers_;
  BatchFlier batch_flier_;
  double merge_seconds_ = 0.0;
  ExplorationState st_;  // tables unused here: the builder holds them
};

}  // namespace epc::compiler
