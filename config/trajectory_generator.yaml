# Trajectory generator (fsw_robot_sim.trajectory: TrajectoryParams + TrajectoryNodeParams).
# Each value: description [unit] allowed range, source tag. Command cycle = min(ipo_period,
# rsi_period): with the RSI cycle (4 ms) shorter than the IPO cycle (12 ms) setpoints go out
# every RSI cycle (KUKA IPO_FAST); set rsi_period: 0.012 for the standard 12 ms cycle.
trajectory_generator:
  ros__parameters:
    # interpolation (IPO) cycle [s] float [0.001, 0.1] [s] [lit: KUKA KRC IPO cycle 12 ms, docs/parameters.md]
    ipo_period: 0.012
    # RSI correction cycle; < ipo_period gives IPO_FAST setpoints [s] float [0.001, 0.1] [s] [lit: KUKA RSI IPO_FAST 4 ms, docs/parameters.md]
    rsi_period: 0.004
    # bound of the RSI correction per tool axis [x, y, z] [m] float[] [0, 0.1] 3 elements [m] [est: z covers 1.4-7 mm deflection + 3 mm plate variation; x, y small]
    correction_max: [0.005, 0.005, 0.015]
    # bound of the RSI correction rate per tool axis [x, y, z] [m/s] float[] [0, 1] 3 elements [m/s] [est: 1 mm in 50 ms along the tool axis, force loop bandwidth]
    correction_rate_max: [0.01, 0.01, 0.02]
    # largest |correction| accepted on /rsi/correction and /deflection/correction (beyond: dropped and counted; within it, clamped to correction_max) [m] float [0.0001, 10] [m] [est: 20x the RSI correction bound]
    correction_input_max: 0.1
    # fraction of the joint velocity/acceleration limits planned [1] float [0.1, 1] [1] [est: 5 % reserve for sampling of the check]
    limit_margin: 0.95
    # highest programmable LIN/CIRC path speed [m/s] float [0.001, 10] [m/s] [lit: KUKA $VEL_MA.CP 2 m/s]
    cart_vel_max: 2.0
    # LIN/CIRC path acceleration when the motion gives none [m/s^2] float [0.001, 20] [m/s^2] [est: heavy robot with 400 kg spindle]
    cart_acc_default: 1.0
    # orientation speed limit of LIN/CIRC [rad/s] float [0.001, 10] [rad/s] [est: below KUKA $VEL_MA.ORI1]
    ori_vel_max: 1.0
    # orientation acceleration limit of LIN/CIRC [rad/s^2] float [0.001, 50] [rad/s^2] [est: consistent with a_max of the wrist]
    ori_acc_max: 2.0
    # PTP acceleration (fraction of a_max) when none given [1] float [0.01, 1] [1] [lit: KUKA BAS default 100 %]
    ptp_acc_default: 1.0
    # smallest scaled Jacobian singular value along LIN/CIRC [1] float [1e-06, 1] [1] [est: refuses paths within ~0.6 deg of a wrist singularity]
    sigma_min: 0.01
    # path sampling step of the program check [m] float [1e-05, 0.1] [m] [est: 150 samples on a 300 mm weld]
    check_step: 0.002
    # slow-down factor below which a segment is refused [1] float [0, 1] [1] [est: infeasible programmed velocity]
    min_speed_ratio: 0.1
    # allow slowing down a LIN/CIRC while force control is on (changes the welding speed) [] bool any value [est: the welding speed is a process parameter]
    allow_weld_slowdown: false
    # sampling step of the FOURIER limit check [s] float [0.0001, 0.1] [s] [est: 50 samples per 0.1 s]
    fourier_check_dt: 0.002
    # extra dead time of the RSI correction in command cycles (FIFO of received corrections; 0 = none) [1] int [0, 5] [1] [est: robustness test of one extra RSI cycle]
    correction_delay_cycles: 0
    # bound of the deflection compensation per tool axis [x, y] [m] float[] [0, 0.05] 2 elements [m] [est: 2.7x the largest in-plane deflection of the weld posture (1.5 mm gravity sag), below the RSI x-y bound]
    compensation_max: [0.004, 0.004]
    # bound of the deflection compensation rate per tool axis [x, y] [m/s] float[] [0, 1] 2 elements [m/s] [est: 3x the deflection change at the weld start (0.5 mm in 0.3 s), below the RSI x-y rate bound]
    compensation_rate_max: [0.005, 0.005]
    # without a new compensation for this long its target is set to 0 (reached at the rate bound; 0: held for ever, as the RSI correction) [s] float [0, 10] [s] [est: 25 RSI cycles of a 4 ms stream]
    compensation_timeout: 0.1
    # weld program file; a relative path is resolved against the package config/programs [] str any value [est: default scenario of make run]
    program: linear_weld.yaml
    # start the program without the start service [] bool any value [est: scenario runs start at once]
    autostart: true
    # start configuration: the first /motor_states stamped before the cycle, or the q_start parameter [] one of 'motor_states', 'q_start' [est: the plant owns the initial state]
    start_from: motor_states
    # start configuration when start_from = q_start [rad] float[] [-7, 7] 6 elements [rad] [est: weld posture of the description]
    q_start: [0.0, 0.39571749, 0.33675788, 0.0, 0.83832096, 0.0]
