# Validation set of the default build's refinement (explorations/outer_loop.yaml): the
# references whose misses the refinement explores around. Made by generators the exploration
# does not have (scripts/make_transfer_set.py with its own seeds: racing loops, bang-bang
# moves, long fast patrols, spirals, hover with jumps, a pilot's wander, as 10-100 Hz logs
# with noise) and fast lemniscates, a family it never flies. Disjoint from the evaluation
# sets: other seeds, and the refinement never sees heldout.yaml or transfer.yaml.
seed: 9401
flight:
  settle_time: 1.0
  initial_position_offset: 0.5
  initial_velocity_offset: 0.5
trajectories:
  - family: lemniscate
    count: 4
    seed: 9402
    size: [2.0, 8.0]
    period: [4.5, 10.0]
    height: [1.0, 4.0]
    yaw_mode: velocity
    duration: 30
  - family: csv
    files:
      - refinement/bangbang_0_100hz.csv
      - refinement/bangbang_1_20hz.csv
      - refinement/bangbang_2_20hz.csv
      - refinement/bangbang_3_10hz.csv
      - refinement/bangbang_4_50hz.csv
      - refinement/bangbang_5_10hz.csv
      - refinement/hover_0_50hz.csv
      - refinement/hover_1_100hz.csv
      - refinement/hover_2_100hz.csv
      - refinement/hover_3_50hz.csv
      - refinement/long_0_20hz.csv
      - refinement/long_1_50hz.csv
      - refinement/long_2_10hz.csv
      - refinement/long_3_50hz.csv
      - refinement/long_4_10hz.csv
      - refinement/long_5_10hz.csv
      - refinement/racing_0_100hz.csv
      - refinement/racing_1_20hz.csv
      - refinement/racing_2_100hz.csv
      - refinement/racing_3_10hz.csv
      - refinement/racing_4_10hz.csv
      - refinement/racing_5_50hz.csv
      - refinement/spiral_0_20hz.csv
      - refinement/spiral_1_50hz.csv
      - refinement/spiral_2_50hz.csv
      - refinement/spiral_3_50hz.csv
      - refinement/spiral_4_50hz.csv
      - refinement/wander_0_50hz.csv
      - refinement/wander_1_20hz.csv
      - refinement/wander_2_20hz.csv
      - refinement/wander_3_20hz.csv
      - refinement/wander_4_50hz.csv
