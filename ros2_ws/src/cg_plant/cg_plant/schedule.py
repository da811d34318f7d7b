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
c.g. schedules s(t): constant, linear drift (fuel burn) and step (store release).

Time is in seconds; s is the normalised c.g. position (0 forward, 1 aft). ``positions`` is each
schedule's one implementation, on an array of times (the batched study kernel); ``position`` is
its single-sample form (the plant).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping, Protocol

from cg_common.errors import ParameterError
from cg_common.validation import check_scalar
import numpy as np

__all__ = ['CG_SCHEDULE_KINDS', 'CgSchedule', 'ConstantCg', 'LinearDriftCg', 'StepCg',
           'make_schedule']


class CgSchedule(Protocol):
    """Anything with ``position(t_s) -> s`` and ``positions(t_s array) -> s array``."""

    def position(self, t_s: float) -> float:
        """Return the c.g. position s in [0, 1] at time ``t_s``."""

    def positions(self, t_s: np.ndarray) -> np.ndarray:
        """Return the c.g. positions at the times ``t_s`` (s)."""


class _Vectorised:
    """``position`` from ``positions``: one implementation per schedule."""

    def position(self, t_s: float) -> float:
        """Return the c.g. position s in [0, 1] at time ``t_s``."""
        return float(self.positions(np.array([float(t_s)]))[0])


@dataclass(frozen=True)
class ConstantCg(_Vectorised):
    """The c.g. stays at ``s``."""

    s: float = 0.0

    def __post_init__(self) -> None:
        check_scalar('s', self.s, lo=0.0, hi=1.0)

    def positions(self, t_s: np.ndarray) -> np.ndarray:
        """Return ``s`` at every time."""
        return np.full(np.shape(t_s), float(self.s))


@dataclass(frozen=True)
class LinearDriftCg(_Vectorised):
    """s moves linearly from ``s_start`` to ``s_end`` over [t_start_s, t_end_s] (fuel burn)."""

    s_start: float = 0.0
    s_end: float = 1.0
    t_start_s: float = 0.0
    t_end_s: float = 300.0

    def __post_init__(self) -> None:
        check_scalar('s_start', self.s_start, lo=0.0, hi=1.0)
        check_scalar('s_end', self.s_end, lo=0.0, hi=1.0)
        check_scalar('t_start_s', self.t_start_s, lo=0.0)
        check_scalar('t_end_s', self.t_end_s, lo=self.t_start_s, lo_open=True)

    def positions(self, t_s: np.ndarray) -> np.ndarray:
        """Return s at the times ``t_s``: s_start, the linear drift, then s_end."""
        t = np.asarray(t_s, dtype=float)
        frac = (t - self.t_start_s) / (self.t_end_s - self.t_start_s)
        mid = self.s_start + frac * (self.s_end - self.s_start)
        return np.where(t <= self.t_start_s, float(self.s_start),
                        np.where(t >= self.t_end_s, float(self.s_end), mid))


@dataclass(frozen=True)
class StepCg(_Vectorised):
    """s jumps from ``s_before`` to ``s_after`` at ``t_step_s`` (store release)."""

    s_before: float = 0.0
    s_after: float = 1.0
    t_step_s: float = 100.0

    def __post_init__(self) -> None:
        check_scalar('s_before', self.s_before, lo=0.0, hi=1.0)
        check_scalar('s_after', self.s_after, lo=0.0, hi=1.0)
        check_scalar('t_step_s', self.t_step_s, lo=0.0)

    def positions(self, t_s: np.ndarray) -> np.ndarray:
        """Return s_before before t_step_s, s_after from it on."""
        t = np.asarray(t_s, dtype=float)
        return np.where(t >= self.t_step_s, float(self.s_after), float(self.s_before))


CG_SCHEDULE_KINDS: dict[str, type] = {
    'constant': ConstantCg,
    'linear': LinearDriftCg,
    'step': StepCg,
}


def make_schedule(spec: Mapping[str, Any] | float | CgSchedule) -> CgSchedule:
    """Build a schedule from ``{'kind': 'linear', 's_start': 0, ...}``, a number, or a schedule."""
    if hasattr(spec, 'position'):
        return spec  # type: ignore[return-value]
    if isinstance(spec, (int, float)) and not isinstance(spec, bool):
        return ConstantCg(float(spec))
    if not isinstance(spec, Mapping):
        raise ParameterError(f'c.g. schedule must be a mapping or a number; found {spec!r}')
    fields = dict(spec)
    kind = fields.pop('kind', 'constant')
    if kind not in CG_SCHEDULE_KINDS:
        raise ParameterError(
            f'unknown c.g. schedule kind {kind!r}; expected one of {sorted(CG_SCHEDULE_KINDS)}')
    try:
        return CG_SCHEDULE_KINDS[kind](**fields)
    except TypeError as err:
        raise ParameterError(f'bad fields for c.g. schedule {kind!r}: {err}') from err
