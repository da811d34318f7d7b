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
Engaging and disengaging the augmentation without a kick: the fade of u_ad and the gains.

``Engagement`` wraps one ``AdaptiveLaw``. Disengaged, u_ad fades out linearly to exactly 0 over
``disengage_time_s`` and the gains are held (the law's reference model and, for the composite
law, its estimator keep running: they only watch). Engaged again, the reference model starts
from the sensed state (``AdaptiveLaw.start_from``: the error starts at zero), the gains are kept
or start from zero (``engage_keep_gains``) and u_ad fades in over ``engage_time_s``. The times
and the choice are ``MracSettings`` fields, read at every sample (live parameters of the node).
``BatchEngagement`` does the same for a batch of scenarios (the study kernel), with the same
fade arithmetic (``faded``, ``next_level``), so a scenario gives the same bits in both.
"""
from __future__ import annotations

from typing import Any

from cg_common.validation import check_scalar
from cg_mrac.elementwise import ARRAY, Ops, SCALAR
import numpy as np

__all__ = ['BatchEngagement', 'Engagement', 'faded', 'next_level']

#: A fade level this close to 0 or 1 is 0 or 1 (rounding of the summed steps).
_SNAP = 1e-9


def faded(u_ad: Any, level: Any, ops: Ops = SCALAR) -> Any:
    """Return the share ``level`` (0 to 1) of ``u_ad``: u_ad itself at 1, exactly 0 at 0."""
    return ops.where(level == 1.0, u_ad, ops.where(level == 0.0, 0.0, level * u_ad))


def next_level(level: Any, engaged: Any, engage_time_s: Any, disengage_time_s: Any,
               dt_s: float, ops: Ops = SCALAR) -> Any:
    """
    Return the fade level one sample of ``dt_s`` (s) later: up while engaged, down while not.

    Up over ``engage_time_s``, down over ``disengage_time_s`` (s; 0: at once). The summed steps
    end within rounding of 0 or 1, so the level snaps there (one step, dt/T, is far larger).
    """
    time_s = ops.where(engaged, engage_time_s, disengage_time_s)
    rate = ops.where(time_s > 0.0, dt_s / ops.where(time_s > 0.0, time_s, 1.0), 1.0)
    level = level + ops.where(engaged, rate, -rate)
    return ops.where(level >= 1.0 - _SNAP, 1.0, ops.where(level <= _SNAP, 0.0, level))


class Engagement:
    """
    The engagement state of one law and the share of its u_ad that is applied (0 to 1).

    Parameters
    ----------
    law : the ``cg_mrac.laws.AdaptiveLaw`` whose u_ad is faded; its settings hold
        ``engage_time_s``, ``disengage_time_s`` (s) and ``engage_keep_gains``.
    engaged : whether the run starts engaged (then fully: no fade at the start).

    """

    def __init__(self, law: Any, engaged: bool = True) -> None:
        self.law = law
        self.engaged = bool(engaged)
        #: The share of u_ad applied at the next sample (1: all of it; 0: none).
        self.level = 1.0 if self.engaged else 0.0
        law.hold_gains(not self.engaged)

    def engage(self, measurement, r: float, dt_s: float, u_prev: float = 0.0) -> None:
        """
        Engage from the next sample on: start from the sensed state, fade in (no-op if engaged).

        ``measurement`` = [alpha, q] (rad, rad/s) and ``r`` (rad) are this sample's, ``u_prev``
        (rad) the elevator applied over the last one, ``dt_s`` (s) the sample time.
        """
        if self.engaged:
            return
        self.engaged = True
        if not self.law.settings.engage_keep_gains:
            self.law.reset_gains()
        self.law.start_from(measurement, r, dt_s, u_prev)
        self.law.hold_gains(False)

    def join(self, measurement, r: float, dt_s: float, u_prev: float = 0.0) -> None:
        """
        Join a run under way (a respawned or late MRAC): start from the sensed state, fade in.

        Arguments as ``engage``. The reference model starts from the measurement (a model at
        rest while alpha holds the command would make the error, and u_ad, kick); engaged, u_ad
        fades in over ``engage_time_s`` as at any engage.
        """
        self.law.start_from(measurement, r, dt_s, u_prev)
        if self.engaged:
            self.level = 0.0

    def disengage(self) -> None:
        """Disengage from this sample on: the gains are held, u_ad fades out (no-op if not)."""
        if not self.engaged:
            return
        self.engaged = False
        self.law.hold_gains(True)

    def apply(self, u_ad: float, dt_s: float) -> float:
        """
        Return the u_ad (rad) to apply this sample, then move the fade on by ``dt_s`` (s).

        The fade is linear: 0 to 1 over ``engage_time_s``, 1 to 0 over ``disengage_time_s``
        (0 s: at once); once it reached 0 the applied u_ad is exactly 0.
        """
        dt_s = check_scalar('dt_s', dt_s, lo=0.0, lo_open=True)
        out = faded(u_ad, self.level)
        cfg = self.law.settings
        self.level = next_level(self.level, self.engaged, cfg.engage_time_s,
                                cfg.disengage_time_s, dt_s)
        return out


class BatchEngagement:
    """
    ``Engagement`` for a batch: one engagement state and fade level per scenario.

    Parameters
    ----------
    laws : the batch's laws: ``settings`` (one ``MracSettings`` per scenario),
        ``start_from(y0, y1, r, u_prev, dt_s, mask)``, ``reset_gains(mask)`` and
        ``hold_gains(held)``, as ``cg_mrac.law_core.LawCore`` has them (arrays of B).

    Notes
    -----
    Every scenario starts engaged, as ``Engagement`` does by default; ``engage`` and
    ``disengage`` act on the scenarios where their mask holds and do nothing to those already
    in that state.

    """

    def __init__(self, laws: Any) -> None:
        self.laws = laws
        cfgs = laws.settings
        self.engage_time_s = np.array([c.engage_time_s for c in cfgs], dtype=float)
        self.disengage_time_s = np.array([c.disengage_time_s for c in cfgs], dtype=float)
        self.keep_gains = np.array([c.engage_keep_gains for c in cfgs], dtype=bool)
        self.engaged = np.ones(len(cfgs), dtype=bool)
        self.level = np.ones(len(cfgs))

    def engage(self, mask, y0, y1, r, u_prev, dt_s: float) -> None:
        """Engage where ``mask`` holds (as ``Engagement.engage``, arrays of B)."""
        mask = np.asarray(mask, dtype=bool) & ~self.engaged
        if not mask.any():
            return
        self.engaged = self.engaged | mask
        self.laws.reset_gains(mask & ~self.keep_gains)
        self.laws.start_from(y0, y1, r, u_prev, dt_s, mask)
        self.laws.hold_gains(~self.engaged)

    def disengage(self, mask) -> None:
        """Disengage where ``mask`` holds (as ``Engagement.disengage``)."""
        mask = np.asarray(mask, dtype=bool) & self.engaged
        if not mask.any():
            return
        self.engaged = self.engaged & ~mask
        self.laws.hold_gains(~self.engaged)

    def apply(self, u_ad: np.ndarray, dt_s: float) -> np.ndarray:
        """Return the u_ad (rad, B) to apply this sample, then move the fades on by ``dt_s``."""
        out = faded(u_ad, self.level, ARRAY)
        self.level = next_level(self.level, self.engaged, self.engage_time_s,
                                self.disengage_time_s, dt_s, ARRAY)
        return out
