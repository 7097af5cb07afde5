# Exploration of the cascaded EPC (report Alg. 3, section 2.2): the default outer-loop
# exploration, then the inner (attitude) loop explored on the first `inner.flights` of the
# same trajectories under the exact outer and inner MPCs. Families: docs/trajectories.md.
simulator:
  plant: rigid_body          # nonlinear rigid body, attitude PD, rotor saturation
  physics_rate: 1000         # Hz, RK4
  inner_rate: 200            # Hz, attitude loop
  outer_rate: 100            # Hz, the MPC's control rate
  max_tilt: 1.0              # rad: 14.6 m/s^2 horizontal needs 56 deg at 1.8 m g thrust
  attitude_kp: [900, 900, 100]   # attitude PD: 30 rad/s roll/pitch, damping 0.8
  attitude_kd: [48, 48, 16]
  noise: {position: 0.005, velocity: 0.02}   # state-estimate noise (1 sigma)
flight:
  settle_time: 1.5           # s flown after the reference ends
  initial_position_offset: 0.5   # m, uniform per axis
  initial_velocity_offset: 0.8   # m/s, uniform per axis
stop:
  target_coverage: 0.99995   # over the last coverage_window ticks
  coverage_window: 200000
  min_trajectories: 400
max_controllers_per_table: 100   # least visited pruned at the end
inner:
  flights: 120               # of the interleaved list: every family is represented
  max_controllers_per_table: 1000
checkpoint_interval: 30      # s
trajectories:
  - family: circle
    count: 150
    seed: 101
    radius: [0.3, 4.0]
    speed: [0.2, 3.5]
    height: [0.5, 3.0]
    duration: 12
  - family: line
    count: 150
    seed: 102
    length: [0.5, 8.0]
    direction: [-3.1416, 3.1416]
    climb: [-2.0, 2.0]
    segment_time: [0.8, 4.0]
    duration: 12
  - family: random_waypoints   # gentle
    count: 150
    seed: 103
    waypoints: [3, 8]
    box: {x: [-3, 3], y: [-3, 3], z: [0.5, 3]}
    max_speed: 1.0
    max_acceleration: 2.0
    duration: 15
  - family: random_waypoints   # aggressive: speed and acceleration bounds active
    count: 150
    seed: 106
    waypoints: [3, 8]
    box: {x: [-6, 6], y: [-6, 6], z: [0.5, 4]}
    max_speed: 3.0
    max_acceleration: 8.0
    duration: 15
  - family: random_waypoints   # fast: beyond the velocity bound, acceleration saturating
    count: 100
    seed: 107
    waypoints: [3, 6]
    box: {x: [-10, 10], y: [-10, 10], z: [0.5, 6]}
    max_speed: 5.0
    max_acceleration: 12.0
    duration: 15
  - family: step
    count: 150
    seed: 104
    steps: [2, 5]
    box: {x: [-4, 4], y: [-4, 4], z: [0.5, 3]}
    hold: [1.0, 4.0]
    duration: 10
  - family: polynomial
    count: 80
    seed: 105
    waypoints:
      - [0, 0, 1]
      - [4, 0, 1]
      - [4, 2.5, 1.5]
      - [0, 2.5, 1]
    segment_times: [1.5, 1.3, 1.5]
    jitter: 1.5
    duration: 8
