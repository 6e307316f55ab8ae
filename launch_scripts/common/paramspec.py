"""Parameter specifications shared by every core: declare once, validate everywhere.

A core declares its parameters as fields of a frozen dataclass, each built with :func:`param`,
which records the unit, the description, the allowed range and the source tag in the field's
metadata. The same metadata drives validation of YAML params files (:func:`build`), the ROS 2
ParameterDescriptors of the nodes (``launch_scripts.ros.params``) and the documentation.

This module is pure: it imports neither rclpy nor message types.

Examples
--------
>>> from dataclasses import dataclass
>>> @dataclass(frozen=True)
... class SpringParams:
...     k: float = param(1.0e6, unit='N/m', lo=1.0, hi=1.0e9, desc='spring stiffness',
...                      source='[est: example]')
>>> build(SpringParams, {'k': 2.0e6}).k
2000000.0
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, is_dataclass
import functools
import math
from pathlib import Path
import re
from typing import Any, Callable, Mapping, Sequence, TypeVar

import numpy as np
import yaml

T = TypeVar('T')


class _Loader(getattr(yaml, 'CSafeLoader', yaml.SafeLoader)):  # type: ignore[misc]
    """SafeLoader that reads ``3.0e6`` as a float, as rcl's params-file parser does (libyaml's
    parser when PyYAML has it, in C: a run reads ~20 params files; the same values)."""


_Loader.add_implicit_resolver(
    'tag:yaml.org,2002:float',
    re.compile(r'''^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
                  |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
                  |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
                  |[-+]?\.(?:inf|Inf|INF)
                  |\.(?:nan|NaN|NAN))$''', re.X),
    list('-+0123456789.'))


def config_candidates(relative: str | Path) -> list[Path]:
    """Where a file of the package's ``config/`` can be: the source tree's ``config/`` first,
    then ``share/fsw_cell/config`` of this Python's prefix, then of every prefix on
    ``AMENT_PREFIX_PATH`` (a colcon install), ``relative`` to each."""
    import os
    import sys
    prefixes = [sys.prefix] + [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(
        os.pathsep) if p and p != sys.prefix]
    return ([Path(__file__).resolve().parents[2] / 'config' / relative]
            + [Path(p) / 'share' / 'fsw_cell' / 'config' / relative for p in prefixes])


def config_file(relative: str | Path) -> Path:
    """The first of :func:`config_candidates` that is a file; ``FileNotFoundError`` naming the
    places looked in otherwise."""
    candidates = config_candidates(relative)
    for c in candidates:
        if c.is_file():
            return c
    raise FileNotFoundError(f'{relative} not found; looked in '
                            + ', '.join(str(c) for c in candidates))


def load_yaml(path: str | Path) -> Any:
    """Read a YAML file with params-file number rules (``1e6`` and ``3.0e6`` are floats).

    Raises
    ------
    ValueError
        On a file that is not YAML, naming the file and the line.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding='utf-8')
    except UnicodeDecodeError as exc:
        raise ValueError(f'{p}: not a text file (byte {exc.start} is not UTF-8)') from None
    except IsADirectoryError:
        raise ValueError(f'{p}: is a folder, not a YAML file') from None
    try:
        return parse_yaml(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        where = f' line {mark.line + 1}, column {mark.column + 1}' if mark is not None else ''
        problem = getattr(exc, 'problem', None) or str(exc).splitlines()[0]
        raise ValueError(f'{p}:{where}: not valid YAML ({problem})') from None


def parse_yaml(text: str) -> Any:
    """A YAML value with params-file number rules (``-p k:=7e3`` is the float 7000.0)."""
    return yaml.load(text, Loader=_Loader)


_KIND_FLOAT = 'float'
_KIND_INT = 'int'
_KIND_BOOL = 'bool'
_KIND_STR = 'str'
_KIND_FLOATS = 'float[]'
_KIND_INTS = 'int[]'
_KIND_STRS = 'str[]'


@dataclass(frozen=True)
class ParamSpec:
    """What one parameter is: its kind, unit, description, range and source.

    Attributes
    ----------
    name : str
        Field name, which is also the ROS parameter name.
    kind : str
        One of ``float``, ``int``, ``bool``, ``str``, ``float[]``, ``int[]``, ``str[]``.
    default : Any
        Default value (tuples for arrays).
    unit : str
        SI unit, ``'1'`` for dimensionless, ``''`` for strings and flags.
    desc : str
        One-line description.
    lo, hi : float or None
        Inclusive bounds (element-wise for arrays).
    choices : tuple of str or None
        Allowed values of a string parameter.
    size : int or None
        Required length of an array parameter.
    source : str
        ``[thesis §x]``, ``[lit: author year]`` or ``[est: rationale]``.
    """

    name: str
    kind: str
    default: Any
    unit: str
    desc: str
    lo: float | None
    hi: float | None
    choices: tuple[str, ...] | None
    size: int | None
    source: str

    def range_text(self) -> str:
        """Human-readable allowed range, used in every error message."""
        if self.choices is not None:
            return 'one of ' + ', '.join(repr(c) for c in self.choices)
        parts = []
        if self.lo is not None or self.hi is not None:
            lo = '-inf' if self.lo is None else f'{self.lo:g}'
            hi = 'inf' if self.hi is None else f'{self.hi:g}'
            parts.append(f'[{lo}, {hi}]')
        if self.size is not None:
            parts.append(f'{self.size} elements')
        text = ' '.join(parts) if parts else 'any value'
        return f'{self.kind} {text}' + (f' [{self.unit}]' if self.unit else '')

    def describe(self) -> str:
        """Description with unit and source, as shown in ROS ParameterDescriptors."""
        unit = f' [{self.unit}]' if self.unit else ''
        return f'{self.desc}{unit} {self.source}'.strip()


def _kind_of(default: Any) -> str:
    if isinstance(default, bool):
        return _KIND_BOOL
    if isinstance(default, int):
        return _KIND_INT
    if isinstance(default, float):
        return _KIND_FLOAT
    if isinstance(default, str):
        return _KIND_STR
    if isinstance(default, tuple):
        if all(isinstance(x, str) for x in default) and default:
            return _KIND_STRS
        if all(isinstance(x, int) and not isinstance(x, bool) for x in default) and default:
            return _KIND_INTS
        if all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in default):
            return _KIND_FLOATS
    raise TypeError(f'unsupported parameter default {default!r}: use float, int, bool, str or a '
                    'tuple of them')


