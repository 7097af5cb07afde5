# Exploration of the default outer-loop database (report Alg. 3): what is flown, through
# which simulation, and when to stop. Families and their keys: docs/trajectories.md.
# Besides the named shapes it flies what flown references do: band-limited random motion
# (stochastic) past the velocity bound for tens of seconds, references as noisy 10-100 Hz
# logs through the CSV import (recorded), and starts metres and bound-saturating speeds
# away from the reference. What each buys: docs/RESULTS.md, "Coverage that transfers".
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
  initial_position_offset: 3.0   # m, uniform per axis: a take-off or a hand-over far away
  initial_velocity_offset: 2.0   # m/s, uniform per axis: past the 1.65 m/s bound
# No stop rule: coverage over the exploration's own families says nothing about the states
# flown references reach (it stopped the previous 930-trajectory list after 713 at
# 99.995 %); every trajectory of the list is flown.
max_controllers_per_table: 2000  # least visited pruned at the end (about 4.5 MB; see the
                                 # coverage-by-size curve of the summary to choose max_bytes)
# Miss-driven refinement: the database flies a validation set of references unlike the
# families below; flights restarted where it missed (and from perturbed copies of those
# states) are explored, for up to max_rounds rounds or until the target is met.
refinement:
  validation: ../evaluation/refinement.yaml
  target_coverage: 0.9995
  max_rounds: 3
  max_restarts: 400
  perturbations: 3
  restart_duration: 3.0
  restart_spacing: 1.0
  position_perturbation: 0.3
  velocity_perturbation: 0.5
  speed_perturbation: 0.15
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
  - family: stochastic     # band-limited random motion, 0.5-8 m/s rms, long
    count: 150
    seed: 108
    speed: [0.5, 8.0]
    vertical_speed: [0.1, 1.0]
    band: [0.02, 0.5]
    components: [4, 8]
    max_acceleration: 12
    height: [1, 4]
    duration: 60
  - family: stochastic     # the same statistics, as recorded logs (10-100 Hz, noise)
    count: 100
    seed: 109
    speed: [0.5, 8.0]
    vertical_speed: [0.1, 1.0]
    band: [0.02, 0.5]
    components: [4, 8]
    max_acceleration: 12
    height: [1, 4]
    duration: 60
    recorded: {rate: [10, 100], position_noise: [0.001, 0.03], yaw_noise: [0.002, 0.03]}
  - family: random_waypoints   # fast, as recorded logs
    count: 100
    seed: 110
    waypoints: [3, 6]
    box: {x: [-10, 10], y: [-10, 10], z: [0.5, 6]}
    max_speed: 5.0
    max_acceleration: 12.0
    duration: 15
    recorded: {rate: [10, 100], position_noise: [0.001, 0.03], yaw_noise: [0.002, 0.03]}
  - family: stochastic     # aggressive: reference accelerations past the input bound, fast climbs
    count: 100
    seed: 111
    speed: [3.0, 9.0]
    vertical_speed: [0.5, 2.5]
    band: [0.05, 0.8]
    components: [3, 6]
    max_acceleration: 30
    height: [1, 4]
    duration: 40
    recorded: {rate: [10, 100], position_noise: [0.001, 0.03], yaw_noise: [0.002, 0.03]}
