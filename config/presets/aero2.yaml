# A plant preset (heli_sim.presets): the parameters of eqs. (1)-(3) with their units, and the scenario defaults
# that go with this machine.  `heli batch|sweep|run sim --preset NAME|FILE`; the driver's emulated board too.
name: aero2
source: "Quanser's identified Aero 2 model (Aero 2 lab guide / user manual): Jp th'' + Dp th' + Ksp th =
  Dt (Kpp Vp + Kpy Vy), Jy ps'' + Dy ps' = Dt (Kyp Vp + Kyy Vy), Dt = 0.16743 m folded into the torque
  constants; no gravity or centrifugal terms (l_cm = 0)"
parameters:
  jp: {value: 0.0232, unit: kg m^2}
  jy: {value: 0.0238, unit: kg m^2}
  m: {value: 1.07, unit: kg}
  l_cm: {value: 0.0, unit: m}
  g: {value: 9.81, unit: m/s^2}
  dp: {value: 0.00199, unit: N m s/rad}
  dy: {value: 0.00192, unit: N m s/rad}
  ksp: {value: 0.00744, unit: N m/rad}
  kpp: {value: 0.0005374503, unit: N m/V}   # 0.16743 m x 0.00321 N/V
  kpy: {value: 0.00022937909999999997, unit: N m/V}  # 0.16743 m x 0.00137 N/V (the product in doubles)
  kyp: {value: -0.0005341017, unit: N m/V}  # 0.16743 m x -0.00319 N/V
  kyy: {value: 0.001021323, unit: N m/V}    # 0.16743 m x 0.00610 N/V
defaults:
  disturbance_amplitude: 0.2   # rad/s^2: the real torque constants cannot reject 2 within 24 V
  reference_ramp: 2.0          # s: they cannot follow the paper's velocity step at t = 0 either
  sensor: aero2                # the rig's encoders and software tachometer
