# Monte Carlo over the force controller's uncertainty box, in the cell: does the designed RST
# stay stable and within its specifications for every plant of the box, and how does the naive
# Ziegler-Nichols PI baseline do on the same plants? `fsw-cell sweep robustness`.
#
# The box (config/force_controller.yaml, fsw_force_controller/loop_model.py) and the cell
# parameters that realise each axis, drawn the way the design's own Monte Carlo draws them
# (log-uniform stiffnesses, uniform damping and dead time):
# - process stiffness k_d in [1.75, 7] MN/m (x0.5..x2 the nominal 3.5 MN/m): the nonlinear
#   axial-force model's shoulder force K_sh = 538 N at the reference plunge s_ref scaled by x,
#   F_L = 6462 N lowered by the same amount, so dF/d(depth) scales by x at every plunge while
#   the force at s_ref stays 7 kN (F_L + K_sh = 7000 N; config/process_aa6061.yaml);
# - process damping c_d in [3e4, 3e5] N*s/m: the nonlinear model's rate coefficient nl_damping;
# - robot TCP stiffness k_r in [1, 5] N/um: every joint stiffness scaled by x in
#   [1/3.15, 5/3.15] (the TCP stiffness along the tool axis is proportional to the joint
#   stiffnesses; nominal 3.15 N/um);
# - dead time in [4, 12] ms: the cell's own correction-to-motion dead time (the generator
#   applies a correction one RSI cycle after it is computed, the plant's servo over the
#   following 4 ms exchange) stands for the design's nominal 8 ms; one extra RSI cycle of
#   correction delay (trajectory_generator.correction_delay_cycles) for the upper corner. The
#   lower corner (4 ms) cannot be realised: the cell cannot be made faster than it is.
# - robot bandwidth: not drawn; it follows from the servo and the joint stiffness (a softer
#   robot is also a slower one), so the stiffness draws move it too.
#
# Two settings differ from short_weld so that the corners of the box can be run at all:
# - the plunge is programmed 0.3 mm shallower (5.6 mm): the softest robot sags further under
#   its own weight and, in position control, sinks deeper as the material softens in the
#   dwell; at 5.9 mm it plunges through the 6 mm plate before force control starts;
# - the plant extrapolates the process wrench between the 4 ms process messages with the
#   contact's stiffness and damping (robot_plant.coupling: stiffness_damping); with the
#   stiffness alone, the discrete coupling is unstable above c_d ~ 2e5 N*s/m (a 125 Hz force
#   oscillation between 0.3 and 12 kN during the plunge trips the force limit).
#
# Within spec (summary.json metrics of the force-controlled part of the run):
# - force_error_rms_filtered <= 70 N: the 5 Hz low-passed force error RMS from 1 s after
#   enable, 1 % of the 7 kN reference (the steady-state error specification); a limit cycle
#   or a drift shows here;
# - settling_time <= 0.6 s: the design's settling time (here on the +-5 % band);
# - step_overshoot <= 0.05: the design's overshoot, beyond the reference on the side away from
#   the force at enable (`overshoot` also counts a force that starts above the reference);
# - and a run verdict (summary.json status) of ok where the run reports one.
name: robustness
description: Monte Carlo over the force-loop uncertainty box, designed RST vs naive PI
scenario: short_weld
duration: 13.0            # force control from ~7.9 s: 5 s of regulation
seed: 2026
fixed:
  program.plunge_depth: 5.6
  robot_plant.coupling: stiffness_damping
grid:
  force_controller.law: [robust, pi]
random:
  process_stiffness:
    dist: log_uniform
    lo: 0.5
    hi: 2.0
    set:
      fsw_process.nl_shoulder_force_ref: {a: 538.0}
      fsw_process.nl_force_shoulder_contact: {a: -538.0, b: 7000.0}
  fsw_process.nl_damping: {dist: uniform, lo: 3.0e4, hi: 3.0e5}
  robot_plant.joint_stiffness: {dist: log_uniform, lo: 0.31746, hi: 1.5873, relative: true}
  trajectory_generator.correction_delay_cycles: {dist: choice, values: [0, 1]}
draws: 40
metrics: [force_error_rms_filtered, settling_time, step_overshoot, force_error_rms,
          force_error_max, overshoot]
within_spec:
  force_error_rms_filtered: {max: 70.0}
  settling_time: {max: 0.6}
  step_overshoot: {max: 0.05}
