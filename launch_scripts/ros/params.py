"""Declare a node's parameters from core params dataclasses (the one shared wrapper).

Every parameter is declared once, in a core's params dataclass
(``launch_scripts.common.paramspec``); this module turns those specs into read-only ROS 2
parameters with ParameterDescriptors (description with unit and source, FloatingPointRange /
IntegerRange), takes the values given by ``--params-file``, ``-p`` or ``parameter_overrides``,
and refuses at start-up unknown keys, wrong types and out-of-range values with a message naming
key, value and allowed range."""

from __future__ import annotations

import sys
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rcl_interfaces.msg import ParameterType
from rclpy.node import Node

from launch_scripts.common.paramspec import build, coerce, ParamSpec, specs

_TYPES = {
    'float': ParameterType.PARAMETER_DOUBLE,
    'int': ParameterType.PARAMETER_INTEGER,
    'bool': ParameterType.PARAMETER_BOOL,
    'str': ParameterType.PARAMETER_STRING,
    'float[]': ParameterType.PARAMETER_DOUBLE_ARRAY,
    'int[]': ParameterType.PARAMETER_INTEGER_ARRAY,
    'str[]': ParameterType.PARAMETER_STRING_ARRAY,
}


class ParameterError(ValueError):
    """A node's configuration was refused at start-up."""


def _descriptor(spec: ParamSpec, name: str) -> ParameterDescriptor:
    d = ParameterDescriptor(name=name, type=_TYPES[spec.kind], description=spec.describe(),
                            additional_constraints=spec.range_text(), read_only=True)
    lo = -sys.float_info.max if spec.lo is None else spec.lo
    hi = sys.float_info.max if spec.hi is None else spec.hi
    if spec.kind == 'float' and (spec.lo is not None or spec.hi is not None):
        d.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi))]
    if spec.kind == 'int' and (spec.lo is not None or spec.hi is not None):
        d.integer_range = [IntegerRange(from_value=int(max(lo, -2**63)),
                                        to_value=int(min(hi, 2**63 - 1)))]
    return d


def _to_ros(value: Any) -> Any:
    return list(value) if isinstance(value, tuple) else value


def declare_params(node: Node, *classes: type | tuple[type, str]) -> tuple[Any, ...]:
    """Declare the fields of ``classes`` as parameters of ``node`` and return their values.

    Parameters
    ----------
    node : rclpy.node.Node
        The node; its overrides (params files, ``-p``, ``parameter_overrides``) give values.
    *classes : type or (type, prefix)
        Params dataclasses; their (prefixed) field names must not collide. With a prefix
        (``'robot.'``) the class's fields are declared as ``prefix + field``.

    Returns
    -------
    tuple
        One params instance per class, in order.

    Raises
    ------
    ParameterError
        On an unknown key, a wrong type or an out-of-range value.
    """
    where = f'node {node.get_fully_qualified_name()}'
    groups = [(c, '') if isinstance(c, type) else c for c in classes]
    all_specs: dict[str, ParamSpec] = {}
    owner: dict[str, tuple[int, str]] = {}
    for i, (cls, prefix) in enumerate(groups):
        for name, spec in specs(cls).items():
            all_specs[prefix + name] = spec
            owner[prefix + name] = (i, name)
    # Overrides hold every value given to this node; the rclpy-owned ones (use_sim_time,
    # start_type_description_service, qos_overrides.*) are declared already or ignored here.
    overrides = dict(node._parameter_overrides)
    unknown = sorted(n for n in overrides
                     if n not in all_specs and not node.has_parameter(n)
                     and not n.startswith('qos_overrides.'))
    if unknown:
        raise ParameterError(f'{where}: unknown parameter(s) {", ".join(map(repr, unknown))}; '
                             f'known: {", ".join(all_specs)}')
    values: list[dict[str, Any]] = [{} for _ in groups]
    for name, spec in all_specs.items():
        if name in overrides:
            try:
                value = coerce(spec, overrides[name].value, where=where)
            except ValueError as exc:
                raise ParameterError(str(exc)) from None
        else:
            value = spec.default
        # The value was checked above; overrides are ignored so that an integer given for a
        # double (``-p k:=3``) is accepted as 3.0 instead of refused by rclpy's type check.
        node.declare_parameter(name, _to_ros(value), _descriptor(spec, name),
                               ignore_override=True)
        i, field_name = owner[name]
        values[i][field_name] = value
    out: list[Any] = []
    for i, (cls, _) in enumerate(groups):
        try:
            out.append(build(cls, values[i], where=where))
        except ValueError as exc:
            raise ParameterError(str(exc)) from None
    return tuple(out)


def topic_counts(items: Any) -> dict[str, int]:
    """``{topic: n}`` of a ``topic=n`` string-array parameter (a node's ``output.readers``, the
    recorder's ``writers``: the matches the live runner tells each process to wait for)."""
    return {t: int(n) for t, _, n in (item.rpartition('=') for item in items if item)}
