#pragma once
// Continuous-time dynamics interface x' = f(x, u) used by linearization, discretization and
// simulation.
#include "epc/types.hpp"

namespace epc {

/// A continuous-time model x' = f(x, u) with analytic Jacobians.
///
/// Arguments must have exactly the sizes nx() / nu() (and nx x nx, nx x nu for the Jacobians);
/// sizes are not checked in release builds. Implementations are stateless after construction and
/// safe to call concurrently.
class DynamicsModel {
 public:
  virtual ~DynamicsModel() = default;
  /// State dimension.
  virtual int nx() const = 0;
  /// Input dimension.
  virtual int nu() const = 0;
  /// "outer_loop", "inner_loop" or "full_state". Static storage, never null.
  virtual const char* name() const = 0;
  /// True if f is affine in (x, u), i.e. the Jacobians are constant.
  virtual bool is_linear() const = 0;
  /// x (nx), u (nu) -> xdot (nx). xdot must not alias x or u. Does not allocate.
  virtual void f(ConstVecRef x, ConstVecRef u, VecRef xdot) const = 0;
  /// Analytic Jacobians A = df/dx (nx x nx), B = df/du (nx x nu) at (x, u); every entry of A and
  /// B is written. Does not allocate.
  virtual void jacobians(ConstVecRef x, ConstVecRef u, MatRef A, MatRef B) const = 0;
  /// Input (nu) that keeps the vehicle in equilibrium at rest (hover). Allocates the returned
  /// vector.
  virtual Vec hover_input() const = 0;
};

}  // namespace epc
