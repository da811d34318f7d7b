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
"""
from __future__ import annotations

from typing import Any

from cg_common.validation import check_scalar

__all__ = ['Engagement']

#: A fade level this close to 0 or 1 is 0 or 1 (rounding of the summed steps).
_SNAP = 1e-9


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
        out = u_ad if self.level == 1.0 else 0.0 if self.level == 0.0 else self.level * u_ad
        cfg = self.law.settings
        time_s = cfg.engage_time_s if self.engaged else cfg.disengage_time_s
        level = self.level + (dt_s / time_s if time_s else 1.0) * (1 if self.engaged else -1)
        # the summed steps end within rounding of 0 or 1: snap (one step, dt/T, is far larger)
        self.level = 1.0 if level >= 1.0 - _SNAP else 0.0 if level <= _SNAP else level
        return out
