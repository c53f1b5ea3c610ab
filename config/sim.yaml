# heli_sim: the simulated plant (Section IV). Floats are written as floats.
heli_sim:
  ros__parameters:
    rate_hz: 500.0
    case: 2
    preset: "paper"
    sensor: ""                 # what is measured: ideal, aero2 (encoders, tachometer; heli_sim/sensor.py); empty: the preset's
    disturbance_amplitude: -1.0   # negative: the preset's default (paper: 2.0 rad/s^2)
    lockstep: false
    duration: 0.0
    wait_for_subscribers: 1
    resend_timeout: 0.5
    wait_for_recorder: false   # lockstep: stay within recorder_window of what the recorder has written (set by heli run --record)
    recorder_window: 1.0       # s of plant time
    expected_publishers: "/heli/joint_states=heli_sim,/heli/voltage_command=heli_controller,/heli/voltage_quantized=heli_quantizer"  # read-only: any other publisher on a loop topic is foreign
