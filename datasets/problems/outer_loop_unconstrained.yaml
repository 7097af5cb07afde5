# The default outer-loop MPC with no constraints at all: the "unconstrained EPC" of report
# section 3.3.1 (its unconstrained optimum is a finite-horizon LQR, eq. 2.38-2.44).
model: outer_loop
dt: 0.1
horizon: 10
weights:
  state: [10, 10, 10, 1, 1, 1]
  input: [0.1, 0.1, 0.1]
fallback:
  horizon: 5
  slack_weight: 1.0e4
