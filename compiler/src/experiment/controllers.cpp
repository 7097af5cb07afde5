#include "epc/compiler/experiment/controllers.hpp"

#include <chrono>

namespace epc::compiler {
namespace {

using Clock = std::chrono::steady_clock;

double micros(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::micro>(b - a).count();
}

}  // namespace

// The experiment's TickAdjustments as the runtime controller's adjustment.
class TrackingController::Hook final : public flight::ParameterAdjustment {
 public:
  explicit Hook(TickAdjustments& a) : a_(&a) {}
  void apply(const Vec& x, MpcParameters& theta) noexcept override { a_->apply(x, theta); }
  void applied(ConstVecRef u) noexcept override { a_->applied(u); }

 private:
  TickAdjustments* a_;
};

TrackingController::TrackingController() = default;
TrackingController::~TrackingController() = default;

void TrackingController::set_adjustments(std::unique_ptr<TickAdjustments> adjustments) {
  flight::Controller* c = onboard();
  if (c) c->set_adjustment(nullptr);
  hook_.reset();
  adjust_ = std::move(adjustments);
  if (adjust_ && c) {
    hook_ = std::make_unique<Hook>(*adjust_);
    c->set_adjustment(hook_.get());
  }
}

MpcController::MpcController(DatabaseData data, const FeedforwardSwitch& feedforward)
    : feedforward_(feedforward), mpc_(std::move(data), feedforward) {
  u_.resize(mpc_.input_size());
  stats.tick_us.reserve(1 << 14);
}

int MpcController::command(const Vec& x, const Trajectory& traj, double t, Vec& plan) {
  const auto t0 = Clock::now();
  const flight::ControllerTick tick = mpc_.command(x, TrajectoryReference(traj), t, u_);
  ++stats.qp_solves;
  if (tick.outcome != flight::TickOutcome::kOptimal) ++stats.qp_failures;
  const int size = solve_formed(plan);
  stats.tick_us.push_back(micros(t0, Clock::now()));
  ++stats.ticks;
  return size;
}

int MpcController::command_as(const Vec& x, const Trajectory& traj, double t, Vec& plan,
                              const MpcParameters& adjusted) {
  const auto t0 = Clock::now();
  mpc_.form(x, TrajectoryReference(traj), t);
  MpcParameters& theta = mpc_.parameters();
  theta.r = adjusted.r;  // the full-state residual's offsets (FullStateParameters)
  theta.c = adjusted.c;
  theta.gx = adjusted.gx;
  theta.gu = adjusted.gu;
  const flight::ControllerTick tick = mpc_.solve_formed(u_);
  ++stats.qp_solves;
  if (tick.outcome != flight::TickOutcome::kOptimal) ++stats.qp_failures;
  const int size = solve_formed(plan);
  stats.tick_us.push_back(micros(t0, Clock::now()));
  ++stats.ticks;
  return size;
}

// The runtime controller's tick as a plan: the whole solution when the QP was solved (its
// first input the command), the command alone otherwise.
int MpcController::solve_formed(Vec& plan) {
  const int nu = mpc_.input_size();
  const Vec* solved = mpc_.last_plan();
  const Index n = static_cast<Index>(mpc_.data().problem.N) * nu;
  if (plan.size() != n) plan.resize(n);
  if (solved) plan = *solved;
  plan.head(nu) = u_;
  return solved ? static_cast<int>(n) : nu;
}

EpcController::EpcController(std::shared_ptr<const Database> db,
                             const FeedforwardSwitch& feedforward, bool check_exact, bool want_plan)
    : db_(std::move(db)), feedforward_(feedforward), epc_(*db_, feedforward) {
  u_.resize(db_->data().problem.nu);
  plant_plan_ = want_plan;
  epc_.set_want_plan(want_plan);
  if (check_exact) exact_ = std::make_unique<MpcController>(db_->data(), feedforward);
  stats.tick_us.reserve(1 << 14);
}

int EpcController::command(const Vec& x, const Trajectory& traj, double t, Vec& plan) {
  const MpcProblem& p = db_->data().problem;
  const double thrust_op = epc_.former().operating_thrust();
  const auto t0 = Clock::now();
  const flight::ControllerTick tick = epc_.command(x, TrajectoryReference(traj), t, u_);
  const auto t1 = Clock::now();
  stats.tick_us.push_back(micros(t0, t1));
  ++stats.ticks;
  stats.candidates += tick.candidates;
  const bool hit = epc_.last_query().status == QueryStatus::kDatabase;
  if (hit)
    ++stats.hits;
  else
    ++stats.fallbacks;
  if (exact_ && hit) {
    const long failures = exact_->stats.qp_failures;
    exact_->set_operating_thrust(thrust_op);
    exact_->command_as(x, traj, t, plan_exact_, epc_.parameters());
    if (exact_->stats.qp_failures == failures) {
      stats.max_deviation =
          std::max(stats.max_deviation, (plan_exact_.head(p.nu) - u_).cwiseAbs().maxCoeff());
      ++stats.compared;
    }
  }
  const int n = static_cast<int>(p.N) * p.nu;
  if (plan.size() != n) plan.resize(n);
  if (plant_plan_ && hit) {
    plan = epc_.workspace().plan();
    plan.head(p.nu) = u_;
    return n;
  }
  plan.head(p.nu) = u_;
  return p.nu;
}

PdController::PdController(const Vec3& kp, const Vec3& kd, const FeedforwardSwitch& feedforward)
    : feedforward_(feedforward), pd_(kp, kd, feedforward) {
  stats.tick_us.reserve(1 << 14);
}

int PdController::command(const Vec& x, const Trajectory& traj, double t, Vec& plan) {
  const auto t0 = Clock::now();
  if (plan.size() < 3) plan.resize(3);
  pd_.command(x, TrajectoryReference(traj), t, plan.head<3>());
  stats.tick_us.push_back(micros(t0, Clock::now()));
  ++stats.ticks;
  return 3;
}

}  // namespace epc::compiler
