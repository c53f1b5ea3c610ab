# A plant preset (heli_sim.presets): the parameters of eqs. (1)-(3) with their units, and the scenario defaults
# that go with this machine.  `heli batch|sweep|run sim --preset NAME|FILE`; the driver's emulated board too.
name: paper
source: "Section IV of the paper as printed (g = 0.98 and the damping's unit N/V as printed; docs/algorithm.md,
  'Plant presets'); the mass from the Aero 2 user manual (the paper gives none)"
parameters:
  jp: {value: 0.0232, unit: kg m^2}    # pitch inertia
  jy: {value: 0.0238, unit: kg m^2}    # yaw inertia
  m: {value: 1.07, unit: kg}           # body mass
  l_cm: {value: 0.0071, unit: m}       # centre of mass to pivot
  g: {value: 0.98, unit: m/s^2}        # gravity, as printed
  dp: {value: 0.0071, unit: N m s/rad} # pitch viscous damping
  dy: {value: 0.022, unit: N m s/rad}  # yaw viscous damping
  ksp: {value: 0.0, unit: N m/rad}     # pitch stiffness (not in the paper's model)
  kpp: {value: 0.0011, unit: N m/V}    # pitch torque per front-rotor volt
  kpy: {value: 0.0022, unit: N m/V}    # pitch torque per rear-rotor volt
  kyp: {value: -0.0027, unit: N m/V}   # yaw torque per front-rotor volt
  kyy: {value: 0.0022, unit: N m/V}    # yaw torque per rear-rotor volt
defaults:
  disturbance_amplitude: 2.0   # rad/s^2, (49) as in Section IV
  reference_ramp: 0.0          # s, the paper's reference starts at full velocity
  sensor: ideal                # the exact state: the paper's assumption
