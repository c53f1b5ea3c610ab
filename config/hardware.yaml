# The hardware graph: heli_driver (the Quanser Aero 2) with heli_controller and heli_quantizer.
# Loaded after controller.yaml / quantizer.yaml, so only what differs from the sim is here.
# Floats are written as floats. See README, "Running on the Aero 2".
heli_driver:
  ros__parameters:
    initial_state: "inactive"  # read-only: the lifecycle at start (board open, disarmed); heli run starts it
                               # "unconfigured" and configures / activates it through ros2 lifecycle's services
    board: "quanser"           # read-only; `scripts/heli run hardware --emulated` sets "emulated"
    board_identifier: "0"      # the first Aero 2 on this computer
    rate_hz: 500.0             # the board's sample clock paces the loop
    hil_watchdog_timeout: 0.1  # s: the board turns the outputs off if the driver stops reloading it
    voltage_limit: 18.0        # V, each motor (amplifier: 18 V recommended, 24 V maximum)
    command_timeout: 0.02      # s without a fresh command -> 0 V (at most 0.05)
    command_loss_trip: 0.0     # s without commands after they flowed: latched trip (0: never; run --only sets 0.2)
    brake_time: 5.0            # s: without fresh commands the rotors brake the motion this long, then 0 V (0: 0 V at once)
    brake_gain: 10.0           # 1/s: the braking deceleration per rad/s
    brake_deadband: 0.02       # rad/s left alone (a tachometer offset brakes nothing)
    brake_model: "aero2"       # the nominal B the brake's volts come from
    pitch_limit: 0.5           # rad: trip (latched) beyond; the controller's constraint Kc is 0.368
    yaw_limit: 0.45            # rad: trip beyond; Kc is 0.281
    current_limit: 1.8         # A per motor (amplifier peak 2 A, continuous 0.5 A)
    stuck_volts: 4.0           # encoder check: trip if the encoders do not move under more than this...
    stuck_time: 0.5            # ...for this long, s
    command_wait: 0.0015       # s to wait for the command answering a measurement before writing
    velocity_source: "tachometer"
    duration: 0.0              # s of armed time, then stop (0: until stopped)
    wait_for_reset: false      # with a duration: a trip does not end the run (heli run hardware --wait-for-reset)
    lock_memory: false         # mlockall: no page faults in the loop (heli run hardware --rt)
    cpu_affinity: [-1]         # CPUs of the board loop thread (-1: any)
    realtime_priority: 0       # SCHED_FIFO priority of the board loop, 1-99 (0: normal scheduling; --rt: 50; README)
    wait_for_subscribers: 1
    loop_reader: "best_effort" # read-only: in real time a lost sample is not waited for (a reliable reader that lost
                               # samples in a stall hears nothing newer until they are repaired: 1.3 s measured)
    emulated_case: 2
    emulated_preset: "aero2"    # the emulated plant: aero2, paper or a preset file (heli run hardware --emulated --preset)
    emulated_fault: ""
    emulated_fault_after: 0.0
    emulated_trace: ""
    emulated_disturbance: -1.0 # rad/s^2 (negative: the aero2 preset's); the checklist's rehearsal sets 0
    emulated_hand: ""          # a scripted hand on the body, T=PITCH,YAW;T=release (the checklist's rehearsal)
    remote_nodes: ""           # read-only: the graph's nodes on the other host (run --only sets it)
    expected_publishers: "/heli/joint_states=heli_driver,/heli/voltage_command=heli_controller,/heli/voltage_quantized=heli_quantizer"  # read-only: the driver will not arm, and trips, while any other node publishes there
heli_controller:
  ros__parameters:
    preset: "aero2"            # Quanser's identified Aero 2 model as the nominal L(x), B(x)
    reference_ramp: 2.0        # s: the Aero 2 cannot follow the paper's velocity step at t = 0 (as batch --preset aero2)
    angle_filter_bandwidth: 6.0  # rad/s: the encoders' counts would turn into volts (docs/algorithm.md "Sensing")
    velocity_filter_tau: 0.1     # s: the software tachometer is quantized and late at low speed ...
    velocity_model_aid: true     # ... so the rate filter predicts with the nominal model, and lags not
    max_measurement_age: 0.05    # s: no driver applies an answer this late (command_timeout <= 0.05): skip a backlog
    loop_reader: "best_effort"   # read-only: see heli_driver's
    watch_quantizer: true        # read-only: a stalled quantizer opens the loop: nothing learned, the reference waits
    voltage_limit: 18.0
    expected_publishers: "/heli/joint_states=heli_driver,/heli/voltage_command=heli_controller,/heli/voltage_quantized=heli_quantizer"
heli_quantizer:
  ros__parameters:
    limit: 18.0                # keep equal to heli_controller.voltage_limit
    loop_reader: "best_effort" # read-only: see heli_driver's
    max_command_age: 0.05      # s: as heli_controller's max_measurement_age
    expected_publishers: "/heli/joint_states=heli_driver,/heli/voltage_command=heli_controller,/heli/voltage_quantized=heli_quantizer"
