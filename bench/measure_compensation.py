"""Deflection compensation measured in direct runs: JSON out, one object per run.

    python bench/measure_compensation.py [RUN ...] [--out DIR]

A RUN is ``scenario:mode[:stiffness[:tau]]`` with mode ``none`` (as programmed), ``offline`` (the
program pre-deformed by ``fsw-cell compensate`` for the nominal robot), ``online`` (the online
compensator with its default estimator, the motor-vs-link observer), ``online_compliance`` (its
compliance-model estimator), ``both`` (offline program plus the online compensator on the
residual) and ``both_compliance``; ``stiffness`` scales the
plant's joint stiffness (the compensators keep assuming the nominal one), e.g.
``linear_weld:offline:0.7``, and ``tau`` sets the online compensator's filter time constant [s]
(``linear_weld:both:1:0.5``). Default: the linear and circular welds without and with offline
compensation.

Figures per run (the run report's definitions, over the process's weld phase): lateral
deviation max and RMS, vertical deviation max, filtered force error RMS; for ``none`` also the
planner's predicted lateral deviation against the simulated one (RMS of the difference over the
RMS of the simulated). The online compensator runs at the RSI cycle on the plant's outputs with
the stamp rule of the graph (used by the trajectory generator one cycle later). Long: ~15-40 s
of wall time per run; not part of ``make bench``.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
import json
from pathlib import Path
import sys
import tempfile
import time
from typing import Any

import numpy as np

from fsw_robot_sim import frames
from fsw_robot_sim.compensate import lateral_vertical, weld_samples
from fsw_robot_sim.deflection import compensator_init, compensator_step, CompensatorParams
from fsw_robot_sim.trajectory import trajectory_step
from launch_scripts.app.compensation import compensate_program
from launch_scripts.app.report import _window, load_run, path_deviation, summarize
from launch_scripts.bags.catalogue import TOPICS
from launch_scripts.bags.writer import BagWriter
from launch_scripts.common import cdr
from launch_scripts.graph.direct import _Held, _newest_before, DirectCell, JointCommand
from launch_scripts.graph.scenario import load_scenario

RECORDED = ('/fsw/wrench', '/fsw/force_reference', '/fsw/plunge_depth', '/tcp_pose',
            '/tcp_pose_programmed', '/fsw/phase', '/fsw/force_control_enable',
            '/rsi/correction', '/ft_sensor/wrench')
MODES = ('none', 'offline', 'online', 'online_compliance', 'both', 'both_compliance')


class CompensatedCell(DirectCell):
    """The direct cell with the online compensator between plant and trajectory generator."""

    def __init__(self, params: dict[str, dict[str, Any]], writer: BagWriter | None,
                 comp: CompensatorParams | None, robot_assumed: Any) -> None:
        super().__init__(params, writer)
        self.comp_params = comp
        self.comp_state = None if comp is None else compensator_init(robot_assumed, comp)
        self.comp: list[_Held] = []
        self.comp_used = -1
        self.offset: list[_Held] = []
        self.p_prog_last: Any = None

    def _controller(self, o: Any) -> None:
        super()._controller(o)
        ns = self.t_ns
        if self.comp_params is None or ns % self.rsi_ns != 0:
            return
        prog = _newest_before(self.offset, ns)
        offset, travel = (None, None) if prog is None else prog
        out, self.comp_state = compensator_step(
            self.comp_params, self.comp_state, t=ns * 1e-9, F_S_S=o.F_S_S, q=o.q,
            q_motor=o.theta, offset_T=offset, travel_T=travel, dt=self.rsi_ns * 1e-9)
        self.comp.append(_Held(ns, out.correction_T[:2].copy()))

    def _trajectory(self) -> None:
        # DirectCell._trajectory with the compensation input (a new value once per stamp).
        ns = self.t_ns
        corr = _newest_before(self.corr, ns)
        q_motor = _newest_before(self.motor, ns)
        if self.traj is None:
            if q_motor is None:
                return
            self._plan(q_motor)
        assert self.traj is not None
        k = None
        held = [h for h in self.comp if h.ns < ns]
        if held and held[-1].ns != self.comp_used:
            self.comp_used, k = held[-1].ns, held[-1].value
            self.comp = self.comp[-2:]
        out, self.traj = trajectory_step(self.traj_robot, self.tp, self.traj, t=ns * 1e-9,
                                         correction_T=corr, q_motor=q_motor,
                                         compensation_T=k)
        if out.q_cmd is None or out.v_cmd is None:
            return
        # The generator's pre-deformation and programmed travel (tool frame) for the compensator.
        assert out.p_WT_prog is not None and out.quat_WT_prog is not None
        R = frames.rot_from_quat(out.quat_WT_prog)
        travel = R.T @ ((out.p_WT_prog - self.p_prog_last) / (self.tp.rsi_period)) \
            if self.p_prog_last is not None else np.zeros(3)
        self.p_prog_last = out.p_WT_prog.copy()
        self.offset.append(_Held(ns, (np.zeros(2) if out.offset_T is None
                                      else out.offset_T[:2].copy(), travel)))
        if '/joint_command' in self._traj_topics:
            self._out('/joint_command', ns, self._js.pack(ns, out.q_cmd, out.v_cmd, ()))
        if '/tcp_pose_programmed' in self._traj_topics:
            assert out.p_WT_prog is not None and out.quat_WT_prog is not None
            self._out('/tcp_pose_programmed', ns, self._pose_w.pack(
                ns, out.p_WT_prog.tolist() + out.quat_WT_prog.tolist()))
        if self.cmd is None or ns > self.cmd[0]:
            self.cmd = (ns, JointCommand(t=ns * 1e-9, q=out.q_cmd.copy(), v=out.v_cmd.copy()))
        if out.spindle_speed is not None:
            value = float(out.spindle_speed)
            if self._recorded('/fsw/spindle_speed'):
                self._out('/fsw/spindle_speed', ns, cdr.float64(value))
            self.spindle.append(_Held(ns, value))
        if out.force_reference is not None:
            value = float(out.force_reference)
            if self._recorded('/fsw/force_reference'):
                self._out('/fsw/force_reference', ns, cdr.float64(value))
            self.ctrl_events['ref'].append(_Held(ns, value))
        if out.force_control is not None:
            on = bool(out.force_control)
            if self._recorded('/fsw/force_control_enable'):
                self._out('/fsw/force_control_enable', ns, cdr.boolean(on))
            self.ctrl_events['enable'].append(_Held(ns, on))


def _figures(bag: Path) -> dict[str, Any]:
    run = load_run(bag)
    s = summarize(run)
    w0, w1 = _window(run, 'weld')
    lat, vert = path_deviation(run, w0, w1)
    return {'lateral_max': float(np.max(np.abs(lat))),
            'lateral_rms': float(np.sqrt(np.mean(lat ** 2))),
            'vertical_max': float(np.max(np.abs(vert))),
            'vertical_rms': float(np.sqrt(np.mean(vert ** 2))),
            'force_error_rms_filtered': s['force_error_rms_filtered'],
            'force_error_rms': s['force_error_rms'], 'weld_window': [w0, w1]}


def _prediction_error(bag: Path, plan: Any) -> dict[str, float]:
    """Planner's predicted lateral deviation vs the simulated one (uncompensated run)."""
    run = load_run(bag)
    w0, w1 = _window(run, 'weld')
    lat, _ = path_deviation(run, w0, w1)
    tp, _ = run['pose']
    tq, _ = run['programmed']
    t = tp[(tp >= max(w0, tq[0])) & (tp < min(w1, tq[-1]))]
    pr = plan.prediction
    ws = weld_samples(pr)
    plat, _ = lateral_vertical(pr.p_prog[ws], pr.v_prog[ws], (pr.p_actual - pr.p_prog)[ws])
    tt = pr.t[ws] + tq[0]  # the program starts at the first programmed pose
    m = (tt >= t[0]) & (tt <= t[-1])
    sim = np.interp(tt[m], t, lat)
    err = plat[m] - sim
    return {'predicted_lateral_rms': float(np.sqrt(np.mean(plat[m] ** 2))),
            'simulated_lateral_rms': float(np.sqrt(np.mean(sim ** 2))),
            'prediction_error_rms': float(np.sqrt(np.mean(err ** 2))),
            'prediction_error_rel': float(np.sqrt(np.mean(err ** 2))
                                          / np.sqrt(np.mean(sim ** 2)))}


