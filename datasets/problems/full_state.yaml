# Full-state MPC of the hexarotor (report sections 2.1.1, 2.6.1): the 12-state rigid body
# (eq. 2.1-2.9) linearized about hover at yaw 0, in one loop with input [F tau] (absolute:
# total thrust in N, body torques in N m). The run-time parameters put the vehicle in its
# yaw-aligned frame and carry the linearization residual in c~ (docs/full_state.md).
model: full_state
dt: 0.025                  # prediction step [s]: resolves the attitude dynamics
horizon: 24                # predicted steps (0.6 s look-ahead)
weights:
  #        px  py  pz  vx  vy  vz  phi theta psi  wx   wy   wz
  state: [10, 10, 10, 1, 1, 1, 0.5, 0.5, 2, 0.05, 0.05, 0.2]
  input: [0.01, 0.5, 0.5, 2]   # F, tau_x, tau_y, tau_z
constraints:
  input_box:               # thrust and torques the rotors deliver about hover with margin
    lower: [5.0, -4.0, -4.0, -0.3]
    upper: [60.0, 4.0, 4.0, 0.3]
  state_box:
    - {state: roll, lower: -1.3, upper: 1.3}     # tilt bound of section 3.3.1
    - {state: pitch, lower: -1.3, upper: 1.3}
fallback:
  horizon: 12
  slack_weight: 1.0e4
