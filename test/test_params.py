"""Parameter infrastructure: specs, params files, and node declaration with clear refusals."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from conftest import node_kwargs
import pytest
from rcl_interfaces.msg import ParameterType

from launch_scripts.common.paramspec import build, dump_params, load_params, load_params_file
from launch_scripts.common.paramspec import param
from launch_scripts.common.paramspec import specs
from launch_scripts.ros.node import CountingNode
from launch_scripts.ros.params import declare_params, ParameterError


@dataclass(frozen=True)
class SpringParams:
    stiffness: float = param(2.0e6, unit='N*m/rad', lo=1.0e5, hi=1.0e7, desc='joint stiffness',
                             source='[est: test]')
    teeth: int = param(120, unit='1', lo=10, hi=300, desc='gear teeth', source='[est: test]')
    model: str = param('linear', unit='', choices=('linear', 'nonlinear'), desc='model kind',
                       source='[est: test]')
    enabled: bool = param(True, unit='', desc='enable flag', source='[est: test]')
    gains: tuple[float, ...] = param((1.0, 2.0, 3.0), unit='1', lo=0.0, hi=10.0,
                                     desc='per-axis gains', source='[est: test]')


class SpringNode(CountingNode):
    def __init__(self, **node_kwargs):
        super().__init__('spring', **node_kwargs)
        (self.params,) = declare_params(self, SpringParams)


def test_build_accepts_defaults_and_integer_for_float():
    p = build(SpringParams, {'stiffness': 3000000})
    assert p.stiffness == 3.0e6 and isinstance(p.stiffness, float)
    assert p.gains == (1.0, 2.0, 3.0)


@pytest.mark.parametrize('values, text', [
    ({'stiffnes': 1.0e6}, "unknown parameter(s) 'stiffnes'"),
    ({'stiffness': 5.0e7}, "parameter 'stiffness' = 50000000.0 is out of range; allowed: float "
                           '[100000, 1e+07] [N*m/rad]'),
    ({'stiffness': 'stiff'}, "parameter 'stiffness' = 'stiff' has type str, expected float"),
    ({'teeth': 12.5}, "parameter 'teeth' = 12.5 is not an integer"),
    ({'model': 'cubic'}, "allowed: one of 'linear', 'nonlinear'"),
    ({'enabled': 1}, "parameter 'enabled' = 1 has type int, expected bool"),
    ({'gains': [1.0, 2.0]}, "parameter 'gains' = [1.0, 2.0] has 2 elements"),
    ({'gains': [1.0, 2.0, 11.0]}, "parameter 'gains' = [1.0, 2.0, 11.0] has an invalid element"),
    ({'stiffness': float('nan')}, "parameter 'stiffness' = nan is not finite"),
])
def test_build_refuses_bad_values_naming_key_value_and_range(values, text):
    with pytest.raises(ValueError) as info:
        build(SpringParams, values, where='test.yaml')
    assert text in str(info.value)
    assert str(info.value).startswith('test.yaml: ')


def test_params_file_round_trips(tmp_path):
    original = build(SpringParams, {'stiffness': 4.5e6, 'teeth': 150, 'model': 'nonlinear',
                                    'enabled': False, 'gains': [0.5, 0.25, 9.0]})
    path = tmp_path / 'spring.yaml'
    path.write_text(dump_params('spring', original))
    assert '[est: test]' in path.read_text()
    again = load_params(SpringParams, path, 'spring')
    assert again == original
    path.write_text(dump_params('spring', again))
    assert load_params(SpringParams, path, 'spring') == original


def test_params_file_wildcard_section_and_nesting(tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text('/**:\n  ros__parameters:\n    teeth: 100\n'
                    '/spring:\n  ros__parameters:\n    stiffness: 3.0e6\n    group:\n      x: 1\n')
    assert load_params_file(path, 'spring') == {'teeth': 100, 'stiffness': 3.0e6, 'group.x': 1}
    with pytest.raises(ValueError, match="unknown parameter.*'group.x'"):
        load_params(SpringParams, path, 'spring')


def test_params_file_that_is_not_a_params_file_is_refused(tmp_path):
    path = tmp_path / 'bad.yaml'
    path.write_text('spring:\n  stiffness: 1.0\n')
    with pytest.raises(ValueError, match=r"bad.yaml: entry 'spring' has no ros__parameters"):
        load_params_file(path, 'spring')


def test_node_declares_read_only_parameters_with_ranges(ros_context):
    node = SpringNode(**node_kwargs(ros_context, stiffness=2.5e6, gains=[1.0, 1.0, 1.0]))
    try:
        assert node.params.stiffness == 2.5e6
        desc = node.describe_parameter('stiffness')
        assert desc.read_only
        assert desc.type == ParameterType.PARAMETER_DOUBLE
        assert desc.floating_point_range[0].from_value == 1.0e5
        assert '[N*m/rad] [est: test]' in desc.description
        assert node.get_parameter('gains').value == [1.0, 1.0, 1.0]
        assert node.describe_parameter('teeth').integer_range[0].to_value == 300
    finally:
        node.destroy_node()


def test_integer_given_for_double_is_accepted_as_float(ros_context):
    node = SpringNode(**node_kwargs(ros_context, stiffness=3000000))
    try:
        assert node.params.stiffness == 3.0e6
        assert node.get_parameter('stiffness').type_.value == ParameterType.PARAMETER_DOUBLE
    finally:
        node.destroy_node()


@pytest.mark.parametrize('overrides, text', [
    ({'stifness': 1.0e6}, "node /spring: unknown parameter(s) 'stifness'; known: stiffness"),
    ({'stiffness': 1.0}, "node /spring: parameter 'stiffness' = 1.0 is out of range; allowed: "
                         'float [100000, 1e+07] [N*m/rad]'),
    ({'model': 3}, "node /spring: parameter 'model' = 3 has type int, expected str"),
])
def test_node_start_up_refuses_bad_configuration(ros_context, overrides, text):
    with pytest.raises(ParameterError) as info:
        SpringNode(**node_kwargs(ros_context, **overrides))
    assert text in str(info.value)


def test_node_reads_a_params_file_given_as_ros_arguments(ros_context, tmp_path):
    path = tmp_path / 'spring.yaml'
    path.write_text(dump_params('spring', build(SpringParams, {'teeth': 200})))
    node = SpringNode(context=ros_context, cli_args=['--ros-args', '--params-file', str(path)])
    try:
        assert node.params.teeth == 200
    finally:
        node.destroy_node()
    path.write_text('spring:\n  ros__parameters:\n    teeth: 900\n')
    with pytest.raises(ParameterError, match="parameter 'teeth' = 900 is out of range"):
        SpringNode(context=ros_context, cli_args=['--ros-args', '--params-file', str(path)])


def test_every_spec_has_unit_description_and_source_tag():
    for s in specs(SpringParams).values():
        assert s.desc and s.source.startswith('[')


def test_the_params_loader_reads_every_shipped_yaml_as_the_pure_python_loader_does():
    # The loader's parser is libyaml's when PyYAML has it; the values must be those of
    # PyYAML's own parser with the same number rules.
    import yaml

    from launch_scripts.common import paramspec

    class PurePython(yaml.SafeLoader):
        yaml_implicit_resolvers = paramspec._Loader.yaml_implicit_resolvers
    files = sorted((Path(__file__).resolve().parents[1] / 'config').rglob('*.yaml'))
    assert len(files) >= 20
    for f in files:
        text = f.read_text()
        assert repr(paramspec.parse_yaml(text)) == repr(yaml.load(text, Loader=PurePython)), f
    assert paramspec.parse_yaml('k: 3.0e6\nj: 1e3\n') == {'k': 3.0e6, 'j': 1000.0}
