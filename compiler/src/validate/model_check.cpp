// The stored dynamics against the stored model, vehicle and dt: A and B re-discretized
// exactly as the compiler builds them (build_problem: zero-order hold of the model's
// linearization at the origin and the hover input), and the vehicle physically plausible.
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <memory>
#include <string>

#include "epc/compiler/config.hpp"
#include "epc/compiler/config_error.hpp"
#include "epc/dynamics/discretize.hpp"
#include "validate/checks.hpp"

namespace epc::compiler::detail {
namespace {

std::string dataset(const Database& db, const std::string& path) {
  return "/databases/" + db.data().name + "/" + path;
}

// Largest entry of |S - D| relative to max(1, max|D|), and its position.
double relative_difference(const Mat& S, const Mat& D, Index& i, Index& j) {
  const double err = (S - D).cwiseAbs().maxCoeff(&i, &j);
  return err / std::max(1.0, D.cwiseAbs().maxCoeff());
}

}  // namespace

void check_model(const Database& db, const ValidationTolerances& tol, Tally& tally) {
  const DatabaseData& data = db.data();
  const VehicleParams& v = data.vehicle;
  // The loader proved the vehicle finite, mass and gravity positive and the inertia positive
  // definite; what a forger can still store is a body no multirotor has.
  const bool mass_ok = v.mass <= tol.max_mass;
  tally.add(mass_ok, v.mass / tol.max_mass,
            offender(db, -1, -1, v.mass, tol.max_mass,
                     dataset(db, "vehicle/mass") + ": " + fmt(v.mass) + " kg, expected at most " +
                         fmt(tol.max_mass) + " kg"));
  const bool g_ok = v.gravity >= kMinGravity && v.gravity <= kMaxGravity;
  tally.add(g_ok, g_ok ? 0 : HUGE_VAL,
            offender(db, -1, -1, v.gravity, kMaxGravity,
                     dataset(db, "vehicle/gravity") + ": " + fmt(v.gravity) +
                         " m/s^2, expected the range a vehicle config may give, " +
                         fmt(kMinGravity) + ".." + fmt(kMaxGravity) + " m/s^2"));
  // Principal moments of a rigid body obey the triangle inequality I1 + I2 >= I3.
  const Eigen::SelfAdjointEigenSolver<Mat3> eig(v.inertia, Eigen::EigenvaluesOnly);
  const Vec3 I = eig.eigenvalues();  // ascending
  const double slack = (I(0) + I(1) - I(2)) / std::max(I(2), 1e-300);
  tally.add(slack >= -1e-9, -slack,
            offender(db, -1, -1, slack, 0,
                     dataset(db, "vehicle/inertia") + ": principal moments " + fmt(I(0)) + ", " +
                         fmt(I(1)) + ", " + fmt(I(2)) +
                         " kg m^2, expected I1 + I2 >= I3 (a rigid body)"));

  std::unique_ptr<DynamicsModel> model;
  try {
    model = make_model(data.model, v);
  } catch (const ConfigError& e) {
    tally.fail(offender(db, -1, -1, HUGE_VAL, tol.model,
                        "/databases/" + data.name + " (attribute model): " + e.what()));
    return;
  }
  const MpcProblem& p = data.problem;
  if (model->nx() != p.nx || model->nu() != p.nu) {
    tally.fail(offender(db, -1, -1, HUGE_VAL, tol.model,
                        dataset(db, "problem/nx") + ": the " + data.model + " model has nx = " +
                            std::to_string(model->nx()) + ", nu = " + std::to_string(model->nu()) +
                            ", the problem " + std::to_string(p.nx) + ", " + std::to_string(p.nu)));
    return;
  }
  const DiscreteAffineModel d =
      discretize(*model, Vec::Zero(model->nx()), model->hover_input(), p.dt);
  // One case per matrix: the largest entry of |stored - recomputed|, relative.
  auto compare = [&](const char* name, const Mat& stored, const Mat& fresh) {
    Index i = 0, j = 0;
    const double err = relative_difference(stored, fresh, i, j);
    tally.add(err <= tol.model, err / tol.model,
              offender(db, -1, -1, err, tol.model,
                       dataset(db, std::string("problem/") + name) + ": " + name + "(" +
                           std::to_string(i) + "," + std::to_string(j) + ") stored " +
                           fmt(stored(i, j)) + ", the " + data.model +
                           " model at dt = " + fmt(p.dt) + " s gives " + fmt(fresh(i, j))));
  };
  compare("A", p.A, d.A);
  compare("B", p.B, d.B);
}

}  // namespace epc::compiler::detail

namespace epc::compiler::detail {

void check_parameter_limits(const Database& db, Tally& tally) {
  const ParameterLimits& l = db.data().limits;
  const char* names[5] = {"reference", "c", "uref", "gx", "gu"};
  const double limits[5] = {l.reference, l.c, l.uref, l.gx, l.gu};
  // Above 1e9 the rounding of the condensed products exceeds the KKT tolerances
  // (docs/runtime.md): a limit there, or +inf, switches the protection off.
  for (int f = 0; f < 5; ++f) {
    const bool ok = limits[f] > 0 && limits[f] <= kMaxParameterLimit;
    tally.add(
        ok, limits[f] / kMaxParameterLimit,
        offender(db, -1, -1, limits[f], kMaxParameterLimit,
                 dataset(db, "parameter_limits") + ": " + names[f] + " limit " + fmt(limits[f]) +
                     ", expected a magnitude in (0, " + fmt(kMaxParameterLimit) + "]"));
  }
  // Every stored controller's witness tick must be one the query accepts: a limit below
  // what exploration flew would reject the database's own experience.
  const ParameterLayout& L = db.layout();
  const Index nr = static_cast<Index>(L.N) * L.nx, nc = L.nx, nref = static_cast<Index>(L.N) * L.nu;
  const Index segments[5][2] = {{0, nr}, {nr, nc}, {nr + nc, nref}, {0, L.mx}, {L.mx, L.mu}};
  for (std::size_t t = 0; t < db.data().tables.size(); ++t) {
    const ControllerTableData& tb = db.data().tables[t];
    for (long e = 0; e < static_cast<long>(tb.entries()); ++e) {
      const double* theta = tb.witness_theta.data() + e * L.theta_size();
      const double* g = tb.witness_bounds.data() + e * L.bound_size();
      for (int f = 0; f < 5; ++f) {
        const double* v = (f < 3 ? theta : g) + segments[f][0];
        double m = 0;
        for (Index i = 0; i < segments[f][1]; ++i) m = std::max(m, std::abs(v[i]));
        tally.add(m <= limits[f], m / limits[f],
                  offender(db, static_cast<int>(t), e, m, limits[f],
                           dataset(db, "parameter_limits") + ": the witness of table " +
                               std::to_string(t) + " entry " + std::to_string(e) + " has |" +
                               names[f] + "| " + fmt(m) + ", beyond its limit " + fmt(limits[f]) +
                               "; the query would reject it"));
      }
    }
  }
}

}  // namespace epc::compiler::detail