def param(default: Any, *, unit: str, desc: str, source: str, lo: float | None = None,
          hi: float | None = None, choices: Sequence[str] | None = None,
          size: int | None = None) -> Any:
    """Declare a dataclass field as a parameter.

    Parameters
    ----------
    default : float, int, bool, str or tuple
        Default value; arrays are tuples (immutable, so a frozen dataclass can hold them).
    unit : str
        SI unit (``'1'`` for dimensionless).
    desc : str
        One-line description.
    source : str
        Source tag: ``[thesis §x]``, ``[lit: author year]`` or ``[est: rationale]``.
    lo, hi : float, optional
        Inclusive bounds; element-wise for arrays.
    choices : sequence of str, optional
        Allowed values of a string parameter.
    size : int, optional
        Required length of an array parameter (defaults to the length of the default; ``-1``
        allows any length).

    Returns
    -------
    dataclasses.Field
        A field whose metadata holds the :class:`ParamSpec` (name filled in later).
    """
    kind = _kind_of(default)
    if kind.endswith('[]') and size is None:
        size = len(default)
    if size == -1:
        size = None
    spec = ParamSpec(name='', kind=kind, default=default, unit=unit, desc=desc, lo=lo, hi=hi,
                     choices=tuple(choices) if choices is not None else None, size=size,
                     source=source)
    return field(default=default, metadata={'param': spec})


def specs(cls: type) -> dict[str, ParamSpec]:
    """Return the parameter specs of a params dataclass, keyed by name, in field order."""
    if not is_dataclass(cls):
        raise TypeError(f'{cls!r} is not a dataclass')
    out: dict[str, ParamSpec] = {}
    for f in fields(cls):
        spec = f.metadata.get('param')
        if spec is None:
            raise TypeError(f'field {cls.__name__}.{f.name} was not declared with param()')
        out[f.name] = ParamSpec(**{**spec.__dict__, 'name': f.name})
    return out


def _err(where: str, spec: ParamSpec, value: Any, why: str) -> ValueError:
    prefix = f'{where}: ' if where else ''
    return ValueError(f"{prefix}parameter '{spec.name}' = {value!r} {why}; allowed: "
                      f'{spec.range_text()}')


def _scalar(spec: ParamSpec, kind: str, value: Any, where: str) -> Any:
    if kind == _KIND_BOOL:
        if not isinstance(value, bool):
            raise _err(where, spec, value, f'has type {type(value).__name__}, expected bool')
        return value
    if kind == _KIND_STR:
        if not isinstance(value, str):
            raise _err(where, spec, value, f'has type {type(value).__name__}, expected str')
        if spec.choices is not None and value not in spec.choices:
            raise _err(where, spec, value, 'is not an allowed choice')
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _err(where, spec, value, f'has type {type(value).__name__}, expected {kind}')
    if kind == _KIND_INT:
        if isinstance(value, float):
            if not value.is_integer():
                raise _err(where, spec, value, 'is not an integer')
            value = int(value)
        out: float | int = int(value)
    else:
        out = float(value)
        if not math.isfinite(out):
            raise _err(where, spec, value, 'is not finite')
    if (spec.lo is not None and out < spec.lo) or (spec.hi is not None and out > spec.hi):
        raise _err(where, spec, value, 'is out of range')
    return out


