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
ROS parameters declared from a settings dataclass (``cg_common.settings``) and kept current.

``SettingsParameters(node, settings)`` declares one ROS parameter per field, with a
ParameterDescriptor built from the field's ``SettingSpec`` (description + unit, range,
read_only), validates every set request with the dataclass's own checks and applies accepted
values to ``.settings`` (and calls ``on_change``). A bad value (NaN, inf, out of range, wrong
type, read-only) is rejected with a reason that names the parameter and what was expected.

An integer is accepted for a floating-point parameter (``ros2 param set /mrac gamma_z 50``, or
``-p gamma_z:=50`` at start) and stored as the double 50.0, element-wise for double arrays:
ROS users type integers, and rclpy refuses them for a statically typed double. Text that spells
a number (``ros2 param set /mrac gamma_z 1e3``: YAML reads ``1e3`` as a string; a subnormal such
as ``1e-310`` in a parameter file, which rcl's parser hands over as a string) becomes that double
too: the conversion is ``settings.coerce_value``, the supervisor's own, so the node accepts what
the supervisor accepts and refuses the rest with the same reason (the supervisor writes text
that spells a number quoted, so rcl hands it over as text). Any other type is refused as before.
"""
from __future__ import annotations

import dataclasses
from typing import Any, Callable, Iterable
import weakref

from cg_common.errors import ParameterError
from cg_common.settings import coerce_value, setting_specs, SettingSpec, with_changes
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                ParameterType, SetParametersResult)
from rclpy.node import Node
from rclpy.parameter import Parameter

__all__ = ['SettingsParameters', 'accept_integers_for_doubles', 'descriptor_for',
           'parameter_type_for']

OnChange = Callable[[Any, frozenset], None]

#: Nodes that have the integer-to-double pre-set callback (one per node: rclpy concatenates
#: what every pre-set callback returns, so a second one would set each parameter twice).
_WIDENING_NODES: 'weakref.WeakSet[Node]' = weakref.WeakSet()

#: Declared type -> (a default of that type for ``coerce_value``, the Parameter type it makes, the
#: given types that are converted).
_CONVERT = {
    ParameterType.PARAMETER_DOUBLE: (0.0, Parameter.Type.DOUBLE,
                                     (Parameter.Type.INTEGER, Parameter.Type.STRING)),
    ParameterType.PARAMETER_DOUBLE_ARRAY: ((0.0,), Parameter.Type.DOUBLE_ARRAY,
                                           (Parameter.Type.INTEGER_ARRAY,
                                            Parameter.Type.STRING_ARRAY)),
}


def _widened(param: Parameter, declared_type: int | None) -> Parameter:
    """
    ``param`` converted to the declared type by ``settings.coerce_value`` (see module docstring).

    An integer (array) or numeric text for a double (array); unchanged when the conversion gives
    nothing of the declared type (the type check then refuses it).
    """
    target = _CONVERT.get(declared_type)
    if target is None or param.type_ not in target[2]:
        return param
    default, kind, _ = target
    value = coerce_value(default, list(param.value) if isinstance(default, tuple)
                         else param.value)
    ok = (isinstance(value, float) if kind == Parameter.Type.DOUBLE else
          all(isinstance(v, float) for v in value))
    return Parameter(param.name, kind, value) if ok else param


def accept_integers_for_doubles(node: Node) -> None:
    """
    Let ``node`` take an INTEGER for every statically typed DOUBLE (or array) parameter.

    A pre-set callback (rclpy >= 7: ``add_pre_set_parameters_callback``, called before the type
    check of every set request, from the node or the SetParameters services) turns such a value
    into the double it means; descriptors, ranges and the validation callbacks then see a
    double. Idempotent: one callback per node.
    """
    if node in _WIDENING_NODES:
        return

    def widen(params: list[Parameter]) -> list[Parameter]:
        out = []
        for p in params:
            declared = node.describe_parameter(p.name) if node.has_parameter(p.name) else None
            static = declared is not None and not declared.dynamic_typing
            out.append(_widened(p, declared.type if static else None))
        return out

    node.add_pre_set_parameters_callback(widen)
    _WIDENING_NODES.add(node)


def _widen_overrides(node: Node, kinds: dict[str, int]) -> None:
    """
    Integer start-up overrides (``-p gamma_z:=50``, a parameter file) of double fields as doubles.

    No public way in rclpy 7.1.6: declaration applies overrides without the pre-set callbacks,
    and rcl parses them inside the Node constructor, so they exist only as the private
    ``Node._parameter_overrides`` (since rclpy 1.0), edited here; if it is missing, an integer
    override is refused at start-up, as rclpy does.
    """
    overrides = getattr(node, '_parameter_overrides', None)
    if not isinstance(overrides, dict):
        return
    for name, kind in kinds.items():
        if isinstance(overrides.get(name), Parameter):
            overrides[name] = _widened(overrides[name], kind)


def _default_of(f: dataclasses.Field) -> Any:
    return f.default if f.default is not dataclasses.MISSING else f.default_factory()


def parameter_type_for(default: Any, spec: SettingSpec | None = None) -> int:
    """Return the ROS ParameterType of a settings field with this default value (and spec)."""
    if isinstance(default, bool):
        return ParameterType.PARAMETER_BOOL
    if isinstance(default, int):
        return ParameterType.PARAMETER_INTEGER
    if isinstance(default, float):
        return ParameterType.PARAMETER_DOUBLE
    if isinstance(default, str):
        return ParameterType.PARAMETER_STRING
    if isinstance(default, tuple):
        if not default:
            raise TypeError('a list setting needs a non-empty default: rclpy types [] as a '
                            'byte array')
        if spec is not None and spec.item_type is str:
            return ParameterType.PARAMETER_STRING_ARRAY
        return ParameterType.PARAMETER_DOUBLE_ARRAY
    raise TypeError(f'no ROS parameter type for a setting with default {default!r}')


def descriptor_for(name: str, spec: SettingSpec, default: Any) -> ParameterDescriptor:
    """Build a ParameterDescriptor from the spec: description + unit, range, read-only."""
    kind = parameter_type_for(default, spec)
    text = spec.description + (f' [{spec.unit}]' if spec.unit else '')
    constraints = []

    def bound(value: float) -> str:  # an integer parameter's bounds exactly (not 2.14748e+09)
        return str(int(value)) if kind == ParameterType.PARAMETER_INTEGER else f'{value:g}'

    if spec.choices is not None:
        constraints.append(f'one of {list(spec.choices)}')
    if spec.lo is not None:
        constraints.append(f"{'>' if spec.lo_open else '>='} {bound(spec.lo)}")
    if spec.hi is not None:
        constraints.append(f'<= {bound(spec.hi)}')
    if kind in (ParameterType.PARAMETER_DOUBLE, ParameterType.PARAMETER_DOUBLE_ARRAY):
        constraints.append('finite')
    desc = ParameterDescriptor(name=name, type=kind, description=text,
                               additional_constraints=', '.join(constraints),
                               read_only=spec.read_only)
    if spec.lo is not None and spec.hi is not None:
        if kind == ParameterType.PARAMETER_DOUBLE:
            desc.floating_point_range = [FloatingPointRange(
                from_value=float(spec.lo), to_value=float(spec.hi), step=0.0)]
        elif kind == ParameterType.PARAMETER_INTEGER:
            desc.integer_range = [IntegerRange(from_value=int(spec.lo), to_value=int(spec.hi),
                                               step=1)]
    return desc


def _to_setting(value: Any, default: Any) -> Any:
    """Convert a ROS parameter value to the settings field's Python type (arrays: tuple)."""
    if isinstance(default, tuple) and not isinstance(value, (str, bytes)):
        try:
            return tuple(value)
        except TypeError:
            return value
    return value


def _to_ros(value: Any) -> Any:
    return list(value) if isinstance(value, tuple) else value


class SettingsParameters:
    """
    The ROS parameters of one settings dataclass on one node.

    Parameters
    ----------
    node : rclpy.node.Node
    settings : dataclass instance
        Defaults; parameter overrides (``--params-file``) replace them at declaration.
    on_change : callable(settings, changed_names), optional
        Called after an accepted set request, with the new settings and the names changed.

    Raises
    ------
    ParameterError
        If the overrides are individually valid but inconsistent together (message says why).

    """

    def __init__(self, node: Node, settings: Any, on_change: OnChange | None = None) -> None:
        self._node = node
        self.settings = settings
        self._on_change = on_change
        self._fields = {name: (f, spec) for name, (f, spec) in setting_specs(settings).items()}
        self._declaring = True
        accept_integers_for_doubles(node)
        _widen_overrides(node, {name: parameter_type_for(_default_of(f), spec)
                                for name, (f, spec) in self._fields.items()})
        # Validation first, so that defaults and overrides pass the same checks as live sets.
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._apply)
        node.declare_parameters('', [
            (name, _to_ros(getattr(settings, name)), descriptor_for(name, spec, _default_of(f)))
            for name, (f, spec) in self._fields.items()])
        values = {name: _to_setting(node.get_parameter(name).value, _default_of(f))
                  for name, (f, _) in self._fields.items()}
        self._declaring = False
        try:
            self.settings = with_changes(settings, **values)
        except ValueError as err:
            raise ParameterError(f'{node.get_name()}: inconsistent parameters: {err}') from err

    @property
    def names(self) -> tuple[str, ...]:
        """Return the parameter names this object owns."""
        return tuple(self._fields)

    def _changes(self, params: Iterable[Parameter]) -> dict[str, Any]:
        return {p.name: _to_setting(p.value, _default_of(self._fields[p.name][0]))
                for p in params if p.name in self._fields}

    def _validate(self, params: list[Parameter]) -> SetParametersResult:
        changes = self._changes(params)
        if not changes:
            return SetParametersResult(successful=True)
        try:
            with_changes(self.settings, **changes)
        except ParameterError as err:
            return SetParametersResult(successful=False, reason=str(err))
        except ValueError as err:
            # While declaring one parameter at a time, a cross-field check may fail only
            # because later overrides are not in yet: checked once all are declared.
            if not self._declaring:
                return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    def _apply(self, params: list[Parameter]) -> None:
        changes = self._changes(params)
        if self._declaring or not changes:
            return
        self.settings = with_changes(self.settings, **changes)
        if self._on_change is not None:
            self._on_change(self.settings, frozenset(changes))
