"""Environment defaults: what every process of the venv starts with."""

from __future__ import annotations

import json
import os
from pathlib import Path
import subprocess
import sys

import pytest

from launch_scripts.common.paramspec import config_file
from launch_scripts.ros.env import (blas_coretype, NETWORK_SWITCH, network_switch_on, PROFILE,
                                    PROFILE_VARIABLES, restrict_transports)


def test_venv_start_pins_the_same_blas_kernels_as_apply_defaults():
    env = {k: v for k, v in os.environ.items() if k != 'OPENBLAS_CORETYPE'}
    out = subprocess.run([sys.executable, '-c', 'import os; print(os.environ.get('
                          "'OPENBLAS_CORETYPE', 'unset'))"], env=env, capture_output=True,
                         text=True, check=True)
    assert out.stdout.strip() == (blas_coretype() or 'unset')


def test_venv_start_runs_openblas_on_one_thread_as_apply_defaults_does(monkeypatch):
    # Without it numpy's and scipy's OpenBLAS each start a pool thread, and the live runner
    # execs its node processes instead of forking them (runners.forked.fork_allowed).
    env = {k: v for k, v in os.environ.items() if k != 'OPENBLAS_NUM_THREADS'}
    code = ('import os, numpy, scipy.linalg; print(os.environ.get("OPENBLAS_NUM_THREADS"), '
            'len(os.listdir("/proc/self/task")))')
    out = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True, text=True,
                         check=True)
    assert out.stdout.split() == ['1', '1']
    monkeypatch.delenv('OPENBLAS_NUM_THREADS', raising=False)
    from launch_scripts.ros.env import apply_defaults
    apply_defaults()
    assert os.environ['OPENBLAS_NUM_THREADS'] == '1'


def _profile_env(**extra):
    env = {k: v for k, v in os.environ.items()
           if k not in PROFILE_VARIABLES and k != NETWORK_SWITCH}
    env.update(extra)
    out = subprocess.run([sys.executable, '-c', 'import json, os; print(json.dumps({k: os.'
                          f'environ.get(k) for k in {PROFILE_VARIABLES!r}}}))'], env=env,
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def test_venv_start_names_the_same_transport_profile_as_apply_defaults(monkeypatch):
    for v in PROFILE_VARIABLES + (NETWORK_SWITCH,):
        monkeypatch.delenv(v, raising=False)
    ours = restrict_transports()
    assert ours is not None and Path(ours).read_bytes() == config_file(PROFILE).read_bytes()
    assert all(os.environ[v] == ours for v in PROFILE_VARIABLES)
    started = _profile_env()
    assert len(set(started.values())) == 1
    venv_copy = Path(started[PROFILE_VARIABLES[0]])
    assert venv_copy.name == Path(PROFILE).name
    assert venv_copy.read_bytes() == Path(ours).read_bytes()   # the install is current


def test_the_network_switch_leaves_the_profile_out_even_when_a_parent_set_it(monkeypatch):
    for value in ('1', 'true', 'YES', 'on'):
        assert _profile_env(**{NETWORK_SWITCH: value}) == dict.fromkeys(PROFILE_VARIABLES)
    inherited = str(config_file(PROFILE))
    assert _profile_env(**{NETWORK_SWITCH: '1', PROFILE_VARIABLES[0]: inherited}) == \
        dict.fromkeys(PROFILE_VARIABLES)
    monkeypatch.setenv(NETWORK_SWITCH, '1')
    monkeypatch.setenv(PROFILE_VARIABLES[0], inherited)
    monkeypatch.delenv(PROFILE_VARIABLES[1], raising=False)
    assert restrict_transports() is None and PROFILE_VARIABLES[0] not in os.environ
    assert network_switch_on()
    monkeypatch.setenv(NETWORK_SWITCH, '0')
    assert not network_switch_on() and restrict_transports() == inherited


def test_a_profiles_file_of_the_users_own_is_left_alone(monkeypatch, tmp_path):
    mine = str(tmp_path / 'my_profile.xml')
    assert _profile_env(**{PROFILE_VARIABLES[1]: mine}) == {PROFILE_VARIABLES[0]: None,
                                                            PROFILE_VARIABLES[1]: mine}
    for v in PROFILE_VARIABLES + (NETWORK_SWITCH,):
        monkeypatch.delenv(v, raising=False)
    monkeypatch.setenv(PROFILE_VARIABLES[0], mine)
    assert restrict_transports() is None
    assert os.environ[PROFILE_VARIABLES[0]] == mine and PROFILE_VARIABLES[1] not in os.environ


def test_a_missing_profile_is_an_error_not_an_open_graph(monkeypatch):
    import launch_scripts.ros.env as env
    for v in PROFILE_VARIABLES + (NETWORK_SWITCH,):
        monkeypatch.delenv(v, raising=False)
    monkeypatch.setattr(env, 'PROFILE', 'dds/not_installed.xml')
    with pytest.raises(RuntimeError, match='not_installed.xml.*FSW_CELL_ROS_NETWORK=1'):
        env.restrict_transports()
