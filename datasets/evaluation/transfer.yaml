# Transfer evaluation set: references unlike what the exploration flies, to measure whether
# a database's coverage transfers to what is flown. Recorded-style logs (positions and yaw
# only, 10-100 Hz, noise 1 mm - 3 cm, yaw wrapped) of racing loops, bang-bang moves, long
# fast patrols, climbing spirals, hover with jumps and a pilot's wander, made by
# scripts/make_transfer_set.py (its own generators and seeds), and fast lemniscates (a
# family the exploration never flies). Start errors as a real take-off: 0.3 m, 0.3 m/s.
seed: 9301
flight:
  settle_time: 1.0
  initial_position_offset: 0.3
  initial_velocity_offset: 0.3
trajectories:
  - family: lemniscate     # fast figure eights, 2-9 m/s
    count: 4
    seed: 9302
    size: [2.0, 8.0]
    period: [5.0, 9.0]
    height: [1.0, 4.0]
    yaw_mode: velocity
    duration: 30
  - family: csv
    files:
      - transfer/racing_0_10hz.csv
      - transfer/racing_1_10hz.csv
      - transfer/racing_2_100hz.csv
      - transfer/racing_3_50hz.csv
      - transfer/racing_4_10hz.csv
      - transfer/racing_5_50hz.csv
      - transfer/bangbang_0_10hz.csv
      - transfer/bangbang_1_10hz.csv
      - transfer/bangbang_2_100hz.csv
      - transfer/bangbang_3_100hz.csv
      - transfer/bangbang_4_20hz.csv
      - transfer/bangbang_5_100hz.csv
      - transfer/long_0_10hz.csv
      - transfer/long_1_10hz.csv
      - transfer/long_2_10hz.csv
      - transfer/long_3_50hz.csv
      - transfer/long_4_20hz.csv
      - transfer/long_5_20hz.csv
      - transfer/spiral_0_10hz.csv
      - transfer/spiral_1_50hz.csv
      - transfer/spiral_2_10hz.csv
      - transfer/spiral_3_20hz.csv
      - transfer/spiral_4_20hz.csv
      - transfer/hover_0_10hz.csv
      - transfer/hover_1_50hz.csv
      - transfer/hover_2_100hz.csv
      - transfer/hover_3_10hz.csv
      - transfer/wander_0_10hz.csv
      - transfer/wander_1_10hz.csv
      - transfer/wander_2_10hz.csv
      - transfer/wander_3_20hz.csv
      - transfer/wander_4_100hz.csv