def coerce(spec: ParamSpec, value: Any, *, where: str = '') -> Any:
    """Check one value against its spec and return it in canonical form.

    Integers are accepted for float parameters (YAML writes ``7000`` for ``7000.0``);
    arrays come back as tuples.

    Raises
    ------
    ValueError
        Naming the parameter, the value and the allowed range.
    """
    if not spec.kind.endswith('[]'):
        return _scalar(spec, spec.kind, value, where)
    if not isinstance(value, (list, tuple)):
        raise _err(where, spec, value, f'has type {type(value).__name__}, expected a list')
    if spec.size is not None and len(value) != spec.size:
        raise _err(where, spec, value, f'has {len(value)} elements')
    elem = spec.kind[:-2]
    try:
        return tuple(_scalar(spec, elem, v, where) for v in value)
    except ValueError as exc:
        raise _err(where, spec, value, f'has an invalid element ({exc})') from None


def build(cls: type[T], values: Mapping[str, Any], *, where: str = '') -> T:
    """Build a params dataclass from a mapping, refusing unknown keys and bad values.

    Parameters
    ----------
    cls : type
        Params dataclass whose fields were declared with :func:`param`.
    values : mapping
        Parameter name → value; missing names take their defaults.
    where : str
        Context for error messages (a node name or a file).

    Raises
    ------
    ValueError
        On an unknown key (the message lists the known ones), a wrong type or an out-of-range
        value (the message names key, value and allowed range).
    """
    sp = specs(cls)
    unknown = sorted(set(values) - set(sp))
    if unknown:
        prefix = f'{where}: ' if where else ''
        raise ValueError(f'{prefix}unknown parameter(s) {", ".join(map(repr, unknown))} for '
                         f'{cls.__name__}; known: {", ".join(sp)}')
    kwargs = {k: coerce(sp[k], v, where=where) for k, v in values.items()}
    obj = cls(**kwargs)
    check = getattr(obj, 'check', None)
    if callable(check):
        check()
    return obj


def defaults(cls: type) -> dict[str, Any]:
    """Parameter name → default value."""
    return {name: s.default for name, s in specs(cls).items()}


def as_dict(obj: Any) -> dict[str, Any]:
    """Parameter name → value of a params instance (arrays as lists, ready for YAML)."""
    out: dict[str, Any] = {}
    for name in specs(type(obj)):
        v = getattr(obj, name)
        out[name] = list(v) if isinstance(v, tuple) else v
    return out


def _flatten(prefix: str, tree: Mapping[str, Any], out: dict[str, Any]) -> None:
    for key, value in tree.items():
        name = f'{prefix}.{key}' if prefix else str(key)
        if isinstance(value, Mapping):
            _flatten(name, value, out)
        else:
            out[name] = value


def load_params_file(path: str | Path, node_name: str) -> dict[str, Any]:
    """Read the parameters of one node from a ROS 2 params file.

    Follows the ``rcl_yaml_param_parser`` layout: ``<node>: ros__parameters: {...}``, with
    ``/**`` matching every node; node names may carry a leading ``/``. Nested mappings are
    flattened with ``.``. Entries for ``/**`` come first and the node's own override them.

    Raises
    ------
    ValueError
        When the file is not a params file (naming the file).
    FileNotFoundError
        When the file does not exist.
    """
    path = Path(path)
    try:
        doc = load_yaml(path)
    except yaml.YAMLError as exc:
        raise ValueError(f'{path}: not valid YAML: {exc}') from None
    if not isinstance(doc, dict):
        raise ValueError(f'{path}: a params file must map node names to ros__parameters')
    out: dict[str, Any] = {}
    for key in ('/**', node_name, '/' + node_name.lstrip('/')):
        entry = doc.get(key)
        if entry is None:
            continue
        if not isinstance(entry, dict) or 'ros__parameters' not in entry:
            raise ValueError(f"{path}: entry '{key}' has no ros__parameters mapping")
        params = entry['ros__parameters'] or {}
        if not isinstance(params, dict):
            raise ValueError(f"{path}: '{key}.ros__parameters' must be a mapping")
        _flatten('', params, out)
    return out


def nodes_in_params_file(path: str | Path) -> list[str]:
    """Names of the nodes a params file configures (without ``/**``)."""
    doc = load_yaml(path) or {}
    return [k.lstrip('/') for k in doc if k != '/**']


