// Dynamics models, rotation kinematics, discretization and integration.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <limits>
#include <memory>
#include <random>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Geometry>

#include "epc/dynamics/discretize.hpp"
#include "epc/dynamics/full_state.hpp"
#include "epc/dynamics/inner_loop.hpp"
#include "epc/dynamics/integrate.hpp"
#include "epc/dynamics/model.hpp"
#include "epc/dynamics/outer_loop.hpp"
#include "epc/dynamics/rotation.hpp"
#include "epc/dynamics/vehicle.hpp"
#include "support/alloc_counter.hpp"

namespace epc {
namespace {

// Random attitudes stay clear of the Euler singularity at |theta| = pi/2.
constexpr double kMaxPitch = 1.3;

double uniform(std::mt19937& rng, double lo, double hi) {
  return std::uniform_real_distribution<double>(lo, hi)(rng);
}

Vec3 uniform3(std::mt19937& rng, double lo, double hi) {
  return Vec3(uniform(rng, lo, hi), uniform(rng, lo, hi), uniform(rng, lo, hi));
}

// Max-abs difference relative to the reference's magnitude, floored at 1 so that small entries
// are compared absolutely.
double relative_error(const Mat& value, const Mat& reference) {
  const double scale = std::max(1.0, reference.cwiseAbs().maxCoeff());
  return (value - reference).cwiseAbs().maxCoeff() / scale;
}

// A random physically plausible inertia with non-aligned principal axes, so that every term of
// the gyroscopic Jacobian is exercised.
Mat3 random_inertia(std::mt19937& rng) {
  const double i1 = uniform(rng, 0.05, 0.1), i2 = uniform(rng, 0.05, 0.1);
  const double i3 = uniform(rng, 0.6, 0.95) * (i1 + i2);
  const Eigen::Quaterniond q(Eigen::Vector4d(uniform(rng, -1, 1), uniform(rng, -1, 1),
                                             uniform(rng, -1, 1), uniform(rng, -1, 1))
                                 .normalized());
  const Mat3 Q = q.toRotationMatrix();
  return Q * Vec3(i1, i2, i3).asDiagonal() * Q.transpose();
}

// Random state and input for `model`: positions +-10 m, velocities +-5 m/s, roll and yaw over
// +-pi, pitch within +-kMaxPitch, rates +-3 rad/s, thrust in [0, 2 m g], torques +-1 N m,
// outer-loop accelerations +-10 m/s^2.
void random_point(const DynamicsModel& model, const VehicleParams& p, std::mt19937& rng, Vec& x,
                  Vec& u) {
  x.resize(model.nx());
  u.resize(model.nu());
  auto attitude = [&](Eigen::Ref<Vec> a) {
    a << uniform(rng, -kPi, kPi), uniform(rng, -kMaxPitch, kMaxPitch), uniform(rng, -kPi, kPi),
        uniform3(rng, -3.0, 3.0);
  };
  if (model.nx() == OuterLoopModel::kNx && model.nu() == OuterLoopModel::kNu && model.is_linear()) {
    x << uniform3(rng, -10, 10), uniform3(rng, -5, 5);
    u = uniform3(rng, -10, 10);
  } else if (model.nx() == InnerLoopModel::kNx) {
    attitude(x);
    u = uniform3(rng, -1, 1);
  } else {
    x.head<3>() = uniform3(rng, -10, 10);
    x.segment<3>(3) = uniform3(rng, -5, 5);
    attitude(x.tail<6>());
    u << uniform(rng, 0.0, 2.0 * p.hover_thrust()), uniform3(rng, -1, 1);
  }
}

// Central finite differences of f, step scaled with the magnitude of each coordinate; the step
// eps^(1/3) balances truncation (O(h^2)) and rounding (O(eps/h)) error.
void fd_jacobians(const DynamicsModel& model, const Vec& x, const Vec& u, Mat& A, Mat& B) {
  const double h0 = std::cbrt(std::numeric_limits<double>::epsilon());
  const int nx = model.nx(), nu = model.nu();
  A.resize(nx, nx);
  B.resize(nx, nu);
  Vec fp(nx), fm(nx);
  for (int j = 0; j < nx; ++j) {
    const double h = h0 * std::max(1.0, std::abs(x(j)));
    Vec xp = x, xm = x;
    xp(j) += h;
    xm(j) -= h;
    model.f(xp, u, fp);
    model.f(xm, u, fm);
    A.col(j) = (fp - fm) / (xp(j) - xm(j));
  }
  for (int j = 0; j < nu; ++j) {
    const double h = h0 * std::max(1.0, std::abs(u(j)));
    Vec up = u, um = u;
    up(j) += h;
    um(j) -= h;
    model.f(x, up, fp);
    model.f(x, um, fm);
    B.col(j) = (fp - fm) / (up(j) - um(j));
  }
}

std::string scientific(double v) {
  std::ostringstream os;
  os << std::scientific << std::setprecision(2) << v;
  return os.str();
}

struct ModelSet {
  VehicleParams params;
  std::vector<std::unique_ptr<DynamicsModel>> models;
};

ModelSet make_models(const VehicleParams& p) {
  ModelSet s;
  s.params = p;
  s.models.push_back(std::make_unique<OuterLoopModel>());
  s.models.push_back(std::make_unique<InnerLoopModel>(p));
  s.models.push_back(std::make_unique<FullStateModel>(p));
  return s;
}

// The continuous affine system xbar' = Ac xbar + Bc u + d, integrated independently of the
// matrix exponential to check discretize().
class AffineOde final : public DynamicsModel {
 public:
  AffineOde(Mat Ac, Mat Bc, Vec d) : Ac_(std::move(Ac)), Bc_(std::move(Bc)), d_(std::move(d)) {}
  int nx() const override { return static_cast<int>(Ac_.rows()); }
  int nu() const override { return static_cast<int>(Bc_.cols()); }
  const char* name() const override { return "affine"; }
  bool is_linear() const override { return true; }
  void f(ConstVecRef x, ConstVecRef u, VecRef xdot) const override {
    xdot.noalias() = Ac_ * x;
    xdot.noalias() += Bc_ * u;
    xdot += d_;
  }
  void jacobians(ConstVecRef, ConstVecRef, MatRef A, MatRef B) const override {
    A = Ac_;
    B = Bc_;
  }
  Vec hover_input() const override { return Vec::Zero(nu()); }

