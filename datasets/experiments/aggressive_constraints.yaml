# Experiment 4 (report section 3.3.1, fig. 3.1a): a trajectory at about 12 m/s peaking near
# 20 m/s^2 (2 g), rest to rest, 11.2 m in 2.05 s, flown by the cascaded controller
# unconstrained, with only the outer loop constrained (14.6 m/s^2 on the commanded
# acceleration) and with the outer and inner loops constrained (plus 1.3 rad on roll and
# pitch, body rates and torques: the inner attitude MPC of datasets/problems/inner_loop.yaml
# in place of the attitude PD), and by the unconstrained PD; and the same path in 1.6 s,
# which asks for 3.3 g. The simulator's own tilt limit is lifted to 1.5 rad so
# that only the controllers' constraints act.
title: "12 m/s, 2 g trajectory: which constraints make it flyable"
vehicle: ../vehicles/hexarotor.yaml
simulator:
  physics_rate: 1000
  inner_rate: 200
  outer_rate: 100
  max_tilt: 1.5
  attitude_kp: [900, 900, 100]
  attitude_kd: [48, 48, 16]
divergence_distance: 5
references:
  - name: 11.2 m/2.05 s (2 g)
    trajectory:
      - family: polynomial
        count: 1
        seed: 1
        waypoints: [[0, 0, 2], [11.2, 0, 2]]
        segment_times: [2.05]
        duration: 2.05
    duration: 4
  - name: 11.2 m/1.6 s (3.3 g)   # beyond the rotors: 3.3 g needs 1.7x their thrust
    trajectory:
      - family: polynomial
        count: 1
        seed: 1
        waypoints: [[0, 0, 2], [11.2, 0, 2]]
        segment_times: [1.6]
        duration: 1.6
    duration: 4
controllers:
  - id: pd
    name: PD, unconstrained
    kind: pd
    kp: [6, 6, 6]
    kd: [4, 4, 4]
  - id: unconstrained
    name: cascaded, unconstrained
    kind: mpc
    problem: ../problems/outer_loop_unconstrained.yaml
  - id: outer
    name: cascaded, outer 14.6
    kind: mpc
    problem: ../problems/outer_loop_unbounded_velocity.yaml
  - id: outer_inner
    name: cascaded, outer+inner
    kind: mpc
    problem: ../problems/outer_loop_unbounded_velocity.yaml
    inner: {problem: ../problems/inner_loop.yaml}   # attitude MPC: 1.3 rad, rates, torques
  - id: fse
    name: full-state, tilt 1.3
    kind: mpc
    problem: ../problems/full_state.yaml
