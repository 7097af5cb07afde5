# Held-out set of the small test build: other seeds, a family it never flew, one recorded-style log.
seed: 77
flight: {settle_time: 0.5, initial_position_offset: 0.1, initial_velocity_offset: 0.1}
trajectories:
  - family: lemniscate
    count: 2
    seed: 71
    size: [1.0, 2.5]
    period: [6.0, 10.0]
    height: 1.5
    duration: 8
  - family: random_waypoints
    count: 2
    seed: 72
    waypoints: 4
    box: {x: [-3, 3], y: [-3, 3], z: [0.5, 2.5]}
    max_speed: 2.0
    max_acceleration: 5.0
    duration: 8
  - family: csv
    files: [../trajectories/synthetic_flight_20hz.csv]
