"""Offline deflection compensation: the predicted process wrench, the pre-deformed program
(timeline, continuity, round trip through its file), the prediction against a direct run of the
short weld, the lateral deviation the compensated program leaves, and the CLI."""

from __future__ import annotations

from dataclasses import replace
import json

import numpy as np
import pytest
import yaml

from fsw_process_model.process import kernel_arrays
from fsw_process_model.process_kernel import torque_arm
from fsw_robot_sim.compensate import lateral_vertical, plan_compensation, weld_samples
from fsw_robot_sim.program import load_program
from fsw_robot_sim.program_check import check_program
from fsw_robot_sim.structure import catalogue_overrides
from launch_scripts.app.cli import main as cli_main
from launch_scripts.app.compensation import compensate_program, program_text
from launch_scripts.common.paramspec import load_yaml
from launch_scripts.graph.scenario import load_scenario
from launch_scripts.runners.direct import DirectGraph


# The planner against the robot it models (the catalogue robot, without the counterbalance and
# link/bearing compliance the integrator does not know): its own figures. Against the richer
# plant: bench/bench_compensation.py, fsw-cell validate (cases 1 and 10).
SC = load_scenario('short_weld').with_overrides(catalogue_overrides())
ROBOT, PP = SC.build('robot_plant')[:2]
_, TP, _ = SC.build('trajectory_generator')[:3]
XP = SC.build('fsw_process')[0]
Q0 = np.array(PP.initial_q)


@pytest.fixture(scope='module')
def plan():
    return plan_compensation(ROBOT, TP, XP, load_yaml(SC.program), Q0, source='short_weld.yaml')


def _direct_run(program=None):
    """Short weld in the direct cell: (t, p_WT) of every exchange [s, m]."""
    params = {k: dict(v) for k, v in SC.params.items()}
    if program is not None:
        params['trajectory_generator']['program'] = str(program)
    cell = DirectGraph(params)
    proc = cell.block('fsw_process')
    cell.start()
    t, p, f = [], [], []
    for _ in range(int(round(SC.duration / PP.exchange_period))):
        o = cell.step()
        t.append(cell.t_ns * 1e-9)
        p.append(o.p_WT)
        f.append(proc.last_axial_force)
    return np.array(t), np.array(p), np.array(f)


def _lateral(plan, t_run, p_run):
    """Simulated and predicted lateral deviation [m] at the weld samples of the prediction."""
    pr = plan.prediction
    ws = weld_samples(pr)
    t = pr.t[ws] + 0.004  # the direct cell starts the program at its second exchange
    sim = np.column_stack([np.interp(t, t_run, p_run[:, j]) for j in range(3)])
    lat_sim, _ = lateral_vertical(pr.p_prog[ws], pr.v_prog[ws], sim - pr.p_prog[ws])
    lat_pred, _ = lateral_vertical(pr.p_prog[ws], pr.v_prog[ws],
                                   (pr.p_actual - pr.p_prog)[ws])
    return lat_sim, lat_pred


@pytest.fixture(scope='module')
def runs(plan, tmp_path_factory):
    path = tmp_path_factory.mktemp('comp') / 'short_weld_compensated.yaml'
    path.write_text(program_text(plan, source='short_weld.yaml', scenario='short_weld'))
    return _direct_run(), _direct_run(path)


@pytest.mark.slow
def test_weld_wrench_is_the_process_model_at_the_force_reference(plan):
    pr = plan.prediction
    ws = weld_samples(pr)
    F = pr.F_T_T[ws][-10:]
    assert np.allclose(F[:, 2], -7000.0, rtol=0.0, atol=0.5)
    # Travel along +y world is -y in the tool (tool z down, x along world x): traverse force
    # against it, lateral force along z_T x u, spindle torque against the rotation.
    assert np.allclose(F[:, 1], XP.traverse_force_ratio * 7000.0, rtol=1e-3)
    assert np.allclose(F[:, 0], XP.lateral_force_ratio * 7000.0, rtol=1e-3)
    assert np.allclose(F[:, 5], -torque_arm(kernel_arrays(XP)[0]) * 7000.0, rtol=1e-6)


def test_compensated_program_keeps_the_timeline_and_offsets_every_cart_motion(plan):
    nominal = check_program(ROBOT, load_program(SC.program), TP, Q0)
    assert [(s.kind, s.t0, s.duration) for s in plan.planned.segments] == \
        [(s.kind, s.t0, s.duration) for s in nominal.segments]
    carts = [s for s in plan.planned.segments if s.kind == 'cart']
    assert carts and all(s.offset is not None for s in carts)
    assert max(s.v_ratio for s in plan.planned.segments) <= 1.0
    assert max(s.a_ratio for s in plan.planned.segments) <= 1.0
    assert plan.summary['station_fit_error'] < 1e-6


