# heli_quantizer: the hysteresis quantizer (6).
heli_quantizer:
  ros__parameters:
    delta: 0.025
    u_min: 0.6
    mode: "relay"
    limit: 24.0          # keep equal to heli_controller.voltage_limit
    max_command_age: 0.0 # s: real time only -- a backlog this much later than the stream's best is not answered
    loop_reader: "reliable"  # read-only: the loop subscriptions' QoS (config/hardware.yaml: best_effort)
    expected_publishers: "/heli/joint_states=heli_sim,/heli/voltage_command=heli_controller,/heli/voltage_quantized=heli_quantizer"  # read-only
