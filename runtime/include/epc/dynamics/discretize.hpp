#pragma once
// Zero-order-hold discretization of a linearized dynamics model.
#include "epc/dynamics/model.hpp"

namespace epc {

/// Discrete affine model in deviation coordinates about a nominal point:
///   xbar(k+1) = A xbar(k) + B u(k) + c,   xbar = x - x_nom,  u absolute.
/// A (nx x nx), B (nx x nu), c (nx), dt the sample time in s.
struct DiscreteAffineModel {
  Mat A;
  Mat B;
  Vec c;
  double dt = 0.0;
};

/// Exact zero-order-hold discretization of the first-order linearization of `model` about
/// (x_nom (nx), u_nom (nu)):  xbar' = Ac xbar + Bc u + d,  Ac, Bc the Jacobians at the nominal
/// point, d = f(x_nom, u_nom) - Bc u_nom. Computed as the matrix exponential of the augmented
/// (nx+nu+1) square matrix [[Ac Bc d];[0 0 0]] dt, whose first nx rows are [A B c]. For a linear
/// model the result is the exact discrete model (to rounding).
///
/// Requires dt > 0 and finite, x_nom and u_nom of sizes nx and nu; otherwise returns a model with
/// empty A, B, c and dt = 0. Allocates (offline / per-linearization use).
DiscreteAffineModel discretize(const DynamicsModel& model, ConstVecRef x_nom, ConstVecRef u_nom,
                               double dt);

/// Gamma_d = int_0^dt e^{Ac s} ds (n x n) for a square Ac (n x n) and dt > 0, from the block
/// exponential exp([[Ac, I]; [0, 0]] dt) (Van Loan), whose upper right block is Gamma_d. Then
/// e^{Ac dt} = I + Ac Gamma_d and the zero-order-hold input matrix is Gamma_d Bc. Returns an
/// empty matrix for a non-square Ac or a dt that is not positive and finite. Allocates.
Mat zoh_integral(ConstMatRef Ac, double dt);

}  // namespace epc
