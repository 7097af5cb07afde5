#pragma once
// Closed-loop experiments (report chapter 2 and section 3.3.1): one or more references flown
// by several controllers in the simulator, with the tracking and safety figures the report
// compares. An experiment file (datasets/experiments/*.yaml, docs/experiments.md) names the
// vehicle, the simulator, the references and the controllers; `epc experiment` flies it and
// prints its table.
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "epc/compiler/config.hpp"
#include "epc/compiler/experiment/controllers.hpp"
#include "epc/compiler/explore/build_config.hpp"
#include "epc/compiler/trajectory.hpp"

namespace epc::compiler {

struct ControllerSpec {
  std::string id;         ///< short unique name (command line: --database ID=PATH)
  std::string name;       ///< as printed
  std::string kind;       ///< "mpc" (exact QP every tick), "epc" (database), "pd"
  ProblemConfig problem;  ///< mpc / epc
  FeedforwardSwitch feedforward;
  std::string database;     ///< epc: the artifact (relative paths resolved against the file)
  bool check_exact = true;  ///< epc: also solve the exact MPC and report the deviation
  Vec3 kp = Vec3::Zero(), kd = Vec3::Zero();  ///< pd
  PlantConfig plant;  ///< the simulator it flies (the experiment's, or its own override)
  /// Cascaded (outer_loop) controllers: an inner attitude MPC instead of the simulator's PD
  /// (`inner: {problem: ..., database: ...}`): exact QP every tick, or a database when given
  /// ("same": an epc controller's own artifact, which a cascaded build fills with both).
  bool has_inner = false;
  ProblemConfig inner_problem;
  std::string inner_database;
  /// Outer-loop mpc / epc controllers: robust tightening from the estimator's covariance
  /// (`robust:`), a learned model in c~ (`learner:`), and the database's query order
  /// (`order: markov | importance`; importance is the report's regular EPC, Alg. 1).
  RobustSpec robust;
  RobustSpec inner_robust;  ///< `inner: {robust: ...}`: the attitude MPC's bounds
  /// `inner: {max_candidates: N}`: the inner database query's cap on checks per tick (0: none).
  int inner_max_candidates = 0;
  LearnerSpec learner;
  QueryOrder order = QueryOrder::kMarkov;
};

struct ReferenceSpec {
  std::string name;
  std::shared_ptr<const Trajectory> trajectory;
  double duration = 0;  ///< flown [s]
  /// Step references: the setpoints and the step time (for rise time and overshoot).
  bool step = false;
  Vec3 from = Vec3::Zero(), to = Vec3::Zero();
  double step_at = 0;
};

struct ExperimentSpec {
  std::string file;
  std::string title;
  VehicleConfig vehicle;
  std::vector<ReferenceSpec> references;
  std::vector<ControllerSpec> controllers;
  double divergence_distance = 5.0;  ///< |p - p_ref| [m] beyond which a flight has diverged
  std::uint64_t seed = 0;            ///< estimate-noise stream
};

/// Reads an experiment file. Throws ConfigError naming the file, line and key.
ExperimentSpec load_experiment(const std::string& path);

struct FlightRecord {
  std::string controller, reference;
  long ticks = 0;
  double flown_s = 0;
  bool diverged = false;
  double diverged_at = 0;   ///< s
  Vec3 mae = Vec3::Zero();  ///< mean |p - p_ref| per axis [m]
  double max_error = 0;     ///< max |p - p_ref| [m]
  Vec3 max_abs_velocity = Vec3::Zero();
  double max_tilt = 0;            ///< rad (NaN for the double integrator)
  double saturated_fraction = 0;  ///< physics steps with a rotor at its limit
  /// Inner attitude MPC (has_inner): ticks, QP failures (exact) or hits / fallbacks (database).
  long inner_ticks = 0, inner_qp_failures = 0, inner_hits = 0, inner_fallbacks = 0;
  /// Inner loop: ticks (sampled at the outer rate) whose true attitude or rates broke the
  /// inner problem's first-step rows by more than 1e-3, the worst excess, candidates checked
  /// per tick, its robust rate margins [rad/s] and its time per tick [us].
  long inner_violation_ticks = 0;
  double inner_max_violation = 0, inner_checks = 0;
  double inner_mean_margin = 0, inner_max_margin = 0;
  std::vector<double> inner_tick_us;
  /// Step references: 10-90 % rise time [s] and overshoot [% of the step] along the step's
  /// direction; NaN when not reached.
  double rise_time = 0, overshoot = 0;
  /// Ticks whose true state broke a state constraint of the controller's problem (first
  /// predicted step's rows, absolute coordinates) by more than 1e-3, and the worst excess.
  long violation_ticks = 0;
  double max_violation = 0;
  /// Robust tightening: mean and largest velocity margin of the first predicted step [m/s].
  double mean_margin = 0, max_margin = 0;
  /// Learned model: mean |a_d| added to c~ [m/s^2]; flights learned from before this one.
  double mean_perturbation = 0;
  int warmup_flights = 0;
  ControllerStats stats;
  /// Time series (every tick): t, p, p_ref, roll, pitch, yaw (ZYX, rad; 0 without a rigid body).
  std::vector<double> t;
  std::vector<Vec3> p, p_ref;
  std::vector<double> roll, pitch, yaw;
};

/// Reads the first database of `model` in an artifact into `out`; false with a message in
/// `error`.
using DatabaseLoader = std::function<bool(const std::string& path, const std::string& model,
                                          DatabaseData& out, std::string& error)>;

/// Flies every reference with every controller (references outer, controllers inner). A
/// controller whose database cannot be loaded throws std::runtime_error naming it. Allocates.
std::vector<FlightRecord> run_experiment(const ExperimentSpec& spec, const DatabaseLoader& load);

/// The experiment's tables (tracking and safety; controller work and timing), plain text.
std::string format_experiment(const ExperimentSpec& spec, const std::vector<FlightRecord>& r);

/// The loader the command line uses: the artifact's first database of the model.
DatabaseLoader artifact_loader();

/// What `epc experiment FILE [--database ID=PATH ...] [--csv DIR]` does.
struct ExperimentOptions {
  std::string file;                    ///< the experiment file
  std::vector<std::string> databases;  ///< "ID=PATH": the artifact epc controller ID queries
  std::string csv_dir;                 ///< write each flight's time series here; empty: none
};

/// The flights of an experiment. `exit_code` is the command line's: 0 flown (and written), 1 a
/// CSV file could not be written, 2 input that cannot be used; `error` says why (the message
/// the CLI prints after "epc experiment: "), and `usage` marks a refused option value (an
/// --database that names no epc controller) rather than a file.
struct ExperimentResult {
  int exit_code = 0;
  std::string error;
  bool usage = false;
  ExperimentSpec spec;
  std::vector<FlightRecord> records;
  std::string table;  ///< format_experiment(spec, records)
};

/// Loads `options.file` (creating the CSV folder first, so that a bad one is found before the
/// flights), points the named epc controllers at their artifacts, flies every flight with
/// artifact_loader(), formats the tables and writes the CSV files
/// (`<controller>__<reference>.csv`: t, position, reference position, roll, pitch, yaw).
/// Allocates.
ExperimentResult run_experiment(const ExperimentOptions& options);

}  // namespace epc::compiler
