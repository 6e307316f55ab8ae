"""Weld program files: loading, unit conversion at the file boundary, the scenario programs and
the error messages."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from fsw_robot_sim import frames
from fsw_robot_sim.errors import ProgramError
from fsw_robot_sim.program import load_program, program_from_mapping, program_path
from launch_scripts.common.paramspec import load_params_file

REPO = Path(__file__).resolve().parents[1]
PROGRAMS = REPO / 'config' / 'programs'
SCENARIO_PROGRAMS = ('linear_weld', 'circular_weld', 'identification', 'disturbance')

KUKA_TEXT = '''
program: small
units: kuka
base: {x: 100, y: -50, z: 0, a: 90, b: 0, c: 0}
tool: {x: 0, y: 0, z: 800, a: 0, b: 0, c: 0}
motions:
  - PTP: {axes: [10, -80, 100, 0, 50, 0], vel: 40, acc: 50, label: home}
  - PTP: {pos: {x: 0, y: -1700, z: 850, a: 0, b: 0, c: 180}, vel: 30}
  - SET: {spindle: 1500, force_reference: 7000, force_control: true}
  - LIN: {pos: {x: 0, y: -1700, z: 801, a: 0, b: 0, c: 180}, vel: 0.05, acc: 0.5}
  - CIRC: {aux: {x: 100, y: -1800, z: 801}, pos: {x: 0, y: -1900, z: 801, a: 10, b: 0,
           c: 180}, vel_mm_min: 500, acc: 0.05}
  - WAIT: {time: 0.5}
'''

SI_TEXT = '''
program: small
units: si
base: {x: 0.1, y: -0.05, z: 0, a: 1.5707963267948966, b: 0, c: 0}
tool: {x: 0, y: 0, z: 0.8, a: 0, b: 0, c: 0}
motions:
  - PTP: {axes: [0.17453292519943295, -1.3962634015954636, 1.7453292519943295, 0,
                 0.8726646259971648, 0], vel: 40, acc: 50, label: home}
  - PTP: {pos: {x: 0, y: -1.7, z: 0.85, a: 0, b: 0, c: 3.141592653589793}, vel: 30}
  - SET: {spindle: 157.07963267948966, force_reference: 7000, force_control: true}
  - LIN: {pos: {x: 0, y: -1.7, z: 0.801, a: 0, b: 0, c: 3.141592653589793}, vel: 0.05,
          acc: 0.5}
  - CIRC: {aux: {x: 0.1, y: -1.8, z: 0.801}, pos: {x: 0, y: -1.9, z: 0.801,
           a: 0.17453292519943295, b: 0, c: 3.141592653589793}, vel_mm_min: 500, acc: 0.05}
  - WAIT: {time: 0.5}
'''


def _write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_kuka_units_and_si_units_give_the_same_program(tmp_path):
    a = load_program(_write(tmp_path, 'k.yaml', KUKA_TEXT))
    b = load_program(_write(tmp_path, 's.yaml', SI_TEXT))
    assert (a.units, b.units) == ('kuka', 'si')
    assert np.allclose(a.X_WP, b.X_WP, atol=1e-15) and np.allclose(a.X_FT, b.X_FT, atol=1e-15)
    for ma, mb in zip(a.motions, b.motions, strict=True):
        fields = ('kind', 'label', 'vel', 'acc', 'time')
        assert [getattr(ma, f) for f in fields] == [getattr(mb, f) for f in fields]
        for key in ('axes', 'X_WT', 'p_aux'):
            va, vb = getattr(ma, key), getattr(mb, key)
            assert (va is None) == (vb is None)
            if va is not None:
                assert np.allclose(va, vb, rtol=0.0, atol=1e-15)
        assert ma.events.force_reference == mb.events.force_reference
        assert ma.events.force_control == mb.events.force_control
        if ma.events.spindle_speed is not None:
            assert math.isclose(ma.events.spindle_speed, mb.events.spindle_speed, rel_tol=1e-15)


def test_positions_are_given_in_the_program_base_and_stored_in_world(tmp_path):
    prog = load_program(_write(tmp_path, 'k.yaml', KUKA_TEXT))
    lin = prog.motions[3]
    # base: 90 deg about z at (0.1, -0.05): base point (0, -1.7) is world (1.8, -0.05).
    assert np.allclose(lin.X_WT[:3, 3], [1.8, -0.05, 0.801], atol=1e-12)
    assert np.allclose(lin.X_WT[:3, 2], [0.0, 0.0, -1.0], atol=1e-12)
    assert lin.vel == 0.05
    assert prog.motions[4].vel == pytest.approx(500 / 60_000)
    assert prog.motions[0].vel == 0.4 and prog.motions[0].acc == 0.5
    assert prog.motions[2].events.spindle_speed == pytest.approx(1500 * 2 * math.pi / 60)


@pytest.mark.parametrize('name', SCENARIO_PROGRAMS)
def test_scenario_programs_load_with_labels_and_kuka_units(name):
    prog = load_program(program_path(f'{name}.yaml'))
    assert prog.name == name and prog.units == 'kuka'
    labels = [m.label for m in prog.motions]
    assert len(set(labels)) == len(labels)


def test_linear_weld_is_a_whole_weld_at_the_process_plate_height():
    prog = load_program(PROGRAMS / 'linear_weld.yaml')
    proc = load_params_file(REPO / 'config' / 'process_aa6061.yaml', 'fsw_process')
    # Pin tip at the pin length plus the process model's reference shoulder plunge.
    shoulder = proc.get('static_shoulder_depth_ref',
                        proc.get('static_depth_ref', 0.0) - proc['pin_length'])
    assert 0.0 < shoulder < 0.001
    z_weld = proc['plate_top_z'] - proc['pin_length'] - shoulder
    by = {m.label: m for m in prog.motions}
    assert [m.kind for m in prog.motions] == ['PTP', 'SET', 'LIN', 'LIN', 'WAIT', 'SET', 'LIN',
                                              'SET', 'LIN', 'SET']
    assert by['spindle on'].events.spindle_speed == pytest.approx(1500 * 2 * math.pi / 60)
    assert by['force control on'].events.force_reference == 7000.0
    assert by['force control on'].events.force_control is True
    assert by['force control off'].events.force_control is False
    assert by['dwell'].time == 3.0
    weld = by['weld']
    assert weld.X_WT[2, 3] == pytest.approx(z_weld, abs=1e-12)
    assert by['plunge'].X_WT[2, 3] == pytest.approx(z_weld, abs=1e-12)
    assert np.allclose(weld.X_WT[:3, 3], [1.80, 0.15, z_weld])
    assert np.allclose(by['plunge'].X_WT[:3, 3], [1.80, -0.15, z_weld])
    assert weld.vel == pytest.approx(500 / 60_000)
    # Plunge from 1 mm above the plate at 0.3 mm/s: 23 s (5.9 mm of it in the material).
    assert by['plunge'].vel == pytest.approx(0.0003)
    assert np.allclose(weld.X_WT[:3, :3], frames.rot_x(math.pi), atol=1e-12)


def test_circular_weld_circle_has_a_diameter_of_200_mm_about_the_cell_centre():
    prog = load_program(PROGRAMS / 'circular_weld.yaml')
    circs = [m for m in prog.motions if m.kind == 'CIRC']
    assert len(circs) == 2
    pts = [circs[0].p_aux, circs[0].X_WT[:3, 3], circs[1].p_aux, circs[1].X_WT[:3, 3]]
    for p in pts:
        assert math.hypot(p[0] - 1.80, p[1] - 0.0) == pytest.approx(0.100, abs=1e-12)


def test_disturbance_program_has_the_motions_of_the_linear_weld():
    a = load_program(PROGRAMS / 'linear_weld.yaml')
    b = load_program(PROGRAMS / 'disturbance.yaml')
    for ma, mb in zip(a.motions, b.motions, strict=True):
        assert ma.kind == mb.kind and ma.label == mb.label
        if ma.X_WT is not None:
            assert np.array_equal(ma.X_WT, mb.X_WT)


def _doc(*motions, units='kuka'):
    return {'program': 'bad', 'units': units, 'motions': list(motions)}


@pytest.mark.parametrize('doc, message', [
    (_doc({'LIN': {'pos': {'x': 1, 'y': 0, 'z': 0, 'a': 0, 'b': 0, 'c': 0}, 'vel': 0.1,
                   'speed': 3, 'label': 'weld'}}),
     r"segment 0 'weld' \(LIN\): unknown key\(s\) \['speed'\]"),
    (_doc({'WAIT': {'time': 1}},
          {'LIN': {'pos': {'x': 1, 'y': 0, 'z': 0, 'a': 0, 'b': 0, 'c': 0}}}),
     r"segment 1 'LIN 1' \(LIN\): needs a velocity \(vel or vel_mm_min\)"),
    (_doc({'PTP': {'axes': [0, 0, 0, 0, 0, 0], 'vel': 150}}),
     r"segment 0 'PTP 0' \(PTP\): vel \[%\] = 150 is out of range; allowed \(0, 100\]"),
    (_doc({'CIRC': {'pos': {'x': 1, 'y': 0, 'z': 0, 'a': 0, 'b': 0, 'c': 0}, 'vel': 0.1}}),
     r'needs an auxiliary point aux'),
    (_doc({'JUMP': {}}), r"motion 0: unknown motion type 'JUMP'"),
    (_doc({'WAIT': {'time': 1}}, units='inch'), r"units = 'inch' must be 'kuka' or 'si'"),
    (_doc({'LIN': {'pos': {'x': 1, 'y': 0, 'z': 0}, 'vel': 0.1}}),
     r"pos lacks \['a', 'b', 'c'\]"),
    (_doc({'SET': {'force_control': 'yes'}}), r"force_control = 'yes' must be true or false"),
    (_doc({'FOURIER': {'center': [0] * 6, 'period': 10, 'a': [[1, -1]] * 6, 'b': [[0]] * 6}}),
     r'a and b must have the same shape'),
])
def test_malformed_programs_are_refused_naming_the_segment_and_the_key(doc, message):
    with pytest.raises(ProgramError, match=message):
        program_from_mapping(doc)


def test_a_file_error_names_the_file(tmp_path):
    path = _write(tmp_path, 'p.yaml', yaml.safe_dump(_doc({'WAIT': {'time': -1}})))
    with pytest.raises(ProgramError, match=rf"{path}: segment 0 'WAIT 0' \(WAIT\): time \[s\] "
                                           r'= -1 is out of range'):
        load_program(path)
    with pytest.raises(FileNotFoundError, match="program 'nope.yaml' not found; looked in"):
        program_path('nope.yaml')
