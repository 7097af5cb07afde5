# Experiment 1 (report fig. 2.2a): step responses in x, y and z of the full-state MPC and of
# the cascaded PD tuned to a comparable feedback response. Pure feedback: a step has no
# derivatives, so no feedforward enters either controller.
title: "Step responses (1 m in x, y, z): full-state MPC vs cascaded PD"
vehicle: ../vehicles/hexarotor.yaml
simulator:
  physics_rate: 1000
  inner_rate: 200
  outer_rate: 100
  max_tilt: 1.0
  attitude_kp: [900, 900, 100]
  attitude_kd: [48, 48, 16]
references:
  - name: x step 1 m
    step: {from: [0, 0, 1], to: [1, 0, 1], at: 0.5}
    duration: 5
  - name: y step 1 m
    step: {from: [0, 0, 1], to: [0, 1, 1], at: 0.5}
    duration: 5
  - name: z step 1 m
    step: {from: [0, 0, 1], to: [0, 0, 2], at: 0.5}
    duration: 5
controllers:
  - id: fse
    name: full-state MPC
    kind: mpc
    problem: ../problems/full_state.yaml
  - id: pd
    name: cascaded PD
    kind: pd
    kp: [6, 6, 6]
    kd: [4, 4, 4]
