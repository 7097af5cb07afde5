# The residual's path of the full-state MPC (docs/full_state.md, point 7), judged on references
# the exploration never flew: the held-out set of datasets/evaluation/heldout.yaml taken one
# member per reference (seeds 10 apart), flown by the exact MPC with state feedforward, the
# residual along the last plan (the default) and along the reference.
title: "Held-out references flown by the full-state MPC: residual along the last plan vs along the reference"
vehicle: ../vehicles/hexarotor.yaml
simulator:
  physics_rate: 1000
  inner_rate: 200
  outer_rate: 100
  max_tilt: 1.3
references:
  - name: lemniscate 0
    trajectory:
      - family: lemniscate
        count: 1
        seed: 9101
        size: [1.0, 3.5]
        period: [5.0, 14.0]
        height: [0.8, 2.5]
        duration: 16
    duration: 16
  - name: lemniscate 1
    trajectory:
      - family: lemniscate
        count: 1
        seed: 9111
        size: [1.0, 3.5]
        period: [5.0, 14.0]
        height: [0.8, 2.5]
        duration: 16
    duration: 16
  - name: lemniscate 2
    trajectory:
      - family: lemniscate
        count: 1
        seed: 9121
        size: [1.0, 3.5]
        period: [5.0, 14.0]
        height: [0.8, 2.5]
        duration: 16
    duration: 16
  - name: lemniscate 3
    trajectory:
      - family: lemniscate
        count: 1
        seed: 9131
        size: [1.0, 3.5]
        period: [5.0, 14.0]
        height: [0.8, 2.5]
        duration: 16
    duration: 16
  - name: lemniscate 4
    trajectory:
      - family: lemniscate
        count: 1
        seed: 9141
        size: [1.0, 3.5]
        period: [5.0, 14.0]
        height: [0.8, 2.5]
        duration: 16
    duration: 16
  - name: lemniscate 5
    trajectory:
      - family: lemniscate
        count: 1
        seed: 9151
        size: [1.0, 3.5]
        period: [5.0, 14.0]
        height: [0.8, 2.5]
        duration: 16
    duration: 16
  - name: circle 0
    trajectory:
      - family: circle
        count: 1
        seed: 9102
        radius: [0.5, 3.5]
        speed: [0.5, 3.0]
        height: [1.0, 2.0]
        duration: 12
    duration: 12
  - name: circle 1
    trajectory:
      - family: circle
        count: 1
        seed: 9112
        radius: [0.5, 3.5]
        speed: [0.5, 3.0]
        height: [1.0, 2.0]
        duration: 12
    duration: 12
  - name: circle 2
    trajectory:
      - family: circle
        count: 1
        seed: 9122
        radius: [0.5, 3.5]
        speed: [0.5, 3.0]
        height: [1.0, 2.0]
        duration: 12
    duration: 12
  - name: circle 3
    trajectory:
      - family: circle
        count: 1
        seed: 9132
        radius: [0.5, 3.5]
        speed: [0.5, 3.0]
        height: [1.0, 2.0]
        duration: 12
    duration: 12
  - name: circle 4
    trajectory:
      - family: circle
        count: 1
        seed: 9142
        radius: [0.5, 3.5]
        speed: [0.5, 3.0]
        height: [1.0, 2.0]
        duration: 12
    duration: 12
  - name: circle 5
    trajectory:
      - family: circle
        count: 1
        seed: 9152
        radius: [0.5, 3.5]
        speed: [0.5, 3.0]
        height: [1.0, 2.0]
        duration: 12
    duration: 12
  - name: waypoints 0
    trajectory:
      - family: random_waypoints
        count: 1
        seed: 9103
        waypoints: [4, 7]
        box: {x: [-5, 5], y: [-5, 5], z: [0.5, 3.5]}
        max_speed: 2.0
        max_acceleration: 5.0
        duration: 15
    duration: 15
  - name: waypoints 1
    trajectory:
      - family: random_waypoints
        count: 1
        seed: 9113
        waypoints: [4, 7]
        box: {x: [-5, 5], y: [-5, 5], z: [0.5, 3.5]}
        max_speed: 2.0
        max_acceleration: 5.0
        duration: 15
    duration: 15
  - name: waypoints 2
    trajectory:
      - family: random_waypoints
        count: 1
        seed: 9123
        waypoints: [4, 7]
        box: {x: [-5, 5], y: [-5, 5], z: [0.5, 3.5]}
        max_speed: 2.0
        max_acceleration: 5.0
        duration: 15
    duration: 15
  - name: waypoints 3
    trajectory:
      - family: random_waypoints
        count: 1
        seed: 9133
        waypoints: [4, 7]
        box: {x: [-5, 5], y: [-5, 5], z: [0.5, 3.5]}
        max_speed: 2.0
        max_acceleration: 5.0
        duration: 15
    duration: 15
  - name: waypoints 4
    trajectory:
      - family: random_waypoints
        count: 1
        seed: 9143
        waypoints: [4, 7]
        box: {x: [-5, 5], y: [-5, 5], z: [0.5, 3.5]}
        max_speed: 2.0
        max_acceleration: 5.0
        duration: 15
    duration: 15
  - name: waypoints 5
    trajectory:
      - family: random_waypoints
        count: 1
        seed: 9153
        waypoints: [4, 7]
        box: {x: [-5, 5], y: [-5, 5], z: [0.5, 3.5]}
        max_speed: 2.0
        max_acceleration: 5.0
        duration: 15
    duration: 15
  - name: waypoints 6
    trajectory:
      - family: random_waypoints
        count: 1
        seed: 9163
        waypoints: [4, 7]
        box: {x: [-5, 5], y: [-5, 5], z: [0.5, 3.5]}
        max_speed: 2.0
        max_acceleration: 5.0
        duration: 15
    duration: 15
  - name: waypoints 7
    trajectory:
      - family: random_waypoints
        count: 1
        seed: 9173
        waypoints: [4, 7]
        box: {x: [-5, 5], y: [-5, 5], z: [0.5, 3.5]}
        max_speed: 2.0
        max_acceleration: 5.0
        duration: 15
    duration: 15
  - name: poly 4m 1.5s
    trajectory:
      - family: polynomial
        count: 1
        seed: 9104
        waypoints: [[0, 0, 1], [4, 0, 1]]
        segment_times: [1.5]
        duration: 5
    duration: 5
  - name: poly 2.5m 1.3s
    trajectory:
      - family: polynomial
        count: 1
        seed: 9105
        waypoints: [[0, 0, 1], [0, 2.5, 1]]
        segment_times: [1.3]
        duration: 5
    duration: 5
  - name: csv 20hz
    trajectory:
      - family: csv
        files: [../trajectories/synthetic_flight_20hz.csv]
    duration: 30
  - name: csv 100hz
    trajectory:
      - family: csv
        files: [../trajectories/synthetic_flight_100hz.csv]
    duration: 30
controllers:
  - id: plan
    name: along plan
    kind: mpc
    problem: ../problems/full_state.yaml
    feedforward: {input: true, state: true}
  - id: ref
    name: along ref
    kind: mpc
    problem: ../problems/full_state.yaml
    feedforward: {input: true, state: true, along_plan: false}
