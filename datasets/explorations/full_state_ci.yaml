# A small full-state exploration for end-to-end tests: seconds to build.
simulator:
  plant: rigid_body
  physics_rate: 1000
  inner_rate: 200
  outer_rate: 100
  max_tilt: 1.0
  noise: {position: 0.005, velocity: 0.02, attitude: 0.002, rate: 0.01}
flight:
  settle_time: 0.5
  initial_position_offset: 0.3
  initial_velocity_offset: 0.3
max_controllers_per_table: 400
checkpoint_interval: 30
trajectories:
  - family: step
    count: 16
    seed: 3
    steps: [2, 3]
    box: {x: [-4, 4], y: [-4, 4], z: [0.5, 2]}
    hold: [1.5, 3.0]
    duration: 6
  - family: circle
    count: 8
    seed: 1
    radius: [0.5, 3.0]
    speed: [0.5, 3.0]
    height: [0.5, 2.0]
    duration: 5
