# The 16 realisable corners of the force controller's uncertainty box (the dead time's lower
# corner cannot be realised in the cell), designed RST and naive PI: 32 runs. The mapping of
# each axis to the cell's parameters, the two settings that differ from short_weld and the
# within-spec limits are those of robustness.yaml.
name: robustness_corners
description: corners of the force-loop uncertainty box, designed RST vs naive PI
scenario: short_weld
duration: 13.0
fixed:
  program.plunge_depth: 5.6
  robot_plant.coupling: stiffness_damping
grid:
  force_controller.law: [robust, pi]
  process_stiffness:
    values: [0.5, 2.0]
    set:
      fsw_process.nl_shoulder_force_ref: {a: 538.0}
      fsw_process.nl_force_shoulder_contact: {a: -538.0, b: 7000.0}
  fsw_process.nl_damping: [3.0e4, 3.0e5]
  robot_plant.joint_stiffness: {values: [0.31746, 1.5873], relative: true}
  trajectory_generator.correction_delay_cycles: [0, 1]
metrics: [force_error_rms_filtered, settling_time, step_overshoot, force_error_rms,
          force_error_max, overshoot]
within_spec:
  force_error_rms_filtered: {max: 70.0}
  settling_time: {max: 0.6}
  step_overshoot: {max: 0.05}
