#pragma once
// The observer / learner wrapper of report chapter 5 (fig. 5.1), beside the controller
// wrapper: a disturbance observer or model learner (the Luenberger observer of section 4.1.3,
// LWPR or ISSGPR of chapter 4) whose estimate of the acceleration perturbation a_d enters the
// affine term of the next query,
//   x(k+1) = A x(k) + B (u(k) + a_d)   =>   c~ += B a_d,
// because a_d held over a prediction step acts exactly like an input offset (zero-order hold).
// The learner observes what the nominal model missed over a window of ticks and its prediction
// is low-pass filtered (AccelerationPerturbation, section 4.2.1). Set on a controller with
// Controller::set_adjustment(); the database and its Markov order serve the learned model
// unchanged, since c~ is a run-time parameter of every stored controller.
//
// Header-only: a vehicle that uses it links epc::learn (the learners) besides epc::flight.
#include <stdexcept>

#include "epc/flight/controller.hpp"
#include "epc/learn/acceleration_perturbation.hpp"
#include "epc/learn/learner.hpp"
#include "epc/mpc/problem.hpp"

namespace epc::flight {

class ObserverWrapper final : public ParameterAdjustment {
 public:
  /// `learner` maps z = [p; v; u] (9) to a_d (3) and must outlive this wrapper; `problem` is an
  /// outer-loop problem (6 states, 3 inputs: its B maps a_d into c~); window M >= 1 ticks of
  /// the control period [s] > 0; filter bandwidth [Hz] >= 0 (0: none). Throws
  /// std::invalid_argument otherwise. Allocates.
  ObserverWrapper(ModelLearner& learner, const MpcProblem& problem, int window, double period,
                  double bandwidth_hz)
      : B_(checked_b(problem)),
        perturbation_(learner, window, period, bandwidth_hz),
        u_previous_(Vec::Zero(3)) {}

  /// Learns from the window ending at this tick and adds B a_d to theta.c.
  void apply(const Vec& x, MpcParameters& theta) noexcept override {
    const Vec& a = perturbation_.step(x.head<6>(), u_previous_);
    theta.c.noalias() += B_ * a;
  }
  void applied(ConstVecRef u) noexcept override { u_previous_ = u.head<3>(); }

  /// The perturbation added by the last apply() (3).
  const Vec& estimate() const { return perturbation_.estimate(); }
  /// A new flight: the window and the filter restart; the learner keeps its model.
  void restart() {
    perturbation_.restart();
    u_previous_.setZero();
  }
  ModelLearner& learner() { return perturbation_.learner(); }

 private:
  static const Mat& checked_b(const MpcProblem& p) {
    if (p.nx != 6 || p.nu != 3)
      throw std::invalid_argument(
          "observer wrapper: needs an outer-loop problem (6 states, 3 inputs)");
    return p.B;
  }

  Mat B_;
  AccelerationPerturbation perturbation_;
  Vec u_previous_;
};

}  // namespace epc::flight
