# Held-out evaluation set of the default build: seeds the exploration never used, a family
# it never flew (lemniscate), the report's rest-to-rest examples, and recorded-style logs
# (positions and yaw only, 20 Hz and 100 Hz, synthetic: see datasets/trajectories/; and
# families flown as noisy 10-50 Hz logs through the CSV import, `recorded:`). Last, 32 logs
# of generators the exploration does not have (heldout/: racing loops, bang-bang moves, long
# fast patrols, spirals, hover with jumps, a pilot's wander; scripts/make_transfer_set.py
# --out datasets/evaluation/heldout --seed 90001), seeds apart from the refinement's
# validation set (80001...) and the transfer set (70001...): the build's estimate is taken
# on references broader than, and disjoint from, what it explored and refined on.
seed: 9001
flight:
  settle_time: 1.0
  initial_position_offset: 0.2
  initial_velocity_offset: 0.2
trajectories:
  - family: lemniscate
    count: 6
    seed: 9101
    size: [1.0, 3.5]
    period: [5.0, 14.0]
    height: [0.8, 2.5]
    duration: 16
  - family: circle
    count: 6
    seed: 9102
    radius: [0.5, 3.5]
    speed: [0.5, 3.0]
    height: [1.0, 2.0]
    duration: 12
  - family: random_waypoints
    count: 8
    seed: 9103
    waypoints: [4, 7]
    box: {x: [-5, 5], y: [-5, 5], z: [0.5, 3.5]}
    max_speed: 2.0
    max_acceleration: 5.0
    duration: 15
  - family: polynomial     # report: 4 m in 1.5 s, rest to rest
    count: 1
    seed: 9104
    waypoints: [[0, 0, 1], [4, 0, 1]]
    segment_times: [1.5]
    duration: 5
  - family: polynomial     # report: 2.5 m in 1.3 s, rest to rest
    count: 1
    seed: 9105
    waypoints: [[0, 0, 1], [0, 2.5, 1]]
    segment_times: [1.3]
    duration: 5
  - family: random_waypoints   # as logs: 10-50 Hz, mm..cm noise, through the CSV import
    count: 4
    seed: 9106
    waypoints: [4, 7]
    box: {x: [-8, 8], y: [-8, 8], z: [0.5, 4]}
    max_speed: 4.0
    max_acceleration: 8.0
    duration: 20
    recorded: {rate: [10, 50], position_noise: [0.001, 0.02], yaw_noise: [0.002, 0.02]}
  - family: circle             # fast climbing-free circles as 10-20 Hz logs
    count: 3
    seed: 9107
    radius: [2.0, 6.0]
    speed: [2.0, 5.0]
    height: [1.0, 3.0]
    yaw_mode: velocity
    duration: 20
    recorded: {rate: [10, 20], position_noise: [0.002, 0.02], yaw_noise: [0.005, 0.02]}
  - family: csv
    files: [../trajectories/synthetic_flight_20hz.csv, ../trajectories/synthetic_flight_100hz.csv]
  - family: csv
    files:
      - heldout/racing_0_10hz.csv
      - heldout/racing_1_100hz.csv
      - heldout/racing_2_100hz.csv
      - heldout/racing_3_100hz.csv
      - heldout/racing_4_20hz.csv
      - heldout/racing_5_20hz.csv
      - heldout/bangbang_0_10hz.csv
      - heldout/bangbang_1_20hz.csv
      - heldout/bangbang_2_20hz.csv
      - heldout/bangbang_3_100hz.csv
      - heldout/bangbang_4_20hz.csv
      - heldout/bangbang_5_100hz.csv
      - heldout/long_0_20hz.csv
      - heldout/long_1_50hz.csv
      - heldout/long_2_10hz.csv
      - heldout/long_3_50hz.csv
      - heldout/long_4_20hz.csv
      - heldout/long_5_50hz.csv
      - heldout/spiral_0_20hz.csv
      - heldout/spiral_1_50hz.csv
      - heldout/spiral_2_20hz.csv
      - heldout/spiral_3_20hz.csv
      - heldout/spiral_4_10hz.csv
      - heldout/hover_0_50hz.csv
      - heldout/hover_1_20hz.csv
      - heldout/hover_2_50hz.csv
      - heldout/hover_3_10hz.csv
      - heldout/wander_0_20hz.csv
      - heldout/wander_1_20hz.csv
      - heldout/wander_2_50hz.csv
      - heldout/wander_3_20hz.csv
      - heldout/wander_4_10hz.csv
