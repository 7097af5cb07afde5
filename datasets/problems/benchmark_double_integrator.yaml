# Fixed benchmark problem: keep it unchanged so that figures compare across versions
# and with other solvers (docs/RESULTS.md). 3-axis double integrator; the horizon
# (10 or 20) is chosen by the benchmark.
model: outer_loop
dt: 0.02
horizon: 10
weights:
  state: [10, 10, 10, 1, 1, 1]
  input: [0.1, 0.1, 0.1]
constraints:
  input_box:
    lower: [-5, -5, -5]
    upper: [5, 5, 5]
  state_box:
    - {state: vx, lower: -1.65, upper: 1.65}
    - {state: vy, lower: -1.65, upper: 1.65}
fallback:
  horizon: 5
  slack_weight: 1.0e4
