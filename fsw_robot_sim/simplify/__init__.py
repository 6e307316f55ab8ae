"""Simplification of the symbolic dynamic model by interval analysis (thesis §3.4–3.5, App. B).

One responsibility per module:

- :mod:`.bounds`: the domain of joint states (:class:`Domain`; workspace and trajectory boxes)
  and the interval bounds of the symbolic terms over it (:func:`term_intervals`);
- :mod:`.algorithm`: the simplification (:func:`simplify` with :class:`SimplifyParams`, the
  first pass per element and the torque-level pass) and its result (:class:`Simplified`,
  written by :func:`save`);
- :mod:`.model`: the simplified model (:class:`Dynamics`, :func:`simplified_dynamics` loading a
  saved file), the sampled check of the predicted bounds, the evaluation indexes and the
  definiteness check of the link-side inertia;
- :mod:`.trajectories`: the evaluation trajectories (:func:`program_trajectory`: a program as
  the trajectory generator core runs it);
- :mod:`.reporting`: the torque analysis along a trajectory and the report (tables, JSON,
  markdown, plot) over given trajectories.

``fsw-cell simplify`` (``launch_scripts.app.simplify_cli``) loads the scenarios' trajectories
and writes the report. The names below are re-exported from those modules.
"""

from __future__ import annotations

from fsw_robot_sim.simplify.algorithm import (
    config_file, ElementReport, FORMAT, save, Simplified, simplify, SimplifyParams, torque_rows)
from fsw_robot_sim.simplify.bounds import (
    Domain, interval_sum, joint_groups, term_intervals, trajectory_domain, workspace_domain)
from fsw_robot_sim.simplify.model import (
    check_bounds, Dynamics, element_values, full_dynamics, indexes, link_inertia_check,
    mass_matrices, simplified_dynamics, simplified_terms)
from fsw_robot_sim.simplify.reporting import (
    call_time, kt_kp_table, link_inertia_sentence, pinocchio_torques, report, torque_analysis)
from fsw_robot_sim.simplify.trajectories import program_trajectory, SCENARIOS, Trajectory

__all__ = [
    'call_time', 'check_bounds', 'config_file', 'Domain', 'Dynamics', 'element_values',
    'ElementReport', 'FORMAT', 'full_dynamics', 'indexes', 'interval_sum', 'joint_groups',
    'kt_kp_table', 'link_inertia_check', 'link_inertia_sentence', 'mass_matrices',
    'pinocchio_torques', 'program_trajectory', 'report', 'save', 'SCENARIOS', 'Simplified',
    'simplified_dynamics', 'simplified_terms', 'simplify', 'SimplifyParams', 'term_intervals',
    'torque_analysis', 'torque_rows', 'Trajectory', 'trajectory_domain', 'workspace_domain']
