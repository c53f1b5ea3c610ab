# heli_controller: IRLC and baselines. Defaults are the paper's Section IV values where it gives them;
# the rest are explained in docs/algorithm.md. Read-only entries are fixed after start.
heli_controller:
  ros__parameters:
    controller: "irlc"
    preset: "paper"  # read-only
    reference_amplitude: [0.3490658503988659, 0.2617993877991494]
    reference_frequency: 1.0
    reference_ramp: 0.0
    max_step_gap: 0.1          # s: a longer gap between measurements is a stall: resume bumplessly (docs/algorithm.md)
    max_resume_gap: 10.0       # s: a longer gap (a re-arm after a pause) restarts the controller instead
    resume_ramp: 2.0           # s: after a stall the reference rejoins its paused x_d from the body's state over this long
    warm_start: ""             # read-only: a learned-state file to start from (heli run --warm-start BAG|FILE); "": zero
    learned_period: 1.0        # s: how often the learned state goes to /heli/controller/learned (and so into a bag)
    excitation_amplitude: 0.0  # V: pd only, the identification signal per rotor (heli run --excite V sets it); 0: none
    excitation_band: [0.05, 2.0]   # Hz: its band
    max_measurement_age: 0.0   # s: real time only -- a backlog this much later than the stream's best is not answered
    watch_quantizer: false     # read-only: real time only -- no quantized answer for max_step_gap opens the loop
    measurement_limits: [3.141592653589793, 3.141592653589793, 50.0, 50.0]  # |pitch|, |yaw| rad; rates rad/s: beyond -> out_of_range
    k1: [10.0, 10.0]
    k2: [8.0, 8.0]
    kc: [0.368, 0.281]
    cost: "threshold"  # read-only
    cost_threshold: 0.004
    integration_interval: 0.002
    discount: 0.9
    critic_form: "standard"  # read-only
    lambda_c: 4.0
    width_c: 1.0  # read-only
    sigma_c: 0.1
    critic_counts: [4, 4, 2, 2]  # read-only
    critic_half_ranges: [0.368, 0.281, 0.02, 0.02]  # read-only
    use_critic: true  # read-only
    lambda_a: 20.0
    width_a: 1.0  # read-only
    sigma_a: 0.1
    actor_counts: [4, 4, 2, 2, 2, 2]  # read-only
    actor_half_ranges: [0.368, 0.281, 0.5, 0.5, 0.5, 0.5]  # read-only
    lambda_1: 10.0
    lambda_2: 10.0
    sigma_1: 0.1
    sigma_2: 0.1
    b1: 0.25
    delta_bar: 0.01
    kappa_0: 1.0
    zeta_0: 0.0
    barrier: true  # read-only
    barrier_ratio_max: 0.995
    voltage_limit: 24.0
    anti_windup: true
    angle_filter_bandwidth: 0.0  # rad/s: complementary filter on the encoder angle (0: off; docs/algorithm.md "Sensing")
    velocity_filter_tau: 0.0     # s: low-pass on the measured rate (0: off)
    velocity_model_aid: false    # the rate filter predicts with the nominal model (off: the paper's measurement)
    loop_reader: "reliable"  # read-only: the loop subscriptions' QoS (config/hardware.yaml: best_effort)
    expected_publishers: "/heli/joint_states=heli_sim,/heli/voltage_command=heli_controller,/heli/voltage_quantized=heli_quantizer"  # read-only