def test_written_program_loads_back_with_the_planned_offsets(plan, tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text(program_text(plan, source='short_weld.yaml', scenario='short_weld'))
    assert path.read_text().startswith('# short_weld.yaml pre-compensated')
    again = check_program(ROBOT, load_program(path), TP, Q0)
    for a, b in zip(again.segments, plan.planned.segments, strict=True):
        assert (a.offset is None) == (b.offset is None)
        if a.offset is not None:
            for u in np.linspace(0.0, 1.0, 41):
                assert np.array_equal(a.offset(float(u))[0], b.offset(float(u))[0])


def test_offsets_cancel_the_predicted_in_plane_deflection_over_the_weld(plan):
    s = plan.summary
    print(f"predicted lateral RMS {s['lateral_rms'] * 1e3:.4f} mm, left "
          f"{s['lateral_rms_compensated'] * 1e3:.4f} mm")
    assert s['lateral_rms'] > 5e-4
    assert s['lateral_rms_compensated'] < 0.01 * s['lateral_rms']
    assert s['lateral_max_compensated'] < 0.1 * s['lateral_max']


@pytest.mark.slow
def test_prediction_matches_the_simulated_lateral_deviation_within_10_percent(plan, runs):
    (t, p, _), _ = runs
    lat_sim, lat_pred = _lateral(plan, t, p)
    pr = plan.prediction
    tw = pr.t[weld_samples(pr)]
    # The twin has no in-plane dynamics: the material holds the pin sideways through the quick
    # plunge and the 1 s dwell, and the robot's in-plane deflection catches up within 0.5 s of
    # the weld start (the twin puts it there at once).
    for skip, bound in ((0.0, 0.25), (0.5, 0.10)):
        m = tw - tw[0] >= skip
        err = np.sqrt(np.mean((lat_pred[m] - lat_sim[m]) ** 2)) / np.sqrt(np.mean(lat_sim[m] ** 2))
        print(f'from {skip} s: lateral RMS simulated {np.sqrt(np.mean(lat_sim[m] ** 2)) * 1e3:.4f}'
              f' mm, predicted {np.sqrt(np.mean(lat_pred[m] ** 2)) * 1e3:.4f} mm, difference '
              f'{100 * err:.2f} %')
        assert err < bound


@pytest.mark.slow
def test_offline_compensation_cuts_the_lateral_deviation_by_90_percent_at_the_same_force(
        plan, runs):
    (t0, p0, f0), (t1, p1, f1) = runs
    lat0, _ = _lateral(plan, t0, p0)
    lat1, _ = _lateral(plan, t1, p1)
    r0, r1 = np.sqrt(np.mean(lat0 ** 2)), np.sqrt(np.mean(lat1 ** 2))
    print(f'simulated lateral RMS {r0 * 1e3:.4f} mm uncompensated, {r1 * 1e3:.4f} mm '
          f'compensated ({100 * (1 - r1 / r0):.1f} % less)')
    assert r1 < 0.1 * r0
    pr = plan.prediction
    ws = weld_samples(pr)
    weld = (t0 >= pr.t[ws][0] + 1.0) & (t0 <= pr.t[ws][-1])
    e0 = np.sqrt(np.mean((f0[weld] - 7000.0) ** 2))
    e1 = np.sqrt(np.mean((f1[weld] - 7000.0) ** 2))
    print(f'axial force error RMS over the weld: {e0:.1f} N uncompensated, {e1:.1f} N')
    assert e1 < e0 + 0.01 * 7000.0


def test_an_already_compensated_program_is_refused(plan):
    with pytest.raises(ValueError, match=r"segment 2 'approach surface' \(LIN\): the program "
                                         'is compensated already'):
        plan_compensation(ROBOT, TP, XP, plan.document, Q0)


@pytest.mark.slow
def test_cli_writes_the_program_and_a_softer_robot_predicts_more_deflection(
        plan, tmp_path, capsys):
    out = tmp_path / 'c.yaml'
    soft = [0.7 * k for k in ROBOT.joint_stiffness]
    assert cli_main(['compensate', 'short_weld.yaml', '-o', str(out), '--json', '-p',
                     f'robot_plant.joint_stiffness:={soft}']) == 0
    softer = json.loads(capsys.readouterr().out)
    assert softer['scenario'] == 'short_weld' and softer['out'] == str(out)
    assert yaml.safe_load(out.read_text())['program'] == 'short_weld'
    # The command plans with the integrator's model: the (softer) description and what the
    # compensator's params say identification found.
    lib = compensate_program('short_weld.yaml', overrides=[f'robot_plant.joint_stiffness:={soft}'],
                             out=tmp_path / 'lib.yaml')
    assert out.read_bytes() == lib.out.read_bytes()
    assert softer['lateral_rms'] == lib.plan.summary['lateral_rms']
    # Every joint deflection term goes with 1/K (gravity stiffness aside): 1/0.7 times the
    # lateral with nothing identified.
    alone = plan_compensation(replace(ROBOT, joint_stiffness=tuple(soft)), TP, XP,
                              load_yaml(SC.program), Q0, source='short_weld.yaml')
    ratio = alone.summary['lateral_rms'] / plan.summary['lateral_rms']
    assert ratio == pytest.approx(1 / 0.7, rel=0.01)
    assert cli_main(['compensate', 'nope.yaml']) == 2
    assert "program 'nope.yaml' not found" in capsys.readouterr().err
