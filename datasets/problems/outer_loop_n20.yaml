# The default outer-loop (position) MPC of the hexarotor at twice the horizon (the bounded-tick
# benchmark at N = 20, docs/RESULTS.md): 3-axis double integrator,
# input = desired acceleration (gravity compensated), report eq. 2.25-2.30.
# Bounds are the report's (section 3.3): 14.6 m/s^2 on the commanded acceleration,
# 1.65 m/s on the horizontal velocity.
model: outer_loop
dt: 0.1                    # prediction step [s]
horizon: 20                # predicted steps (2 s look-ahead)
weights:
  state: [10, 10, 10, 1, 1, 1]   # diagonal of Q_k on x_1..x_N: px py pz vx vy vz
  input: [0.1, 0.1, 0.1]         # diagonal of R_k on u_0..u_{N-1}
constraints:
  input_box:
    lower: [-14.6, -14.6, -14.6]
    upper: [14.6, 14.6, 14.6]
  state_box:
    - {state: vx, lower: -1.65, upper: 1.65}
    - {state: vy, lower: -1.65, upper: 1.65}
fallback:                  # soft-constrained intermediate QP, eq. 2.36-2.37
  horizon: 5
  slack_weight: 1.0e4
