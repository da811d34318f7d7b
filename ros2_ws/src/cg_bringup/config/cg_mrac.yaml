# The one parameter file of the cg-mrac graph (every node reads it; see cg_bringup/graph.py).
# Generated from the settings dataclasses: python -m cg_bringup.graph --write-defaults PATH.
# The supervisor lays --scenario / --set / --mode / --duration-s over it; dt_s is copied from
# the plant to every node.
plant:
  ros__parameters:
    dt_s: 0.001
    cg_schedule: constant
    cg_s_start: 0.0
    cg_s_end: 1.0
    cg_t_start_s: 0.0
    cg_t_end_s: 300.0
    noise_alpha_rad: 0.0
    noise_q_rad_s: 0.0
    seed: 0
    u_limit_rad: 0.0
    servo_enabled: false
    servo_bandwidth_rad_s: 20.0
    servo_rate_limit_rad_s: 2.6179938779914944
    servo_limit_rad: 0.5235987755982988
    input_delay_s: 0.0
    input_delay_on_s: 0.0
    mode: lockstep
    rate_hz: 0.0
    duration_s: 200.0
    mrac_enabled: true
    reference_enabled: true
    mrac_timeout_s: 1.0
    baseline_timeout_s: 5.0
    start_timeout_s: 60.0
    wait_for: ''
    wait_for_settle_s: 3.0
    diagnostics_period_s: 1.0
    resend_period_s: 0.5
    run_id: ''
    rt_priority: 0
    cpu_affinity: ''
    lock_memory: false
baseline:
  ros__parameters:
    q_alpha: 1.0
    q_q: 0.0
    r_weight: 1.0
    k_i: 0.5
    dt_s: 0.001
    newest_state_only: false
    external_reference: false
    run_id: ''
    rt_priority: 0
    cpu_affinity: ''
    lock_memory: false
mrac:
  ros__parameters:
    gamma_z: 100.0
    gamma_r: 100.0
    epsilon: 0.02
    kz_max: 1.0
    kr_max: 1.0
    eps_p: 0.1
    adaptation_enabled: true
    gamma_i: 100.0
    ki_max: 1.0
    gamma_n: 2.0
    epsilon_n: 0.2
    epsilon_a: 0.0
    noise_floor_k: 0.0
    noise_window_s: 2.0
    m0: 0.002
    modification: none
    sigma: 0.0
    adapt_filter_tau_s: 0.0
    error_model: paper
    gamma_c: 1.0
    ku_max: 1.0
    svf_bandwidth_rad_s: 10.0
    forget_time_s: 60.0
    change_time_s: 1.0
    change_window_s: 3.0
    change_threshold: 0.08
    model_tolerance: 0.02
    prior_weight: 30.0
    estimate_margin: 0.5
    engage_time_s: 5.0
    disengage_time_s: 5.0
    engage_keep_gains: true
    law: paper
    autostart: true
    dt_s: 0.001
    newest_state_only: false
    external_reference: false
    run_id: ''
    rt_priority: 0
    cpu_affinity: ''
    lock_memory: false
reference:
  ros__parameters:
    profile: square
    amplitude_rad: 0.05
    period_s: 20.0
    t_start_s: 0.0
    sequence:
    - 0.0
    - 0.0
    unit_s: 1.0
    sweep_low_rad_s: 0.1
    sweep_high_rad_s: 3.0
    ahead_samples: 1
    dt_s: 0.001
    run_id: ''
    rt_priority: 0
    cpu_affinity: ''
    lock_memory: false
