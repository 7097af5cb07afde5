# The default mission (docs/mission.md): take off from the ground, fly a polynomial piece, a
# waypoint list and a step, land. Four events are refused on purpose: a step outside the
# geofence (sent in the hover, where a step is taken), a trajectory during the step, and a
# trajectory and a takeoff while landing.
# Every time is when the planner sends the event; the manager answers it within the tick.
title: default mission
config: ../configs/ci_small.yaml   # the hexarotor, the outer-loop problem, the rigid body
duration: 42
seed: 1
motion:
  fence_min: [-5, -5, -0.5]
  fence_max: [5, 5, 5]
  max_speed: 0.8          # connectors within the MPC's 1.65 m/s velocity box
  max_acceleration: 2.0
  touchdown_height: 0.03  # motors stop within 3 cm of the ground
  touchdown_speed: 0.2    # and slower than 0.2 m/s (the estimate's)
events:
  - {at: 0.5, kind: takeoff, target: [0, 0, 1], expect: accepted}
  # x: 0.5 m in 5 s, rest to rest (0.06 t^2 - 0.008 t^3); y: 0.1 m/s
  - {at: 6, kind: trajectory, duration: 5, x: [0, 0, 0.06, -0.008], y: [0, 0.1], z: [1],
     expect: accepted}
  - {at: 12, kind: step, target: [0, 0, 8], expect: refused}   # above the fence (in hover)
  - at: 13
    kind: waypoints
    points:
      - {p: [1, 0.5, 1.2], dwell: 1}
      - {p: [1, -0.5, 1.2], dwell: 1}
      - {p: [0, 0, 1], dwell: 0.5}
    expect: accepted
  - {at: 26, kind: step, target: [0.3, 0.3, 1.2], duration: 4, expect: accepted}
  - {at: 27, kind: trajectory, duration: 2, x: [0.3], y: [0.3], z: [1.2], expect: refused}
  - {at: 32, kind: land, expect: accepted}
  - {at: 33, kind: trajectory, duration: 2, x: [0.3], y: [0.3], z: [1.0], expect: refused}
  - {at: 33.5, kind: takeoff, target: [0, 0, 1], expect: refused}
