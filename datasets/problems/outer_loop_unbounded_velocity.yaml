# The default outer-loop MPC without the velocity bound: for aggressive references (report
# sections 2.6.2 and 3.3.1) whose speed exceeds the default 1.65 m/s. Acceleration bounded
# at 14.6 m/s^2 as in section 3.3.1.
model: outer_loop
dt: 0.1
horizon: 10
weights:
  state: [10, 10, 10, 1, 1, 1]
  input: [0.1, 0.1, 0.1]
constraints:
  input_box:
    lower: [-14.6, -14.6, -14.6]
    upper: [14.6, 14.6, 14.6]
fallback:
  horizon: 5
  slack_weight: 1.0e4
