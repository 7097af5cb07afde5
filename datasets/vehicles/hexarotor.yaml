# The report's 3.86 kg hexarotor (technical report, section 2.6 / 3.3). The report
# gives the mass only; the inertia is an estimate for six ~0.15 kg motor/propeller
# groups on 0.4 m arms around a compact body (docs/dynamics.md).
name: hexarotor_3p86
mass: 3.86                 # kg
inertia:                   # kg m^2, body frame about the centre of mass
  - [0.082, 0.0, 0.0]
  - [0.0, 0.082, 0.0]
  - [0.0, 0.0, 0.149]
gravity: 9.81              # m/s^2
# Rotors and thrust limits (docs/simulator.md). Six rotors in "x" configuration: arms at
# +-30, +-90 and +-150 degrees from the nose, 0.4 m long (as in the inertia estimate),
# rotor 0 at +30 degrees turning counter-clockwise, the others alternating.
actuators:
  arms: 6
  arm_length: 0.4          # m
  first_arm_angle: 0.5235987755982988   # rad (30 degrees) from x_B, counter-clockwise
  first_spin: 1            # +1 counter-clockwise seen from above, -1 clockwise
  # Per rotor: hover needs 37.9 N / 6 = 6.3 N. 13 N maximum gives 78 N in all, a
  # thrust-to-weight ratio of 2.06, usual for a hexarotor of this size (13-inch propellers
  # on ~400 kV motors at 6S). 0.4 N is the thrust at the ESC's idle speed: rotors never stop
  # in flight.
  min_thrust: 0.4          # N
  max_thrust: 13.0         # N
  # Drag torque per unit thrust, k = c_Q D / c_T for the propeller (~0.016 m for 13-inch
  # propellers): 0.1 N m of yaw needs about 1 N of differential thrust per rotor.
  yaw_moment_coefficient: 0.016   # N m per N