def measure(spec: str, out_dir: Path) -> dict[str, Any]:
    """One run (module docstring) and its figures."""
    parts = spec.split(':')
    name, mode = parts[0], parts[1]
    scale = float(parts[2]) if len(parts) > 2 else 1.0
    tau = float(parts[3]) if len(parts) > 3 else None
    if mode not in MODES:
        raise ValueError(f'mode {mode!r} is not one of {MODES}')
    sc = load_scenario(name)
    params = {k: dict(v) for k, v in sc.params.items()}
    from fsw_robot_sim.description import RobotParams
    from launch_scripts.common.paramspec import build_many
    robot_assumed = build_many((RobotParams,), {k: v for k, v in params['robot_plant'].items()
                                                if k in RobotParams.__dataclass_fields__})[0]
    plan = None
    if mode in ('none', 'offline', 'both', 'both_compliance'):
        run = compensate_program(sc.program, scenario=name,
                                 out=out_dir / f'{name}_compensated.yaml')
        plan = run.plan
        if mode != 'none':
            params['trajectory_generator']['program'] = str(run.out)
    if scale != 1.0:
        params['robot_plant']['joint_stiffness'] = [k * scale
                                                    for k in robot_assumed.joint_stiffness]
    comp = None
    if mode in ('online_compliance', 'both_compliance'):
        comp = CompensatorParams(estimator='compliance')
    elif mode in ('online', 'both'):
        comp = CompensatorParams()
    if comp is not None and tau is not None:
        comp = replace(comp, filter_time_constant=tau)
    bag = out_dir / spec.replace(':', '_')
    writer = BagWriter(bag, {t: TOPICS[t] for t in RECORDED})
    t0 = time.perf_counter()
    try:
        cell = CompensatedCell(params, writer, comp, robot_assumed)
        cell.start()
        for _ in range(int(round(sc.duration / cell.pp.exchange_period))):
            cell.step()
    finally:
        writer.close()
    out: dict[str, Any] = {'run': spec, 'wall_time': time.perf_counter() - t0,
                           **_figures(bag)}
    if plan is not None and mode == 'none':
        out.update(_prediction_error(bag, plan))
        out['planned'] = {k: v for k, v in plan.summary.items() if isinstance(v, float)}
    if cell.comp_state is not None:
        out['compensator_counters'] = dict(cell.comp_state.counters)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('runs', nargs='*', default=['linear_weld:none', 'linear_weld:offline',
                                                'circular_weld:none', 'circular_weld:offline'])
    ap.add_argument('--out', default=None, help='folder for bags and programs (default temp)')
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        out_dir = Path(args.out) if args.out else Path(tmp)
        out_dir.mkdir(parents=True, exist_ok=True)
        for spec in args.runs:
            print(json.dumps(measure(spec, out_dir)), flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