def dump_params(node_name: str, obj: Any) -> str:
    """Render a params instance as a ROS 2 params file, with unit, range and source comments.

    Loading the result with :func:`load_params_file` and :func:`build` gives back an equal
    instance (the round trip is tested).
    """
    lines = [f'{node_name}:', '  ros__parameters:']
    sp = specs(type(obj))
    for name, value in as_dict(obj).items():
        s = sp[name]
        text = yaml.safe_dump(value, default_flow_style=True, width=1 << 16).strip()
        if text.endswith('...'):
            text = text[:-3].strip()
        lines.append(f'    # {s.desc} [{s.unit}] {s.range_text()} {s.source}'.rstrip())
        lines.append(f'    {name}: {text}')
    return '\n'.join(lines) + '\n'


def load_params(cls: type[T], path: str | Path, node_name: str,
                overrides: Mapping[str, Any] | None = None) -> T:
    """Load a node's section of a params file into ``cls``, with optional overrides."""
    values = load_params_file(path, node_name)
    if overrides:
        values.update(overrides)
    return build(cls, values, where=f'{path} [{node_name}]')


def build_many(classes: Sequence[type | tuple[type, str]], values: Mapping[str, Any], *,
               where: str = '') -> tuple[Any, ...]:
    """Split one node's parameters over several params dataclasses and build each.

    Parameters
    ----------
    classes : sequence of type or (type, prefix)
        Params dataclasses; with a prefix (``'robot.'``) the class's fields are the node's
        parameters ``prefix + field``.
    values : mapping
        The node's parameters.

    Raises
    ------
    ValueError
        On a key that none of ``classes`` declares, or a bad value.
    """
    groups = [(c, '') if isinstance(c, type) else c for c in classes]
    known: dict[str, tuple[int, str]] = {}
    for i, (cls, prefix) in enumerate(groups):
        for name in specs(cls):
            known[prefix + name] = (i, name)
    extra = {'use_sim_time'}
    unknown = sorted(set(values) - set(known) - extra)
    if unknown:
        head = f'{where}: ' if where else ''
        raise ValueError(f'{head}unknown parameter(s) {", ".join(map(repr, unknown))}; '
                         f'known: {", ".join(known)}')
    parts: list[dict[str, Any]] = [{} for _ in groups]
    for k, v in values.items():
        if k in known:
            i, name = known[k]
            parts[i][name] = v
    return tuple(build(cls, parts[i], where=where) for i, (cls, _) in enumerate(groups))


# --- records: the parameters as a compiled kernel reads them ---------------------------------

def _record_field(spec: ParamSpec) -> Any:
    """numpy dtype of one parameter in a record, or None when it is not a fixed-size number."""
    scalar = {_KIND_FLOAT: np.float64, _KIND_INT: np.int64, _KIND_BOOL: np.bool_}
    if spec.kind in scalar:
        return scalar[spec.kind]
    if spec.kind == _KIND_STR:
        return np.int64 if spec.choices is not None else None
    if spec.kind in (_KIND_FLOATS, _KIND_INTS) and spec.size is not None:
        return (np.float64 if spec.kind == _KIND_FLOATS else np.int64, (spec.size,))
    return None


def record_dtype(cls: type) -> Any:
    """The structured numpy dtype (aligned) of a params dataclass, one named field per number:
    floats ``f8``, integers ``i8``, flags ``b1``, fixed-size arrays as sub-arrays, a string
    with choices as the ``i8`` index of its value among them. Variable-length arrays and free
    text are not in it (a kernel that needs them takes them as arrays of their own)."""
    dtype = _DTYPES.get(cls)
    if dtype is None:
        entries = [(name, dt) for name, spec in specs(cls).items()
                   if (dt := _record_field(spec)) is not None]
        dtype = _DTYPES[cls] = np.dtype(entries, align=True)
    return dtype


_DTYPES: dict[type, Any] = {}


def record(obj: Any) -> Any:
    """The parameters of ``obj`` (a params dataclass instance) as a read-only one-element
    array of :func:`record_dtype`: a kernel reads ``P[0].pin_force``. Adding a parameter to
    the dataclass adds it to the record."""
    sp = specs(type(obj))
    dtype = record_dtype(type(obj))
    rec = np.zeros(1, dtype=dtype)
    for name in dtype.names:
        value = getattr(obj, name)
        if sp[name].kind == _KIND_STR:
            value = sp[name].choices.index(value)   # type: ignore[union-attr]
        rec[name][0] = value
    rec.flags.writeable = False
    return rec


def per_object(fn: Callable[[Any], T]) -> Callable[[Any], T]:
    """``fn(obj)`` computed once per object, found again by identity (the object is kept with
    its value, so its id cannot be reused): for what a kernel derives from a frozen params
    object and needs at every step."""
    memo: dict[int, tuple[Any, T]] = {}

    @functools.wraps(fn)
    def wrapper(obj: Any) -> T:
        hit = memo.get(id(obj))
        if hit is not None and hit[0] is obj:
            return hit[1]
        value = fn(obj)
        if len(memo) >= 64:
            memo.clear()
        memo[id(obj)] = (obj, value)
        return value
    return wrapper
