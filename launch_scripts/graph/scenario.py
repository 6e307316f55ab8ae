"""Scenarios (DESIGN.md §7): what to run, with which program, parameters, duration and seed.

A scenario file in ``config/scenarios/<name>.yaml`` holds::

    description: one line
    program: linear_weld.yaml          # config/programs/ (trajectory_generator's program)
    duration: 75.0                     # [s] of sim time
    seed: 1                            # seeds every noise generator
    params_files: [robot_kr500_2mt.yaml, process_aa6061.yaml, ...]   # config/, in order
    overrides:                         # node -> parameter -> value, applied after the files
      fsw_process: {surface_step_height: 0.001}

Unknown keys are errors. Parameters resolve as: dataclass defaults < params files (in order) <
scenario overrides < command-line ``-p node.param:=value``; the result is validated against the
nodes' params dataclasses and written beside the bag (``parameters.yaml``).

Pure module: no rclpy.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
import sys
from typing import Any, Mapping, Sequence

import yaml

from launch_scripts.common.errors import ScenarioError
from launch_scripts.common.paramspec import load_params_file, load_yaml

NODES = ('robot_plant', 'trajectory_generator', 'fsw_process', 'force_controller')
# Noise generators seeded from the scenario seed: (node, parameter, offset).
SEED_PARAMS = (('robot_plant', 'ft_seed', 0), ('fsw_process', 'seed', 1))
_KEYS = {'description', 'program', 'duration', 'seed', 'params_files', 'overrides'}


def default_output(name: str = 'record') -> Path:
    """``bags/runs/<UTC time>_<name>`` under the current directory."""
    stamp = datetime.now(timezone.utc).strftime('%Y%m%dT%H%M%SZ')
    return Path('bags') / 'runs' / f'{stamp}_{name}'


def config_dir() -> Path:
    """The package's config folder: the source tree's, else the installed share folder."""
    here = Path(__file__).resolve().parents[1] / 'config'
    if here.is_dir():
        return here
    installed = Path(sys.prefix) / 'share' / 'fsw_cell' / 'config'
    if installed.is_dir():
        return installed
    raise FileNotFoundError(f'no config folder at {here} or {installed}')


@dataclass(frozen=True)
class Scenario:
    """A resolved scenario: name, program path, duration, seed and per-node parameters."""

    name: str
    path: Path
    description: str
    program: Path
    duration: float
    seed: int
    params: dict[str, dict[str, Any]] = field(default_factory=dict)

    def with_overrides(self, overrides: Sequence[str]) -> 'Scenario':
        """Apply ``node.param:=value`` strings (values parsed as YAML, like ``-p``)."""
        params = {k: dict(v) for k, v in self.params.items()}
        for item in overrides:
            node, name, value = parse_override(item)
            params.setdefault(node, {})[name] = value
        return Scenario(self.name, self.path, self.description, self.program, self.duration,
                        self.seed, params)

    def params_yaml(self) -> str:
        """The resolved parameters as one ROS 2 params file (all nodes)."""
        doc = {node: {'ros__parameters': self.params.get(node, {})} for node in NODES}
        return yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=100)


def parse_override(item: str) -> tuple[str, str, Any]:
    """``'fsw_process.model:=linear'`` → ``('fsw_process', 'model', 'linear')``."""
    if ':=' not in item or '.' not in item.split(':=', 1)[0]:
        raise ScenarioError(f"override {item!r} is not of the form 'node.param:=value'")
    key, text = item.split(':=', 1)
    node, name = key.split('.', 1)
    if node not in NODES:
        raise ScenarioError(f'override {item!r}: unknown node {node!r}; nodes: {", ".join(NODES)}')
    value = yaml.safe_load(text) if text else ''
    if isinstance(value, list):
        value = [float(v) if isinstance(v, int) and not isinstance(v, bool) else v for v in value]
    return node, name, value


def scenario_names() -> list[str]:
    """Names of the scenarios in config/scenarios/."""
    return sorted(p.stem for p in (config_dir() / 'scenarios').glob('*.yaml'))


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Read a scenario by name (config/scenarios/<name>.yaml) or path.

    Raises
    ------
    ScenarioError
        Unknown scenario, unknown key, missing program or params file (naming it).
    """
    path = Path(name_or_path)
    if not path.suffix:
        path = config_dir() / 'scenarios' / f'{name_or_path}.yaml'
    if not path.exists():
        raise ScenarioError(f'no scenario {str(name_or_path)!r} (looked for {path}); known: '
                            f'{", ".join(scenario_names())}')
    doc = load_yaml(path) or {}
    if not isinstance(doc, Mapping):
        raise ScenarioError(f'{path}: a scenario must be a mapping')
    unknown = sorted(set(doc) - _KEYS)
    if unknown:
        raise ScenarioError(f'{path}: unknown key(s) {unknown}; allowed: {sorted(_KEYS)}')
    for key in ('program', 'duration'):
        if key not in doc:
            raise ScenarioError(f'{path}: missing key {key!r}')
    program = config_dir() / 'programs' / str(doc['program'])
    if not program.exists():
        raise ScenarioError(f'{path}: program {doc["program"]!r} not found at {program}')
    duration = float(doc['duration'])
    if not 0.0 < duration <= 3600.0:
        raise ScenarioError(f"{path}: 'duration' = {duration} is out of range; allowed "
                            '(0, 3600] s')
    params: dict[str, dict[str, Any]] = {node: {} for node in NODES}
    for name in doc.get('params_files', []) or []:
        file = config_dir() / str(name)
        if not file.exists():
            raise ScenarioError(f'{path}: params file {name!r} not found at {file}')
        for node in NODES:
            params[node].update(load_params_file(file, node))
    # The scenario's program and seed win over the params files' defaults; its overrides (and
    # command-line -p) come after.
    # By name: resolved against config/programs by the generator (no machine path in the
    # resolved parameters that are saved beside the bag).
    params['trajectory_generator']['program'] = str(doc['program'])
    seed = int(doc.get('seed', 0))
    for node, name, offset in SEED_PARAMS:
        params[node][name] = seed + offset
    for node, values in (doc.get('overrides') or {}).items():
        if node not in NODES:
            raise ScenarioError(f'{path}: overrides for unknown node {node!r}; nodes: '
                                f'{", ".join(NODES)}')
        params[node].update(values or {})
    return Scenario(name=path.stem, path=path, description=str(doc.get('description', '')),
                    program=program, duration=duration, seed=seed,
                    params=params)
