# Copyright 2026 cg-mrac developers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
Typed settings records whose fields carry range, unit and description (one source of truth).

Each package describes its tunables as a frozen dataclass built with ``setting(...)``. The pure
code validates with ``validate_settings``; the nodes turn the same metadata into ROS parameter
descriptors, and the README's parameter table is generated from those declarations.

``coerce_value`` is the one conversion of a value as written (YAML, a command line, a parameter
file read by rcl) into the field's type: the supervisor's ``--set`` and parameter-file checks
(``cg_bringup.graph``) and the nodes' parameter parsing (``cg_common.ros_params``: overrides and
set requests) both call it, and both then validate with ``validate_settings``, so what the one
accepts the other accepts.
"""
from __future__ import annotations

import dataclasses
from typing import Any

from cg_common.errors import ParameterError
from cg_common.validation import check_scalar, float_from_text, range_text

__all__ = ['SettingSpec', 'coerce_value', 'setting', 'setting_specs', 'validate_settings',
           'with_changes']


@dataclasses.dataclass(frozen=True)
class SettingSpec:
    """What a setting means and which values it takes."""

    description: str
    unit: str = ''
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    choices: tuple[str, ...] | None = None
    read_only: bool = False
    #: For list settings: the list must keep the default's length (False: any length >= 1).
    fixed_length: bool = True
    #: For list settings: the type of the items, float (a double array) or str (a string array).
    item_type: type = float


def setting(default: Any, description: str, *, unit: str = '', lo: float | None = None,
            hi: float | None = None, lo_open: bool = False, choices: tuple[str, ...] | None = None,
            read_only: bool = False, fixed_length: bool = True, item_type: type = float) -> Any:
    """Return a dataclass field whose metadata holds a ``SettingSpec``."""
    spec = SettingSpec(description=description, unit=unit, lo=lo, hi=hi, lo_open=lo_open,
                       choices=choices, read_only=read_only, fixed_length=fixed_length,
                       item_type=item_type)
    if isinstance(default, (list, tuple)):
        return dataclasses.field(default_factory=lambda d=tuple(default): d,
                                 metadata={'spec': spec})
    return dataclasses.field(default=default, metadata={'spec': spec})


def setting_specs(cls_or_obj: Any) -> dict[str, tuple[dataclasses.Field, SettingSpec]]:
    """Map field name -> (field, spec) for a settings dataclass (fields without a spec skipped)."""
    return {f.name: (f, f.metadata['spec']) for f in dataclasses.fields(cls_or_obj)
            if 'spec' in f.metadata}


def coerce_value(default: Any, value: Any) -> Any:
    """
    Return ``value`` in the type of a field whose default is ``default``; else ``value`` as is.

    For a floating-point field (or list): an integer becomes its float, and text that C's
    ``strtod`` (rcl's parameter parser) reads as a number (``1e3``, ``nan``, ``-inf``, ``.inf``:
    YAML keeps them as strings) becomes that float, so that NaN, inf and subnormals are refused
    as such by the checks, not as not numbers. For a text field an integer becomes its text
    (``cpu_affinity=1``). Every other value is passed on for ``validate_settings`` to judge.
    """
    if isinstance(default, float):
        return _as_float(value)
    if isinstance(default, tuple) and isinstance(value, (list, tuple)) and not (
            default and isinstance(default[0], str)):
        return [_as_float(v) for v in value]
    if isinstance(default, str) and isinstance(value, int) and not isinstance(value, bool):
        return str(value)
    return value


def _as_float(value: Any) -> Any:
    """``value`` as a float if it is an integer or text spelling a number; otherwise unchanged."""
    if isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    number = float_from_text(value)
    return value if number is None else number


def _range(spec: SettingSpec) -> str:
    """Return `` (allowed: <range>)`` for a numeric spec, or an empty string if unbounded."""
    span = range_text(spec.lo, spec.hi, lo_open=spec.lo_open)
    return f' (allowed: {span})' if span else ''


def _check_value(name: str, value: Any, default: Any, spec: SettingSpec) -> Any:
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ParameterError(f'{name} must be a bool; found {value!r}')
        return value
    if isinstance(default, str):
        if not isinstance(value, str):
            raise ParameterError(f'{name} must be a string; found {value!r}')
        if spec.choices is not None and value not in spec.choices:
            raise ParameterError(f'{name} must be one of {list(spec.choices)}; found {value!r}')
        return value
    if isinstance(default, tuple) and spec.item_type is str:
        return _check_strings(name, value, default, spec)
    where = _range(spec)
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ParameterError(f'{name} must be an integer; found {value!r}{where}')
        items = [value]
    elif isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(f'{name} must be a real number; found {value!r}{where}')
        value = float(value)
        items = [value]
    elif isinstance(default, tuple):
        is_list = isinstance(value, (list, tuple))
        n_ok = is_list and (len(value) == len(default) if spec.fixed_length else len(value) >= 1)
        if not n_ok:
            what = f'{len(default)} numbers' if spec.fixed_length else 'numbers'
            raise ParameterError(f'{name} must be a list of {what}; found {value!r}')
        if any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in value):
            raise ParameterError(f'{name} must hold real numbers; found {value!r}{where}')
        value = tuple(float(v) for v in value)
        items = list(value)
    else:
        return value
    for i, v in enumerate(items):
        check_scalar(f'{name}[{i}]' if isinstance(default, tuple) else name, v, lo=spec.lo,
                     hi=spec.hi, lo_open=spec.lo_open)
    return value


def _check_strings(name: str, value: Any, default: tuple, spec: SettingSpec) -> tuple:
    if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
        raise ParameterError(f'{name} must be a list of strings; found {value!r}')
    if len(value) != len(default) if spec.fixed_length else not value:
        what = f'{len(default)} strings' if spec.fixed_length else 'strings, at least one'
        raise ParameterError(f'{name} must be a list of {what}; found {value!r}')
    return tuple(value)


def validate_settings(obj: Any) -> None:
    """
    Check every field of a settings dataclass against its spec; normalise numeric types.

    Raises ParameterError naming the field, the value found and what was expected.
    """
    for name, (f, spec) in setting_specs(obj).items():
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
        checked = _check_value(name, getattr(obj, name), default, spec)
        object.__setattr__(obj, name, checked)


def with_changes(obj: Any, **changes: Any) -> Any:
    """Return a validated copy of ``obj`` with ``changes``; unknown names raise ParameterError."""
    known = {f.name for f in dataclasses.fields(obj)}
    unknown = sorted(set(changes) - known)
    if unknown:
        raise ParameterError(f'unknown setting(s) {unknown} for {type(obj).__name__}; '
                             f'expected some of {sorted(known)}')
    return dataclasses.replace(obj, **changes)
