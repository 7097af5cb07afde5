# A small cascaded exploration for end-to-end tests: the ci_small flights, then the inner loop.
simulator:
  plant: rigid_body
  physics_rate: 1000
  inner_rate: 200
  outer_rate: 100
  max_tilt: 1.0
  attitude_kp: [900, 900, 100]
  attitude_kd: [48, 48, 16]
  noise: {position: 0.005, velocity: 0.02}
flight:
  settle_time: 0.5
  initial_position_offset: 0.3
  initial_velocity_offset: 0.5
max_controllers_per_table: 60
inner:
  flights: 12
  max_controllers_per_table: 300
checkpoint_interval: 30
trajectories:
  - family: circle
    count: 40
    seed: 1
    radius: [0.5, 3.0]
    speed: [0.5, 3.0]
    height: [0.5, 2.0]
    duration: 6
  - family: random_waypoints
    count: 40
    seed: 2
    waypoints: [3, 5]
    box: {x: [-4, 4], y: [-4, 4], z: [0.5, 3]}
    max_speed: 2.5
    max_acceleration: 6.0
    duration: 6
  - family: step
    count: 40
    seed: 3
    steps: [2, 3]
    box: {x: [-3, 3], y: [-3, 3], z: [0.5, 2]}
    hold: [1.0, 2.0]
    duration: 6
