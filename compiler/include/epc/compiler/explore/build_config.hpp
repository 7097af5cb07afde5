#pragma once
// The configuration of a database build (datasets/configs/*.yaml): the vehicle, the MPC
// problem, the exploration (simulator, flights, stop criteria, trajectory families) and the
// held-out evaluation set, each in its own file named by the top-level config. Every error
// is a ConfigError naming the file, the line and the key; nothing is built from a config
// that does not load completely.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "epc/compiler/config.hpp"
#include "epc/compiler/explore/exploration.hpp"
#include "epc/compiler/explore/plant.hpp"
#include "epc/compiler/explore/refinement.hpp"
#include "epc/compiler/sim/simulator.hpp"
#include "epc/compiler/trajectory_family.hpp"

namespace epc::compiler {

struct PlantConfig {
  std::string kind = "rigid_body";  ///< "rigid_body" or "double_integrator"
  SimulatorOptions simulator;       ///< rates (the outer rate is the control rate), noise
};

struct EvaluationConfig {
  std::string file;
  std::vector<TrajectoryFamily> trajectories;
  FlightOptions flight;
  std::uint64_t seed = 0;
};

struct BuildConfig {
  std::string file;
  ProjectConfig project;  ///< vehicle and problem
  std::string exploration_file;
  PlantConfig plant;
  ExplorationSettings settings;  ///< seed and shard are set by the command line
  std::vector<TrajectoryFamily> trajectories;
  double checkpoint_interval_s = 30.0;
  /// The exploration's `max_bytes`: budget of the outer database alone as an artifact, met
  /// by pruning the least visited entries (table_budget.hpp); 0 = none.
  std::uint64_t max_bytes = 0;
  /// The exploration's `refinement:` block (refinement.hpp); its validation file is digested.
  bool has_refinement = false;
  RefinementSettings refinement;
  bool has_evaluation = false;
  EvaluationConfig evaluation;
  /// Cascaded builds: `inner_problem` (top level) names the inner-loop problem; the
  /// exploration's `inner: {flights, max_controllers_per_table}` sizes its exploration.
  bool has_inner = false;
  std::string inner_problem_file;
  ProblemConfig inner_problem;
  int inner_flights = 0;        ///< 0 = every exploration trajectory
  int inner_max_per_table = 0;  ///< 0 = no bound
  /// FNV-1a-64 of the bytes of every file the build reads (configs, CSV trajectories): a
  /// checkpoint resumes only the build it was written for.
  std::uint64_t digest = 0;
};

BuildConfig load_build_config(const std::string& path);

/// `epc build --add-references`: the user's logs (each a CSV file, or a folder whose `*.csv`
/// are taken sorted by name) appended to `config` as one last csv family, each file read
/// once now (a bad one is a ConfigError naming it) and digested into `config.digest`.
/// Returns the number of logs added; none for an empty `paths`.
int add_reference_logs(BuildConfig& config, const std::vector<std::string>& paths);

/// What a set of families holds, for a summary: "lemniscate x6, circle x6, csv x34", a
/// recorded-style family marked "(logs)".
std::string describe_families(const std::vector<TrajectoryFamily>& families);

/// What an evaluation set shares with what was explored: families of the same kind and seed
/// (their members are the same references) and CSV files in both, each named; empty when
/// the sets are disjoint in that sense.
std::vector<std::string> shared_references(const std::vector<TrajectoryFamily>& explored,
                                           const std::vector<TrajectoryFamily>& evaluated);

/// FNV-1a-64 of a file's bytes (as the config digest takes them).
std::uint64_t file_digest(const std::string& path);

/// An evaluation-set file: `seed`, `flight` (defaults: `flight` here) and `trajectories`.
EvaluationConfig load_evaluation_config(const std::string& path, const FlightOptions& flight);

/// The families' members as one list, interleaved round robin (member 0 of every family,
/// then member 1, ...), so that any prefix mixes all families.
TrajectorySource interleave(const std::vector<TrajectoryFamily>& families);

/// Records the plant in a database's statistics ("simulator.*"), so that a later report
/// replays through the plant the database was explored with.
void record_plant(const PlantConfig& plant, DatabaseData& data);
/// The plant recorded by record_plant(); the simulator's defaults for what is missing.
PlantConfig recorded_plant(const DatabaseData& data);

/// Records the controller's feedforward switch ("controller.feedforward_*"), so that a later
/// report forms its parameters as the build did.
void record_feedforward(const FeedforwardSwitch& feedforward, DatabaseData& data);
/// The switch recorded by record_feedforward(); both on and no thrust limit when missing, and
/// along the reference when along_plan is (artifacts from before it was recorded).
FeedforwardSwitch recorded_feedforward(const DatabaseData& data);

/// The plants a build config flies.
std::shared_ptr<PlantFactory> make_plants(const BuildConfig& config);
/// The plants for `model`: "outer_loop" (the plant kind's; with `attitude`, the rigid body
/// flying those attitude controllers) or "full_state" (rigid body, wrench commands;
/// plant.kind must be rigid_body, else std::invalid_argument).
std::shared_ptr<PlantFactory> make_plants(const PlantConfig& plant, const VehicleConfig& vehicle,
                                          const std::string& model = "outer_loop",
                                          AttitudeFactory attitude = {});

}  // namespace epc::compiler
