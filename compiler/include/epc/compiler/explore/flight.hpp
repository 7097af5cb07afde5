#pragma once
// One exploration flight (report Alg. 3, lines 3-13, for one trajectory): the outer-loop
// MPC flown along a reference through a plant, the full QP solved exactly every tick and
// its optimal command applied, every tick's active set recorded into a database of its
// own. The flight does not look at the database being explored: since a database hit
// returns the same optimal command as the QP, what is flown is the same either way, and
// flights become independent, so they run in parallel and merge in a fixed order
// (DatabaseBuilder::absorb) into exactly the database a sequential Alg. 3 would build.
#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "epc/compiler/control/fallback_database.hpp"
#include "epc/compiler/explore/plant.hpp"
#include "epc/compiler/explore/tick_parameters.hpp"
#include "epc/compiler/random_stream.hpp"
#include "epc/compiler/trajectory.hpp"
#include "epc/db/database.hpp"
#include "epc/db/query.hpp"
#include "epc/qp/dual_active_set.hpp"

namespace epc::compiler {

struct FlightOptions {
  /// Flown for the reference's duration plus this long (holding its end point) [s].
  double settle_time = 1.0;
  /// Cap on the flown time [s]; 0 = none.
  double max_duration = 0.0;
  /// Start offsets from the reference's first sample, uniform in +-offset per axis, drawn
  /// from the flight's stream: exploration sees the transients a vehicle starts with.
  double initial_position_offset = 0.0;  ///< m
  double initial_velocity_offset = 0.0;  ///< m/s
  /// A given start instead of the reference's first position at rest (a refinement flight
  /// restarted where a database missed); the offsets above are added to it.
  bool has_start = false;
  Vec3 start_position = Vec3::Zero();  ///< m
  Vec3 start_velocity = Vec3::Zero();  ///< m/s
  /// Mid-flight state errors: kicks at exponentially distributed intervals of mean
  /// kick_interval [s] (0 = none), each moving the vehicle by a uniform offset of up to
  /// +-kick_position per axis [m] and changing its velocity by up to +-kick_velocity per axis
  /// [m/s] (Plant::kick), drawn from the flight's stream.
  double kick_interval = 0.0;
  double kick_position = 0.0;
  double kick_velocity = 0.0;
  /// Which feedforward the controller forms its parameters with (TickParameters).
  FeedforwardSwitch feedforward;
};

struct FlightExperience {
  /// The flight's own database (tables as DatabaseBuilder::finish() returns them): its
  /// active sets in order of first use, with witnesses, visits and Phi.
  DatabaseData content;
  /// Per table, per entry of `content`: the tick at which the flight first used it.
  std::vector<std::vector<int>> first_tick;
  /// Ticks whose full QP was not solved, ascending.
  std::vector<int> failure_ticks;
  long ticks = 0;
  long qp_failures = 0;    ///< ticks whose full QP was not solved (the fallback flew them)
  long qp_iterations = 0;  ///< solver add/drop steps, summed
  long saturated_steps = 0;
  Vec3 max_abs_velocity = Vec3::Zero();
  double tracking_sq_sum = 0.0;  ///< sum over ticks of |p - p_ref|^2 [m^2]
};

/// Starting state of a flight: at rest at the reference's first position (or the start of
/// `options`, when it has one), plus the offsets of `options` drawn from `stream`.
/// Deterministic.
void initial_state(const Trajectory& traj, const FlightOptions& options, std::uint64_t stream,
                   Vec3& p, Vec3& v);

/// The kicks of one flight (FlightOptions::kick_interval): a pure function of the options and
/// the flight's stream. Does not allocate.
class KickSchedule {
 public:
  KickSchedule(const FlightOptions& options, std::uint64_t stream);
  /// Whether a kick falls due at time t (called once per tick, t increasing); then dp and dv
  /// receive it and the next one is scheduled.
  bool due(double t, Vec3& dp, Vec3& dv);

 private:
  double interval_, position_, velocity_;
  std::uint64_t state_;
  double next_;
};

/// Number of control ticks a flight of `traj` takes at `period`.
long flight_ticks(const Trajectory& traj, const FlightOptions& options, double period);

/// Reusable per-thread machinery for exploration flights of one problem (outer_loop or
/// full_state model). Allocates at construction and in fly().
class ExperienceFlier {
 public:
  /// `base`: problem, model, vehicle and fallback; its tables are ignored. Throws
  /// std::invalid_argument for a model other than "outer_loop" or "full_state".
  explicit ExperienceFlier(const DatabaseData& base);
  /// Throws std::invalid_argument when the plant does not fly the problem's model (state and
  /// input sizes). Once `cancel` is set (a signal) the flight stops at the next tick and
  /// returns what it flew so far: a partial experience for the caller to discard.
  FlightExperience fly(const Trajectory& traj, Plant& plant, const FlightOptions& options,
                       std::uint64_t stream, const std::atomic<bool>* cancel = nullptr);

 private:
  DatabaseData base_;
  std::unique_ptr<CondensedMpc> mpc_;
  DualActiveSetQp solver_;
  std::unique_ptr<Database> empty_db_;  // the fallback for ticks whose QP fails
};

}  // namespace epc::compiler