 private:
  Mat Ac_, Bc_;
  Vec d_;
};

AffineOde linearization(const DynamicsModel& model, const Vec& x_nom, const Vec& u_nom) {
  Mat Ac(model.nx(), model.nx()), Bc(model.nx(), model.nu());
  Vec f0(model.nx());
  model.jacobians(x_nom, u_nom, Ac, Bc);
  model.f(x_nom, u_nom, f0);
  Vec d = f0 - Bc * u_nom;
  return AffineOde(Ac, Bc, d);
}

// [A B c] of the affine ODE over dt by superposition of RK4 solutions: c from xbar0 = 0, u = 0;
// column j of A (B) from a unit initial state (input) minus c.
void rk4_affine_flow(const AffineOde& ode, double dt, int substeps, Mat& A, Mat& B, Vec& c) {
  const int nx = ode.nx(), nu = ode.nu();
  const Vec zx = Vec::Zero(nx), zu = Vec::Zero(nu);
  c = rk4_step(ode, zx, zu, dt, substeps);
  A.resize(nx, nx);
  B.resize(nx, nu);
  for (int j = 0; j < nx; ++j) A.col(j) = rk4_step(ode, Vec::Unit(nx, j), zu, dt, substeps) - c;
  for (int j = 0; j < nu; ++j) B.col(j) = rk4_step(ode, zx, Vec::Unit(nu, j), dt, substeps) - c;
}

// ---------------------------------------------------------------------------------------------
// Vehicle parameters

TEST(DynamicsVehicle, DefaultsAreValid) {
  const VehicleParams p;
  EXPECT_EQ(p.validate(), "");
  EXPECT_DOUBLE_EQ(p.mass, 3.86);
  EXPECT_DOUBLE_EQ(p.gravity, 9.81);
  EXPECT_DOUBLE_EQ(p.hover_thrust(), 3.86 * 9.81);
  // A rigid body's principal moments satisfy the triangle inequality.
  const Vec3 d = p.inertia.diagonal();
  EXPECT_LE(d(2), d(0) + d(1));
}

TEST(DynamicsVehicle, ValidateRejectsBadParameters) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  auto rejected = [](const VehicleParams& p, const char* field) {
    const std::string msg = p.validate();
    EXPECT_FALSE(msg.empty());
    EXPECT_NE(msg.find(field), std::string::npos) << msg;
  };
  for (double m : {0.0, -1.0, nan, inf}) {
    VehicleParams p;
    p.mass = m;
    rejected(p, "mass");
  }
  for (double g : {0.0, -9.81, nan, inf}) {
    VehicleParams p;
    p.gravity = g;
    rejected(p, "gravity");
  }
  {
    VehicleParams p;
    p.inertia(1, 1) = nan;
    rejected(p, "inertia");
  }
  {
    VehicleParams p;
    p.inertia(0, 2) = inf;
    rejected(p, "inertia");
  }
  {
    VehicleParams p;  // not symmetric
    p.inertia(0, 1) = 0.01;
    rejected(p, "inertia");
  }
  {
    VehicleParams p;  // symmetric, indefinite
    p.inertia(0, 1) = p.inertia(1, 0) = 0.1;
    rejected(p, "inertia");
  }
  {
    VehicleParams p;  // singular
    p.inertia(2, 2) = 0.0;
    rejected(p, "inertia");
  }
  {
    VehicleParams p;
    p.inertia.setZero();
    rejected(p, "inertia");
  }
  {
    VehicleParams p;
    p.inertia = -p.inertia;
    rejected(p, "inertia");
  }
  {
    VehicleParams p;  // non-diagonal SPD is fine
    std::mt19937 rng(7);
    p.inertia = random_inertia(rng);
    p.inertia = 0.5 * (p.inertia + p.inertia.transpose()).eval();
    EXPECT_EQ(p.validate(), "");
  }
}

// ---------------------------------------------------------------------------------------------
// Rotation and attitude kinematics

TEST(DynamicsRotation, OrthonormalAndMatchesAxisComposition) {
  std::mt19937 rng(11);
  for (int i = 0; i < 1000; ++i) {
    const double phi = uniform(rng, -kPi, kPi);
    const double theta = uniform(rng, -kPi, kPi);
    const double psi = uniform(rng, -kPi, kPi);
    const Mat3 R = rotation_world_from_body(phi, theta, psi);
    EXPECT_LT((R.transpose() * R - Mat3::Identity()).cwiseAbs().maxCoeff(), 1e-12);
    EXPECT_NEAR(R.determinant(), 1.0, 1e-12);
    const Mat3 ref =
        (Eigen::AngleAxisd(psi, Vec3::UnitZ()) * Eigen::AngleAxisd(theta, Vec3::UnitY()) *
         Eigen::AngleAxisd(phi, Vec3::UnitX()))
            .toRotationMatrix();
    ASSERT_LT((R - ref).cwiseAbs().maxCoeff(), 1e-12)
        << "phi " << phi << " theta " << theta << " psi " << psi;
  }
  // Sign conventions: positive pitch tilts the thrust axis towards +x_W, positive roll towards
  // -y_W.
  EXPECT_GT(rotation_world_from_body(0.0, 0.3, 0.0)(0, 2), 0.0);
  EXPECT_LT(rotation_world_from_body(0.3, 0.0, 0.0)(1, 2), 0.0);
}

// eq. 2.9 checked against the rotation itself: for body rates omega, R' = R [omega]x.
TEST(DynamicsRotation, EulerRatesReproduceRotationDerivative) {
  std::mt19937 rng(12);
  for (int i = 0; i < 1000; ++i) {
    const Vec3 eta(uniform(rng, -kPi, kPi), uniform(rng, -kMaxPitch, kMaxPitch),
                   uniform(rng, -kPi, kPi));
    const Vec3 w = uniform3(rng, -3, 3);
    const Vec3 eta_dot = euler_rates_from_body_rates(eta(0), eta(1)) * w;
    const double h = 1e-5;
    const Vec3 ep = eta + h * eta_dot, em = eta - h * eta_dot;
    const Mat3 R_dot = (rotation_world_from_body(ep(0), ep(1), ep(2)) -
                        rotation_world_from_body(em(0), em(1), em(2))) /
                       (2.0 * h);
    Mat3 S;
    S << 0, -w.z(), w.y(), w.z(), 0, -w.x(), -w.y(), w.x(), 0;
    const Mat3 expected = rotation_world_from_body(eta(0), eta(1), eta(2)) * S;
    ASSERT_LT((R_dot - expected).cwiseAbs().maxCoeff(), 1e-7 * std::max(1.0, eta_dot.norm()))
        << "eta " << eta.transpose() << " w " << w.transpose();
    const Mat3 prod =
        euler_rates_from_body_rates(eta(0), eta(1)) * body_rates_from_euler_rates(eta(0), eta(1));
    ASSERT_LT((prod - Mat3::Identity()).cwiseAbs().maxCoeff(), 1e-12);
  }
}

// ---------------------------------------------------------------------------------------------
// Models

TEST(DynamicsModels, NamesAndDimensions) {
  const ModelSet s = make_models(VehicleParams{});
  EXPECT_STREQ(s.models[0]->name(), "outer_loop");
  EXPECT_EQ(s.models[0]->nx(), 6);
  EXPECT_EQ(s.models[0]->nu(), 3);
  EXPECT_TRUE(s.models[0]->is_linear());
  EXPECT_STREQ(s.models[1]->name(), "inner_loop");
  EXPECT_EQ(s.models[1]->nx(), 6);
  EXPECT_EQ(s.models[1]->nu(), 3);
  EXPECT_FALSE(s.models[1]->is_linear());
  EXPECT_STREQ(s.models[2]->name(), "full_state");
  EXPECT_EQ(s.models[2]->nx(), 12);
  EXPECT_EQ(s.models[2]->nu(), 4);
  EXPECT_FALSE(s.models[2]->is_linear());
  for (const auto& m : s.models) EXPECT_EQ(m->hover_input().size(), m->nu());
}

TEST(DynamicsModels, JacobiansMatchFiniteDifferences) {
  std::mt19937 rng(2024);
  VehicleParams skewed;
  skewed.inertia = random_inertia(rng);
  for (const VehicleParams& p : {VehicleParams{}, skewed}) {
    const ModelSet s = make_models(p);
    const std::string label = p.inertia.isDiagonal() ? "default_" : "skewed_";
    for (const auto& m : s.models) {
      double worst_a = 0.0, worst_b = 0.0;
      Vec x, u;
      Mat A(m->nx(), m->nx()), B(m->nx(), m->nu()), Afd, Bfd;
      for (int i = 0; i < 1000; ++i) {
        random_point(*m, p, rng, x, u);
        A.setConstant(std::numeric_limits<double>::quiet_NaN());  // every entry must be written
        B.setConstant(std::numeric_limits<double>::quiet_NaN());
        m->jacobians(x, u, A, B);
        fd_jacobians(*m, x, u, Afd, Bfd);
        ASSERT_TRUE(A.allFinite() && B.allFinite()) << m->name();
        worst_a = std::max(worst_a, relative_error(A, Afd));
        worst_b = std::max(worst_b, relative_error(B, Bfd));
        ASSERT_LT(relative_error(A, Afd), 1e-6) << m->name() << " x " << x.transpose() << "\nA\n"
                                                << A << "\nFD\n"
                                                << Afd;
        ASSERT_LT(relative_error(B, Bfd), 1e-6) << m->name() << " x " << x.transpose() << "\nB\n"
                                                << B << "\nFD\n"
                                                << Bfd;
      }
      RecordProperty(label + m->name() + "_worst_rel_err_A", scientific(worst_a));
      RecordProperty(label + m->name() + "_worst_rel_err_B", scientific(worst_b));
    }
  }
}

TEST(DynamicsModels, HoverIsEquilibrium) {
  std::mt19937 rng(5);
  const VehicleParams p;
  const OuterLoopModel outer;
  const InnerLoopModel inner(p);
  const FullStateModel full(p);
  EXPECT_TRUE(outer.hover_input().isZero(0.0));
  EXPECT_TRUE(inner.hover_input().isZero(0.0));
  EXPECT_DOUBLE_EQ(full.hover_input()(0), p.mass * p.gravity);
  EXPECT_TRUE(full.hover_input().tail<3>().isZero(0.0));
  for (int i = 0; i < 100; ++i) {
    const Vec3 pos = uniform3(rng, -50, 50);
    const double yaw = uniform(rng, -kPi, kPi);
    Vec x6(6), xd6(6), x12(12), xd12(12);
    x6 << pos, Vec3::Zero();
    outer.f(x6, outer.hover_input(), xd6);
    EXPECT_LT(xd6.cwiseAbs().maxCoeff(), 1e-15);
    x6 << 0.0, 0.0, yaw, Vec3::Zero();
    inner.f(x6, inner.hover_input(), xd6);
    EXPECT_LT(xd6.cwiseAbs().maxCoeff(), 1e-15);
    x12 << pos, Vec3::Zero(), 0.0, 0.0, yaw, Vec3::Zero();
    full.f(x12, full.hover_input(), xd12);
    EXPECT_LT(xd12.cwiseAbs().maxCoeff(), 1e-14) << xd12.transpose();
    // Any other thrust is not an equilibrium.
    Vec u = full.hover_input();
    u(0) *= 1.01;
    full.f(x12, u, xd12);
    EXPECT_NEAR(xd12(5), 0.01 * p.gravity, 1e-12);
  }
}

// The partials printed in eq. 2.10-2.11, transcribed term by term (with the third gyroscopic
// column taken w.r.t. omega_z, where the report prints omega_x), agree with the implementation.
TEST(DynamicsModels, FullStateJacobianMatchesReportEq210) {
  std::mt19937 rng(13);
  VehicleParams p;
  p.inertia = random_inertia(rng);
  const FullStateModel full(p);
  const Mat3 I = p.inertia, Iinv = p.inertia.inverse();
  Vec x, u;
  Mat A(12, 12), B(12, 4);
  for (int n = 0; n < 1000; ++n) {
    random_point(full, p, rng, x, u);
    full.jacobians(x, u, A, B);
    const double F = u(0), m = p.mass;
    const double cf = std::cos(x(6)), sf = std::sin(x(6)), ct = std::cos(x(7)), st = std::sin(x(7)),
                 tt = std::tan(x(7)), cp = std::cos(x(8)), sp = std::sin(x(8));
    const double wy = x(10), wz = x(11), sec2 = 1.0 / (ct * ct);
    Mat R = Mat::Zero(12, 12);
    R(0, 3) = R(1, 4) = R(2, 5) = 1.0;
    R(3, 6) = F / m * (cf * sp - cp * sf * st);
    R(3, 7) = F / m * (cf * cp * ct);
    R(3, 8) = F / m * (cp * sf - cf * sp * st);
    R(4, 6) = F / m * (-cf * cp - sf * sp * st);
    R(4, 7) = F / m * (cf * ct * sp);
    R(4, 8) = F / m * (sf * sp + cf * cp * st);
    R(5, 6) = F / m * (-ct * sf);
    R(5, 7) = F / m * (-cf * st);
    R(6, 6) = wy * cf * tt - wz * sf * tt;
    R(6, 7) = wz * cf * sec2 + wy * sf * sec2;
    R(7, 6) = -wz * cf - wy * sf;
    R(8, 6) = wy * cf / ct - wz * sf / ct;
    R(8, 7) = (wz * cf + wy * sf) * st * sec2;
    R(6, 9) = 1.0;
    R(6, 10) = sf * tt;
    R(6, 11) = cf * tt;
    R(7, 10) = cf;
    R(7, 11) = -sf;
    R(8, 10) = sf / ct;
    R(8, 11) = cf / ct;
    const Vec3 w = x.tail<3>();
    for (int i = 0; i < 3; ++i) {
      const Vec3 e = Vec3::Unit(i);
      R.block<3, 1>(9, 9 + i) = -Iinv * (e.cross(I * w) + w.cross(I.col(i)));
    }
    Mat RB = Mat::Zero(12, 4);
    RB(3, 0) = 1.0 / m * (cf * cp * st + sf * sp);
    RB(4, 0) = 1.0 / m * (-cp * sf + cf * st * sp);
    RB(5, 0) = 1.0 / m * ct * cf;
    RB.block<3, 3>(9, 1) = Iinv;
    ASSERT_LT(relative_error(A, R), 1e-12) << "A\n" << A << "\nreport\n" << R;
    ASSERT_LT(relative_error(B, RB), 1e-12);
  }
}

// eq. 2.4 evaluated with an independently built rotation.
TEST(DynamicsModels, FullStateTranslationMatchesNewton) {
  std::mt19937 rng(6);
  const VehicleParams p;
  const FullStateModel full(p);
  Vec x, u, xdot(12);
  for (int i = 0; i < 1000; ++i) {
    random_point(full, p, rng, x, u);
    full.f(x, u, xdot);
    const Mat3 R = (Eigen::AngleAxisd(x(8), Vec3::UnitZ()) *
                    Eigen::AngleAxisd(x(7), Vec3::UnitY()) * Eigen::AngleAxisd(x(6), Vec3::UnitX()))
                       .toRotationMatrix();
    const Vec3 expected = R * Vec3(0, 0, u(0)) / p.mass - p.gravity * Vec3::UnitZ();
    ASSERT_LT((xdot.segment<3>(3) - expected).cwiseAbs().maxCoeff(), 1e-12);
    ASSERT_EQ(xdot.head<3>(), x.segment<3>(3));
  }
}

// The full-state attitude rows are the attitude-loop model.
TEST(DynamicsModels, FullStateAttitudeRowsEqualInnerLoop) {
  std::mt19937 rng(8);
  VehicleParams p;
  p.inertia = random_inertia(rng);
  const FullStateModel full(p);
  const InnerLoopModel inner(p);
  Vec x, u, xd(12), xi(6);
  for (int i = 0; i < 100; ++i) {
    random_point(full, p, rng, x, u);
    full.f(x, u, xd);
    inner.f(x.tail<6>(), u.tail<3>(), xi);
    ASSERT_EQ(xd.tail<6>(), xi);
  }
}

// Torque-free rotation conserves the kinetic energy and the magnitude of the body angular
// momentum: an independent check of eq. 2.8.
TEST(DynamicsModels, TorqueFreeRotationConservesEnergyAndMomentum) {
  std::mt19937 rng(9);
  VehicleParams p;
  p.inertia = random_inertia(rng);
  const InnerLoopModel inner(p);
  Vec x(6);
  x << 0.1, -0.2, 0.3, uniform3(rng, -3, 3);
  const Vec u = Vec::Zero(3);
  const Vec3 w0 = x.tail<3>();
  const double e0 = 0.5 * w0.dot(p.inertia * w0);
  const double l0 = (p.inertia * w0).norm();
  RungeKuttaWorkspace work(6);
  for (int k = 0; k < 100; ++k) rk4_step(inner, x, u, 0.01, 10, x, work);  // 1 s, in place
  const Vec3 w1 = x.tail<3>();
  EXPECT_NEAR(0.5 * w1.dot(p.inertia * w1), e0, 1e-10 * e0);
  EXPECT_NEAR((p.inertia * w1).norm(), l0, 1e-10 * l0);
  EXPECT_GT((w1 - w0).norm(), 1e-3);  // the rates did change (non-trivial motion)
}

TEST(DynamicsModels, EvaluationDoesNotAllocate) {
  EPC_REQUIRE_ALLOCATION_COUNTER();
  const VehicleParams p;
  const ModelSet s = make_models(p);
  std::mt19937 rng(3);
  for (const auto& m : s.models) {
    Vec x, u;
    random_point(*m, p, rng, x, u);
    Vec xdot(m->nx()), x_next(m->nx());
    Mat A(m->nx(), m->nx()), B(m->nx(), m->nu());
    RungeKuttaWorkspace work(m->nx());
    epc::test::AllocationCounter c;
    m->f(x, u, xdot);
    m->jacobians(x, u, A, B);
    rk4_step(*m, x, u, 0.01, 4, x_next, work);
    EXPECT_EQ(c.stop(), 0u) << m->name();
    EXPECT_TRUE(xdot.allFinite() && A.allFinite() && x_next.allFinite());
  }
}

// ---------------------------------------------------------------------------------------------
// Integration

TEST(DynamicsIntegrate, Rk4IsFourthOrderAndInPlaceSafe) {
  std::mt19937 rng(10);
  const VehicleParams p;
  const FullStateModel full(p);
  Vec x, u;
  random_point(full, p, rng, x, u);
  x(7) = 0.4;
  const double T = 0.5;
  const Vec ref = rk4_step(full, x, u, T, 4000);
  double prev = 0.0;
  for (int n : {10, 20, 40}) {
    const double err = (rk4_step(full, x, u, T, n) - ref).norm();
    if (prev > 0.0) {
      EXPECT_GT(std::log2(prev / err), 3.8) << n;
    }
    prev = err;
  }
  Vec y = x;
  RungeKuttaWorkspace work(1);  // wrong size: resized, result unaffected
  rk4_step(full, y, u, T, 20, y, work);
  EXPECT_EQ(y, rk4_step(full, x, u, T, 20));
  EXPECT_EQ(rk4_step(full, x, u, T, 0), rk4_step(full, x, u, T, 1));
}

// ---------------------------------------------------------------------------------------------
// Discretization

TEST(DynamicsDiscretize, OuterLoopMatchesClosedFormAndRk4) {
  std::mt19937 rng(21);
  const OuterLoopModel outer;
  for (int i = 0; i < 20; ++i) {
    const double dt = uniform(rng, 0.01, 0.2);
    Vec x_nom(6), u_nom(3);
    x_nom << uniform3(rng, -10, 10), uniform3(rng, -5, 5);
    u_nom = uniform3(rng, -10, 10);
    const DiscreteAffineModel d = discretize(outer, x_nom, u_nom, dt);
    ASSERT_EQ(d.A.rows(), 6);
    ASSERT_EQ(d.B.cols(), 3);
    ASSERT_EQ(d.c.size(), 6);
    EXPECT_EQ(d.dt, dt);
    // Closed form: d = f(x_nom, u_nom) - Bc u_nom = [v_nom; 0], and
    // c = int_0^dt exp(Ac s) ds d = [[dt I, dt^2/2 I];[0, dt I]] [v_nom; 0] = [dt v_nom; 0].
    Mat A = Mat::Identity(6, 6);
    A.block(0, 3, 3, 3) = dt * Mat3::Identity();
    Mat B = Mat::Zero(6, 3);
    B.topRows(3) = 0.5 * dt * dt * Mat3::Identity();
    B.bottomRows(3) = dt * Mat3::Identity();
    Vec c = Vec::Zero(6);
    c.head(3) = dt * x_nom.segment(3, 3);
    // Exact up to the rounding of the matrix exponential.
    EXPECT_LT((d.A - A).cwiseAbs().maxCoeff(), 1e-14);
    EXPECT_LT((d.B - B).cwiseAbs().maxCoeff(), 1e-14);
    EXPECT_LT((d.c - c).cwiseAbs().maxCoeff(), 1e-14);

    Mat Ar, Br;
    Vec cr;
    rk4_affine_flow(linearization(outer, x_nom, u_nom), dt, 2000, Ar, Br, cr);
    EXPECT_LT((d.A - Ar).cwiseAbs().maxCoeff(), 1e-10);
    EXPECT_LT((d.B - Br).cwiseAbs().maxCoeff(), 1e-10);
    EXPECT_LT((d.c - cr).cwiseAbs().maxCoeff(), 1e-10);

    // For the linear model the prediction is the exact motion.
    Vec xbar(6);
    xbar << uniform3(rng, -1, 1), uniform3(rng, -1, 1);
    const Vec u = uniform3(rng, -10, 10);
    const Vec pred = x_nom + d.A * xbar + d.B * u + d.c;
    const Vec truth = rk4_step(outer, x_nom + xbar, u, dt, 1);
    EXPECT_LT((pred - truth).cwiseAbs().maxCoeff(), 1e-12);
  }
}

TEST(DynamicsDiscretize, NonlinearMatchesRk4OfLinearization) {
  std::mt19937 rng(22);
  VehicleParams skewed;
  skewed.inertia = random_inertia(rng);
  for (const VehicleParams& p : {VehicleParams{}, skewed}) {
    const ModelSet s = make_models(p);
    for (int mi = 1; mi < 3; ++mi) {
      const DynamicsModel& m = *s.models[static_cast<std::size_t>(mi)];
      for (int i = 0; i < 10; ++i) {
        Vec x_nom, u_nom;
        random_point(m, p, rng, x_nom, u_nom);
        const double dt = uniform(rng, 0.02, 0.1);
        const DiscreteAffineModel d = discretize(m, x_nom, u_nom, dt);
        Mat Ar, Br;
        Vec cr;
        rk4_affine_flow(linearization(m, x_nom, u_nom), dt, 2000, Ar, Br, cr);
        EXPECT_LT(relative_error(d.A, Ar), 1e-9) << m.name();
        EXPECT_LT(relative_error(d.B, Br), 1e-9) << m.name();
        EXPECT_LT(relative_error(d.c, cr), 1e-9) << m.name();
      }
    }
  }
}

// One-step prediction of the discretized linearization against the nonlinear flow. With the
// start at x_nom + xbar, xbar = O(dt), and any input u, the model mismatch f - f_lin is O(dt) along
// the step (f is affine in u), so the one-step error is O(dt^2) or better.
TEST(DynamicsDiscretize, PredictionConvergesAtSecondOrder) {
  std::mt19937 rng(23);
  const VehicleParams p;
  const ModelSet s = make_models(p);
  for (int mi = 1; mi < 3; ++mi) {
    const DynamicsModel& m = *s.models[static_cast<std::size_t>(mi)];
    for (int i = 0; i < 8; ++i) {
      Vec x_nom, u_nom, u, unused;
      random_point(m, p, rng, x_nom, u_nom);
      random_point(m, p, rng, unused, u);
      Vec dir = Vec::Zero(m.nx());
      if (i % 2 == 1) {  // half the cases start away from the linearization point
        Vec tmp;
        random_point(m, p, rng, dir, tmp);
        dir.normalize();
      }
      std::vector<double> errors;
      for (double dt : {0.08, 0.04, 0.02, 0.01}) {
        const DiscreteAffineModel d = discretize(m, x_nom, u_nom, dt);
        const Vec xbar = dt * dir;
        const Vec pred = x_nom + d.A * xbar + d.B * u + d.c;
        const Vec truth = rk4_step(m, x_nom + xbar, u, dt, 200);
        errors.push_back((pred - truth).norm());
      }
      for (std::size_t k = 1; k < errors.size(); ++k) {
        const double order = std::log2(errors[k - 1] / errors[k]);
        EXPECT_GT(order, 1.8) << m.name() << " case " << i << " dt level " << k << " errors "
                              << errors[k - 1] << " -> " << errors[k];
      }
    }
  }
}

TEST(DynamicsDiscretize, RejectsInvalidArguments) {
  const OuterLoopModel outer;
  const Vec x = Vec::Zero(6), u = Vec::Zero(3);
  for (double dt : {0.0, -0.1, std::numeric_limits<double>::quiet_NaN(),
                    std::numeric_limits<double>::infinity()}) {
    const DiscreteAffineModel d = discretize(outer, x, u, dt);
    EXPECT_EQ(d.A.size(), 0);
    EXPECT_EQ(d.dt, 0.0);
  }
  EXPECT_EQ(discretize(outer, Vec::Zero(5), u, 0.1).A.size(), 0);
  EXPECT_EQ(discretize(outer, x, Vec::Zero(4), 0.1).A.size(), 0);
  EXPECT_EQ(discretize(outer, x, u, 0.1).A.rows(), 6);
}

}  // namespace
}  // namespace epc
