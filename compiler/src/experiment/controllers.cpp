#include "epc/compiler/experiment/controllers.hpp"

#include <chrono>
#include <stdexcept>

#include "epc/compiler/explore/flight.hpp"

namespace epc::compiler {
namespace {

using Clock = std::chrono::steady_clock;

double micros(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::micro>(b - a).count();
}

}  // namespace

MpcController::MpcController(DatabaseData data, const FeedforwardSwitch& feedforward)
    : data_(std::move(data)), feedforward_(feedforward), former_(data_, feedforward) {
  data_.tables.clear();
  mpc_ = std::make_unique<CondensedMpc>(data_.problem);
  solver_ = std::make_unique<DualActiveSetQp>(mpc_->n(), mpc_->m());
  if (!solver_->setup(mpc_->H(), mpc_->Gamma()))
    throw std::invalid_argument("MPC: the condensed QP of the problem is not convex");
  empty_ = fallback_database(data_, "MPC");
  fallback_ = std::make_unique<QueryWorkspace>(*empty_);
  theta_ = MpcParameters::nominal(data_.problem);
  h_.resize(mpc_->n());
  gamma_.resize(mpc_->m());
  u_.resize(data_.problem.nu);
  stats.tick_us.reserve(1 << 14);
}

int MpcController::command(const Vec& x, const Trajectory& traj, double t, Vec& plan) {
  const auto t0 = Clock::now();
  former_.form(x, traj, t, theta_);
  if (adjust_) adjust_->apply(x, theta_);
  const int size = solve_formed(plan);
  if (adjust_) adjust_->applied(plan.head(data_.problem.nu));
  stats.tick_us.push_back(micros(t0, Clock::now()));
  ++stats.ticks;
  return size;
}

int MpcController::command_as(const Vec& x, const Trajectory& traj, double t, Vec& plan,
                              const MpcParameters& adjusted) {
  const auto t0 = Clock::now();
  former_.form(x, traj, t, theta_);
  theta_.r = adjusted.r;  // the full-state residual's offsets (FullStateParameters)
  theta_.c = adjusted.c;
  theta_.gx = adjusted.gx;
  theta_.gu = adjusted.gu;
  const int size = solve_formed(plan);
  stats.tick_us.push_back(micros(t0, Clock::now()));
  ++stats.ticks;
  return size;
}

int MpcController::solve_formed(Vec& plan) {
  mpc_->linear_term(theta_, h_);
  mpc_->bounds(theta_, gamma_);
  const QpStatus st =
      solver_->solve(h_, gamma_, IndexSpan{warm_.data(), static_cast<int>(warm_.size())});
  ++stats.qp_solves;
  int size = data_.problem.nu;
  if (plan.size() != mpc_->n()) plan.resize(mpc_->n());
  if (st == QpStatus::kOptimal) {
    plan = solver_->solution();
    former_.set_plan(plan);
    const IndexSpan a = solver_->active_set();
    warm_.assign(a.begin(), a.end());
    size = mpc_->n();
  } else {
    ++stats.qp_failures;
    warm_.clear();
    former_.clear_plan();
    fallback_->query(theta_, QueryOptions{}, u_);
    plan.head(data_.problem.nu) = u_;
  }
  former_.to_command(plan.head(data_.problem.nu));
  return size;
}

EpcController::EpcController(std::shared_ptr<const Database> db,
                             const FeedforwardSwitch& feedforward, bool check_exact, bool want_plan)
    : db_(std::move(db)), feedforward_(feedforward), ws_(*db_), former_(db_->data(), feedforward) {
  theta_ = MpcParameters::nominal(db_->data().problem);
  u_.resize(db_->data().problem.nu);
  plant_plan_ = want_plan;
  query_.want_plan = want_plan || former_.wants_plan();
  if (check_exact) exact_ = std::make_unique<MpcController>(db_->data(), feedforward);
  stats.tick_us.reserve(1 << 14);
}

int EpcController::command(const Vec& x, const Trajectory& traj, double t, Vec& plan) {
  const MpcProblem& p = db_->data().problem;
  const double thrust_op = former_.operating_thrust();
  const auto t0 = Clock::now();
  former_.form(x, traj, t, theta_);
  if (adjust_) adjust_->apply(x, theta_);
  const QueryResult r = ws_.query(theta_, query_, u_);
  former_.set_plan(r, ws_);
  former_.to_command(u_);
  if (adjust_) adjust_->applied(u_);
  const auto t1 = Clock::now();
  stats.tick_us.push_back(micros(t0, t1));
  ++stats.ticks;
  stats.candidates += r.candidates_checked;
  const bool hit = r.status == QueryStatus::kDatabase;
  if (hit)
    ++stats.hits;
  else
    ++stats.fallbacks;
  if (exact_ && hit) {
    const long failures = exact_->stats.qp_failures;
    exact_->set_operating_thrust(thrust_op);
    exact_->command_as(x, traj, t, plan_exact_, theta_);
    if (exact_->stats.qp_failures == failures) {
      stats.max_deviation =
          std::max(stats.max_deviation, (plan_exact_.head(p.nu) - u_).cwiseAbs().maxCoeff());
      ++stats.compared;
    }
  }
  const int n = static_cast<int>(p.N) * p.nu;
  if (plan.size() != n) plan.resize(n);
  if (plant_plan_ && hit) {
    plan = ws_.plan();
    plan.head(p.nu) = u_;
    return n;
  }
  plan.head(p.nu) = u_;
  return p.nu;
}

PdController::PdController(const Vec3& kp, const Vec3& kd, const FeedforwardSwitch& feedforward)
    : kp_(kp), kd_(kd), feedforward_(feedforward) {
  if (!(kp.array() > 0).all() || !(kd.array() >= 0).all() || !kp.allFinite() || !kd.allFinite())
    throw std::invalid_argument("PD: expected positive finite kp and non-negative finite kd");
  stats.tick_us.reserve(1 << 14);
}

int PdController::command(const Vec& x, const Trajectory& traj, double t, Vec& plan) {
  const auto t0 = Clock::now();
  const ReferenceSample r = traj.sample(t);
  Vec3 a = kp_.cwiseProduct(r.p - x.head<3>()) + kd_.cwiseProduct(r.v - x.segment<3>(3));
  if (feedforward_.input) a += r.a;
  if (plan.size() < 3) plan.resize(3);
  plan.head<3>() = a;
  stats.tick_us.push_back(micros(t0, Clock::now()));
  ++stats.ticks;
  return 3;
}

}  // namespace epc::compiler
