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
