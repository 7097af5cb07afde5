# Experiment 5 (report fig. 3.3a): a 6 m step in x flown by the full-state controller, the
# cascaded controller and the PD. The epc rows query compiled databases (pass them with
# --database fse_db=PATH --database cascaded_db=PATH, the latter a cascaded build holding the
# outer and the inner database: datasets/configs/cascaded.yaml) and check every tick against
# the exact MPC; the mpc rows solve the QPs every tick (the cascaded one both loops').
title: "6 m step: full-state vs cascaded vs PD"
vehicle: ../vehicles/hexarotor.yaml
simulator:
  physics_rate: 1000
  inner_rate: 200
  outer_rate: 100
  max_tilt: 1.0
  attitude_kp: [900, 900, 100]
  attitude_kd: [48, 48, 16]
divergence_distance: 8
references:
  - name: x step 6 m
    step: {from: [0, 0, 1], to: [6, 0, 1], at: 0.5}
    duration: 8
controllers:
  - id: fse
    name: full-state MPC
    kind: mpc
    problem: ../problems/full_state.yaml
  - id: fse_db
    name: full-state EPC
    kind: epc
    problem: ../problems/full_state.yaml
  - id: cascaded
    name: cascaded MPC
    kind: mpc
    problem: ../problems/outer_loop.yaml
    inner: {problem: ../problems/inner_loop.yaml}
  - id: cascaded_db
    name: cascaded EPC
    kind: epc
    problem: ../problems/outer_loop.yaml
    inner: {problem: ../problems/inner_loop.yaml, database: same}   # both of a cascaded build
  - id: pd
    name: cascaded PD
    kind: pd
    kp: [6, 6, 6]
    kd: [4, 4, 4]
