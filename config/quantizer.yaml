# heli_quantizer: the hysteresis quantizer (6).
heli_quantizer:
  ros__parameters:
    delta: 0.025
    u_min: 0.6
    mode: "relay"
    limit: 24.0          # keep equal to heli_controller.voltage_limit
