#pragma once
// The controllers an experiment flies (report sections 2.5-2.6, 3.3.1), behind one interface:
//   - MpcController: the plain linear MPC, its QP solved exactly every tick (the reference
//     that EPC must equal);
//   - EpcController: a compiled database queried as onboard (Markov order), optionally
//     checked against the exact MPC on every tick;
//   - PdController: the cascaded PD baseline, position PD on the outer loop over the
//     simulator's attitude PD.
// Each is the runtime's onboard controller (epc/flight/*_controller.hpp) on the sampled
// Trajectory, so that what the experiments fly is what flies onboard; this layer adds what a
// simulation records: statistics of what each tick did (solves, hits, fallbacks, compute
// time per tick), the plan for plants that fly whole plans, and the exact check of EPC.
#include <memory>
#include <string>
#include <vector>

#include "epc/compiler/experiment/tick_adjustments.hpp"
#include "epc/compiler/explore/tick_parameters.hpp"
#include "epc/compiler/trajectory.hpp"
#include "epc/db/database.hpp"
#include "epc/db/query.hpp"
#include "epc/flight/epc_controller.hpp"
#include "epc/flight/mpc_controller.hpp"
#include "epc/flight/pd_controller.hpp"

namespace epc::compiler {

struct ControllerStats {
  long ticks = 0;
  long qp_solves = 0;
  long qp_failures = 0;  ///< exact QP not solved (the soft fallback flew the tick)
  long hits = 0;         ///< database answered
  long fallbacks = 0;    ///< database missed (fallback or last resort)
  /// EpcController with the exact check: the largest |u_db - u_qp| (inf-norm) on hits.
  double max_deviation = 0.0;
  long compared = 0;            ///< hits compared with the exact MPC
  long candidates = 0;          ///< EpcController: stored controllers checked, all ticks
  std::vector<double> tick_us;  ///< wall time of each command() [us]
};

class TrackingController {
 public:
  TrackingController();
  virtual ~TrackingController();
  TrackingController(const TrackingController&) = delete;
  TrackingController& operator=(const TrackingController&) = delete;
  /// The model of the plant it flies: "outer_loop" (acceleration commands to the cascaded
  /// rigid body) or "full_state" (wrench commands).
  virtual const std::string& model() const = 0;
  /// Input size nu and plan step (for a plan consumer such as an inner MPC).
  virtual int input_size() const = 0;
  virtual double plan_dt() const = 0;
  /// Writes the plan (its first nu entries are the command) into `plan` (sized by the
  /// controller, at most N nu) and returns how many entries are valid. x: the estimate.
  virtual int command(const Vec& x, const Trajectory& traj, double t, Vec& plan) = 0;
  /// Cascaded controllers: the attitude loop gets the reference's feedforward.
  virtual bool attitude_feedforward() const { return false; }
  /// Robust tightening and learned models (TickAdjustments), applied by the QP controllers to
  /// the parameters of every tick after they are formed; the PD ignores them.
  void set_adjustments(std::unique_ptr<TickAdjustments> adjustments);
  TickAdjustments* adjustments() { return adjust_.get(); }

  ControllerStats stats;

 protected:
  /// The runtime controller this one flies, for the adjustments (null: none applied).
  virtual flight::Controller* onboard() { return nullptr; }

 private:
  class Hook;
  std::unique_ptr<TickAdjustments> adjust_;
  std::unique_ptr<Hook> hook_;  // adjust_ as the runtime controller's ParameterAdjustment
};

/// The exact linear MPC of `data` (problem, model, vehicle, fallback; tables ignored).
/// Throws std::invalid_argument for a model other than outer_loop / full_state.
class MpcController final : public TrackingController {
 public:
  MpcController(DatabaseData data, const FeedforwardSwitch& feedforward);
  const std::string& model() const override { return mpc_.data().model; }
  int input_size() const override { return mpc_.input_size(); }
  double plan_dt() const override { return mpc_.plan_dt(); }
  int command(const Vec& x, const Trajectory& traj, double t, Vec& plan) override;
  /// The same tick with c~, gx and gu taken from `adjusted` (the parameters another
  /// controller flew, adjustments included) after forming: the exact MPC of exactly that QP.
  int command_as(const Vec& x, const Trajectory& traj, double t, Vec& plan,
                 const MpcParameters& adjusted);
  bool attitude_feedforward() const override { return feedforward_.state; }
  /// The parameters of the last command().
  const MpcParameters& parameters() const { return mpc_.parameters(); }
  /// Forms the next tick's parameters about this operating thrust (full-state model), so that
  /// a comparison flies the same parameters as the controller it checks.
  void set_operating_thrust(double vertical_thrust) {
    mpc_.former().set_operating_thrust(vertical_thrust);
  }

 protected:
  flight::Controller* onboard() override { return &mpc_; }

 private:
  FeedforwardSwitch feedforward_;
  flight::MpcController mpc_;
  Vec u_;

  int solve_formed(Vec& plan);
};

/// A database queried as onboard. With `check_exact`, every tick also solves the exact MPC
/// (outside the timed section) and records the deviation on hits.
class EpcController final : public TrackingController {
 public:
  EpcController(std::shared_ptr<const Database> db, const FeedforwardSwitch& feedforward,
                bool check_exact, bool want_plan);
  const std::string& model() const override { return db_->data().model; }
  int input_size() const override { return db_->data().problem.nu; }
  double plan_dt() const override { return db_->data().problem.dt; }
  int command(const Vec& x, const Trajectory& traj, double t, Vec& plan) override;
  bool attitude_feedforward() const override { return feedforward_.state; }
  /// Query order (Markov by default; kImportanceScan: the report's regular EPC).
  void set_order(QueryOrder order) { epc_.set_order(order); }

 protected:
  flight::Controller* onboard() override { return &epc_; }

 private:
  std::shared_ptr<const Database> db_;
  FeedforwardSwitch feedforward_;
  flight::EpcController epc_;
  bool plant_plan_ = false;  // the plant flies whole plans
  Vec u_, plan_exact_;
  std::unique_ptr<MpcController> exact_;
};

/// Cascaded PD: a = kp .* (p_ref - p) + kd .* (v_ref - v) (+ a_ref with input feedforward),
/// per axis, over the simulator's attitude PD (outer_loop plant).
class PdController final : public TrackingController {
 public:
  PdController(const Vec3& kp, const Vec3& kd, const FeedforwardSwitch& feedforward);
  const std::string& model() const override { return model_; }
  int input_size() const override { return 3; }
  double plan_dt() const override { return 0.0; }
  int command(const Vec& x, const Trajectory& traj, double t, Vec& plan) override;
  bool attitude_feedforward() const override { return feedforward_.state; }

 private:
  std::string model_ = "outer_loop";
  FeedforwardSwitch feedforward_;
  flight::PdController pd_;
};

}  // namespace epc::compiler
