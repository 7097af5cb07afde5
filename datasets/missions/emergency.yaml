# The second mission (docs/mission.md): take off, hold a point, a step, then the estimator
# stops publishing for 0.2 s at 1.5 m: the manager finds the estimate stale within the tick,
# enters the emergency (the blind descent while it is stale, then the controller down to the
# ground below the reference), stops the motors at touchdown and stays latched until the
# operator's reset; then a second takeoff and a landing. Refused on purpose: a step during the
# step, a reset in the air, a reset in the emergency before touchdown.
title: estimate dropout and emergency
config: ../configs/ci_small.yaml
duration: 40
seed: 2
motion:
  fence_min: [-5, -5, -0.5]
  fence_max: [5, 5, 5]
  max_speed: 0.8
  max_acceleration: 2.0
  touchdown_height: 0.03  # motors stop within 3 cm of the ground
  touchdown_speed: 0.2    # and slower than 0.2 m/s (the estimate's)
  blind_acceleration: [0, 0, -0.5]
events:
  - {at: 0.5, kind: takeoff, target: [0, 0, 1.5], expect: accepted}
  - {at: 7, kind: hold, target: [0.5, 0, 1.5], expect: accepted}
  - {at: 10, kind: step, target: [0.5, 0.5, 1.5], duration: 3, expect: accepted}
  - {at: 10.5, kind: step, target: [0, 0.5, 1.5], expect: refused}
  - {at: 15, kind: reset, expect: refused}
  - {at: 16, kind: estimate_dropout, duration: 0.2}
  - {at: 16.5, kind: reset, expect: refused}
  - {at: 25, kind: reset, expect: accepted}
  - {at: 26, kind: takeoff, target: [0, 0, 1], expect: accepted}
  - {at: 32, kind: land, expect: accepted}
