"""Files that go wrong: a disk that refuses the run's output, binary or ill-typed scenario,
params and program files, a recorder told to overwrite a bag. Each is one line naming the file
(and the key), and a run that could not write its output is a failed run, never a success."""

from __future__ import annotations

import json
import os
from pathlib import Path
import resource
import signal
import subprocess
import sys

import pytest

from launch_scripts.bags.reader import bag_info
from launch_scripts.bags.reindex import reindex
from launch_scripts.common.errors import ScenarioError
from launch_scripts.graph.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
SHORT_WELD = ROOT / 'config' / 'scenarios' / 'short_weld.yaml'


def _cli(*args, cwd, limit_bytes=None):
    def limit():
        # Writes beyond this size fail with EFBIG, as on a full disk (the signal the kernel
        # sends first is ignored, as a process that handles its errors would).
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit_bytes, limit_bytes))
    return subprocess.run([sys.executable, '-m', 'launch_scripts.app.cli', *args],
                          capture_output=True, text=True, cwd=cwd, timeout=300,
                          env=dict(os.environ, PYTHONPATH=str(ROOT)),
                          preexec_fn=limit if limit_bytes else None)


@pytest.mark.slow
def test_a_run_whose_bag_cannot_be_written_fails_naming_the_file_and_leaves_nothing_half_written(
        tmp_path):
    out = tmp_path / 'run'
    r = _cli('run', 'short_weld', '--mode', 'direct', '--no-report', '-q', '--out', str(out),
             cwd=tmp_path, limit_bytes=2_000_000)
    assert r.returncode == 1, r.stdout + r.stderr
    last = r.stderr.strip().splitlines()[-1]
    assert last.startswith('status: failed') and 'could not write its output' in last, last
    assert str(out / 'bag' / 'bag.mcap') in last and 'fsw-cell reindex' in last
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['status'] == 'failed' and str(out / 'bag') in summary['reasons'][0]
    json.loads((out / 'node_stats.json').read_text())
    assert not list(out.rglob('*.tmp'))
    # The bag ends with its last whole chunk: reindex recovers it.
    with pytest.raises(ValueError, match='reindex'):
        bag_info(out / 'bag')
    reindex(out / 'bag')
    assert sum(t.count for t in bag_info(out / 'bag').topics) > 1000


@pytest.mark.slow
def test_a_run_that_cannot_write_its_parameters_fails_naming_the_file(tmp_path):
    out = tmp_path / 'run'
    r = _cli('run', 'short_weld', '--mode', 'direct', '--no-report', '-q', '--out', str(out),
             cwd=tmp_path, limit_bytes=1000)
    assert r.returncode == 1, r.stdout + r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and str(out / 'parameters.yaml') in lines[0], r.stderr
    assert not list(out.rglob('*.tmp'))


def _scenario(tmp_path, text):
    path = tmp_path / 'sc.yaml'
    path.write_text(SHORT_WELD.read_text() + text)
    return path


@pytest.mark.parametrize('extra,text', [
    ('params_files: force_controller_12ms.yaml\n',
     "'params_files' = 'force_controller_12ms.yaml' must be a list of file names"),
    ('nodes: deflection_compensator\n', "'nodes' = 'deflection_compensator' must be a list"),
    ('force_error_tolerance: lots\n', "'force_error_tolerance' = 'lots' is not a number"),
    ('force_error_tolerance: -1\n', "'force_error_tolerance' = -1 is out of range"),
])
def test_an_ill_typed_scenario_key_is_refused_naming_file_and_key(tmp_path, extra, text):
    path = _scenario(tmp_path, extra)
    with pytest.raises(ScenarioError) as exc:
        load_scenario(path)
    assert str(exc.value).startswith(str(path)) and text in str(exc.value)


def test_an_ill_typed_scenario_duration_and_overrides_are_refused(tmp_path):
    path = tmp_path / 'sc.yaml'
    text = SHORT_WELD.read_text()
    path.write_text(text.replace('duration: 17.0', 'duration: long'))
    with pytest.raises(ScenarioError, match="'duration' = 'long' is not a number"):
        load_scenario(path)
    path.write_text(text + 'overrides2: 1\n')
    with pytest.raises(ScenarioError, match='unknown key'):
        load_scenario(path)


@pytest.mark.slow
@pytest.mark.parametrize('kind', ['scenario', 'params', 'program'])
def test_a_binary_file_is_one_line_naming_it(tmp_path, kind):
    junk = bytes(range(256)) * 4
    if kind == 'scenario':
        target = tmp_path / 'junk.yaml'
        target.write_bytes(junk)
        args = ['run', str(target)]
    elif kind == 'params':
        target = tmp_path / 'junk_params.yaml'
        target.write_bytes(junk)
        sc = tmp_path / 'sc.yaml'
        # params_files resolve against config/: a path outside is given absolute.
        sc.write_text(SHORT_WELD.read_text() + f'params_files: [{target}]\n')
        args = ['run', str(sc), '--mode', 'direct', '--duration', '0.1', '--no-report', '-q',
                '--out', str(tmp_path / 'out')]
    else:
        target = tmp_path / 'junk_program.yaml'
        target.write_bytes(junk)
        args = ['run', 'short_weld', '-p', f'trajectory_generator.program:={target}',
                '--mode', 'direct', '--duration', '0.1', '--no-report', '-q',
                '--out', str(tmp_path / 'out')]
    r = _cli(*args, cwd=tmp_path)
    assert r.returncode == 2, r.stdout + r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and str(target) in lines[0] and 'not a text file' in lines[0], \
        r.stderr


def test_the_recorder_refuses_an_existing_output_in_one_line(tmp_path):
    existing = tmp_path / 'bag'
    existing.mkdir()
    exe = Path(sys.executable).parent / 'bag_recorder'
    r = subprocess.run([str(exe), '--ros-args', '-p', f'output:={existing}'],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2, r.stdout + r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and f'output {existing} exists already' in lines[0], r.stderr
    assert list(existing.iterdir()) == []
