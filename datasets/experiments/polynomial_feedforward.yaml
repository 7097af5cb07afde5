# Experiments 2 and 3 (report section 2.6.1-2.6.2, fig. 2.3): an aggressive 4 m rest-to-rest
# 7th-order polynomial in 1.5 s, flown by the full-state MPC and by the cascaded MPC (outer
# position MPC over the inner attitude MPC), each with feedforward off and on; and, for
# comparison, the outer MPC over the simulator's attitude PD with feedforward. Off: no input
# reference (uref = hover) and no flatness state references (attitude, body rates; for the
# cascaded loop no attitude-loop feedforward). On: both. The 1.5 s flight asks for 63 N of
# the rotors' 78 N, so they saturate; the same path in 2 s stays within them.
title: "4 m polynomial in 1.5 s and 2 s: full-state vs cascaded MPC, feedforward off / on"
vehicle: ../vehicles/hexarotor.yaml
simulator:
  physics_rate: 1000
  inner_rate: 200
  outer_rate: 100
  max_tilt: 1.3
  attitude_kp: [900, 900, 100]
  attitude_kd: [48, 48, 16]
references:
  - name: polynomial 4 m 1.5 s
    trajectory:
      - family: polynomial
        count: 1
        seed: 1
        waypoints: [[0, 0, 1], [3, 2.4, 2.2]]
        segment_times: [1.5]
        duration: 1.5
    duration: 3
  - name: polynomial 4 m 2 s   # the same path within the rotors' thrust
    trajectory:
      - family: polynomial
        count: 1
        seed: 1
        waypoints: [[0, 0, 1], [3, 2.4, 2.2]]
        segment_times: [2.0]
        duration: 2.0
    duration: 3.5
controllers:
  - id: fse_off
    name: full-state, no ff
    kind: mpc
    problem: ../problems/full_state.yaml
    feedforward: {input: false, state: false}
  - id: cas_off
    name: cascaded, no ff
    kind: mpc
    problem: ../problems/outer_loop_unbounded_velocity.yaml
    feedforward: {input: false, state: false}
    inner: {problem: ../problems/inner_loop.yaml}   # the attitude MPC, as in the report
  - id: fse_on
    name: full-state, ff
    kind: mpc
    problem: ../problems/full_state.yaml
    feedforward: {input: true, state: true}
  - id: cas_on
    name: cascaded, ff
    kind: mpc
    problem: ../problems/outer_loop_unbounded_velocity.yaml
    feedforward: {input: true, state: true}
    inner: {problem: ../problems/inner_loop.yaml}
  - id: pd_att_on
    name: outer MPC + PD att., ff
    kind: mpc
    problem: ../problems/outer_loop_unbounded_velocity.yaml
    feedforward: {input: true, state: true}
  # The full-state residual along the reference instead of along the last plan (the default;
  # docs/full_state.md, point 7): what taking it along the plan changes.
  - id: fse_on_ref
    name: full-state ff, ref. path
    kind: mpc
    problem: ../problems/full_state.yaml
    feedforward: {input: true, state: true, along_plan: false}
