#pragma once
// Vehicle and MPC problem configurations (YAML, datasets/) and the MpcProblem they
// describe. Every error is a ConfigError naming file, line and key.
#include <memory>
#include <string>
#include <vector>

#include "epc/compiler/actuators.hpp"
#include "epc/compiler/config_error.hpp"
#include "epc/control/full_state_parameters.hpp"
#include "epc/db/database_data.hpp"
#include "epc/dynamics/model.hpp"
#include "epc/dynamics/vehicle.hpp"
#include "epc/mpc/limits.hpp"
#include "epc/mpc/problem.hpp"

namespace epc::compiler {

struct VehicleConfig {
  std::string name;
  VehicleParams params;
  /// Rotors and thrust limits (the YAML `actuators` block). A file without the block gets
  /// default_actuators(params): the report's hexarotor layout with its thrust limits scaled
  /// to the vehicle's weight. A default-constructed VehicleConfig is the report's hexarotor.
  ActuatorConfig actuators = default_actuators(VehicleParams{});

  /// The rotors' total thrust at full throttle [N]: rotor count x max_thrust.
  double max_total_thrust() const {
    return static_cast<double>(actuators.rotors.size()) * actuators.max_thrust;
  }
};

/// `feedforward` with its thrust limit set to the vehicle's rotors (max_total_thrust) unless
/// the configuration gave one.
FeedforwardSwitch with_vehicle_thrust_limit(FeedforwardSwitch feedforward,
                                            const VehicleConfig& vehicle);

struct StateBound {
  int index = 0;
  double lower = 0.0;
  double upper = 0.0;
};

/// a' z <= b on the states (z = x_k, k = 1..N) or inputs (z = u_k, k = 0..N-1).
struct PolytopicRow {
  bool on_state = true;
  Vec a;
  double b = 0.0;
  std::vector<int> steps;  ///< empty = every step
};

/// The prediction steps a problem config may give [s]: the range the runtime accepts in an
/// artifact (epc/mpc/limits.hpp, which says why).
constexpr double kMinDt = kMinPredictionStep, kMaxDt = kMaxPredictionStep;
/// Gravity a vehicle config may give [m/s^2]: any planet a multirotor flies on, not 0.
constexpr double kMinGravity = 0.1, kMaxGravity = 100.0;

struct ProblemConfig {
  std::string file;   ///< where it was read from (for messages)
  std::string model;  ///< "outer_loop", "inner_loop" or "full_state"
  double dt = 0.0;    ///< prediction step [s], kMinDt..kMaxDt
  int dt_line = 0;    ///< line of `dt` in `file` (for messages)
  int horizon = 0;
  Vec state_weight;              ///< diagonal of Q_k (nx)
  Vec input_weight;              ///< diagonal of R_k (nu)
  Vec terminal_state_weight;     ///< diagonal of Q_N (nx); empty = state_weight
  Vec input_lower, input_upper;  ///< nu each; empty = no input box
  std::vector<StateBound> state_bounds;
  std::vector<PolytopicRow> polytopic;
  int fallback_horizon = 0;
  double fallback_slack_weight = 0.0;
  /// `parameter_limits: {reference, c, uref, gx, gu}`: the largest |entry| the query accepts
  /// per field (ParameterLimits, recorded in the artifact); absent keys keep the defaults.
  ParameterLimits limits;
  /// `feedforward: {input: true, state: true}` (both default on): which references the
  /// controller forms from the trajectory's derivatives (FeedforwardSwitch).
  FeedforwardSwitch feedforward;
};

/// The model named by a problem config. Throws ConfigError for an unknown name.
std::unique_ptr<DynamicsModel> make_model(const std::string& name, const VehicleParams& vehicle);
/// State names of a model, in state order ("px", ..., "vz" for the outer loop).
std::vector<std::string> state_names(const std::string& model);

/// A top-level config (datasets/configs/*.yaml): names the vehicle and the problem files,
/// relative to its own folder.
struct ProjectConfig {
  std::string file;
  std::string vehicle_file;
  std::string problem_file;
  VehicleConfig vehicle;
  ProblemConfig problem;
};

/// Reads name, mass, inertia, gravity and the optional `actuators` block:
///   actuators:
///     arms: 6               # either a flat symmetric layout (symmetric_rotor_layout) ...
///     arm_length: 0.4       # m
///     first_arm_angle: 0.5236   # rad from x_B, optional, default pi / arms
///     first_spin: 1         # +1 (ccw) or -1 (cw), optional, default +1; then alternating
///     rotors:               # ... or explicit rotors (not both)
///       - {position: [x, y, z], spin: 1}     # m, body frame; spin +1/-1 or ccw/cw
///     min_thrust: 0.4       # N per rotor, default 0
///     max_thrust: 13.0      # N per rotor
///     yaw_moment_coefficient: 0.016   # N m per N of thrust
/// The layout must pass ActuatorConfig::validate_hover for the vehicle. Throws ConfigError
/// naming file, line and key.
VehicleConfig load_vehicle_config(const std::string& path);
ProjectConfig load_project_config(const std::string& path);
ProblemConfig load_problem_config(const std::string& path);

/// The MPC problem: the model discretized (exact ZOH) about hover at the origin with the
/// config's prediction step, weights and constraints. `horizon` overrides the config's
/// horizon when positive. Throws ConfigError when the result does not validate, or when the
/// discretization cannot be trusted at that step (not finite, B = 0, or |A dt| above 1e3).
MpcProblem build_problem(const ProblemConfig& config, const VehicleParams& vehicle,
                         int horizon = 0);

/// An empty database description for a vehicle and problem: model, vehicle, the MPC
/// problem (build_problem, `horizon` as there) and the fallback of the problem config;
/// tables are left for DatabaseBuilder. Throws ConfigError like build_problem. Allocates.
DatabaseData database_data(const VehicleConfig& vehicle, const ProblemConfig& problem,
                           int horizon = 0);

}  // namespace epc::compiler
