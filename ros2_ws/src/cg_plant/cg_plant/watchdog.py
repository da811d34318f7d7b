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

"""The plant's watchdog arithmetic: how long a controller has not served the loop, and stalls."""
from __future__ import annotations

from typing import NamedTuple

__all__ = ['InputWatch', 'Stall', 'STALL_REDISCOVERY_S', 'STALL_REPORT_S', 'StallWatch',
           'WATCHDOG_PERIOD_S']

#: Period of the plant's watchdog timer (s).
WATCHDOG_PERIOD_S = 0.02
#: A gap of the watchdog timer longer than this is a stall of the plant's own process: reported.
STALL_REPORT_S = 0.5
#: After a reported stall the controllers get this long on top of their timeouts: a stall longer
#: than the DDS participant lease (4 s with config/fastdds_graph.xml) makes the plant and the
#: controllers drop each other until DDS matches them again, and no controller can answer
#: meanwhile. The plant logs how long it took ("u_ad back ... s after the stall"); the figures
#: and the test that measures them: docs/faults.md, "the plant itself stalls".
STALL_REDISCOVERY_S = 3.0


class InputWatch:
    """
    One controller input (u_bl or u_ad) as the watchdog sees it; times are monotonic s.

    ``seen``: the arrival of its last valid answer (0: none yet); ``bad_since``: the first of an
    unbroken row of rejected answers (None: the last one was valid); ``resumed``: the end of the
    last stall, until the first valid answer after it.
    """

    def __init__(self, name: str) -> None:
        self.name = name
        self.seen = 0.0
        self.bad_since: float | None = None
        self.resumed: float | None = None

    def took(self, valid: bool, now: float) -> float | None:
        """
        Note an answer of this run arriving at ``now``.

        Return how long after the last stall the first valid answer came (else None): a
        rejected answer stands in for the step, but does not show the controller alive.
        """
        if not valid:
            if self.bad_since is None:
                self.bad_since = now
            return None
        self.seen, self.bad_since = now, None
        resumed, self.resumed = self.resumed, None
        return None if resumed is None else now - resumed

    def shift(self, extra_s: float) -> None:
        """Move the times that are set later by ``extra_s`` (a stall does not count)."""
        if self.seen:
            self.seen += extra_s
        if self.bad_since:
            self.bad_since += extra_s

    def waited(self, now: float, *, realtime: bool, run_wall0: float, pending: bool,
               state_wall: float, first_step: bool) -> tuple[float, str, bool]:
        """
        Return (how long the controller has not served the loop, why, first answer still due).

        Real time: since its last valid answer (or the clock's start, ``run_wall0``). Lock-step:
        since the state it has not answered yet (``pending``: sent at ``state_wall``), or since
        the first of an unbroken row of rejected answers (the stand-ins keep the lock-step
        going, they do not make the controller alive). ``first_step``: the run is at step 0.
        """
        what, seen, bad_since = self.name, self.seen, self.bad_since
        if realtime:
            why = f'every {what} rejected' if bad_since is not None else f'no {what}'
            return now - max(seen, run_wall0), why, seen == 0.0
        waiting = now - state_wall if pending else 0.0
        rejected = now - bad_since if bad_since is not None else 0.0
        why = f'every {what} rejected' if rejected >= waiting else f'no {what}'
        return max(waiting, rejected), why, first_step and seen == 0.0


class Stall(NamedTuple):
    """A gap of the watchdog timer: time in which the plant's own process did not run (s)."""

    #: The gap between two runs of the watchdog.
    gap_s: float
    #: The part of it beyond the timer's period (twice WATCHDOG_PERIOD_S).
    lost_s: float
    #: What the controllers' waits are moved by: ``lost_s``, plus STALL_REDISCOVERY_S if
    #: ``reported``.
    grace_s: float
    #: The gap is at least STALL_REPORT_S: reported and counted.
    reported: bool


class StallWatch:
    """Find the stalls of the plant's process from the runs of its watchdog timer."""

    def __init__(self) -> None:
        self._last = 0.0
        self.stalls = 0
        self.stalled_s = 0.0

    def check(self, now: float, started: bool) -> Stall | None:
        """Note a run of the watchdog at ``now``; return the stall before it, if any."""
        gap = now - self._last if self._last else 0.0
        self._last = now
        lost = gap - 2 * WATCHDOG_PERIOD_S
        if not started or lost <= 0.0:
            return None
        reported = gap >= STALL_REPORT_S
        if reported:
            self.stalls += 1
            self.stalled_s += gap
        return Stall(gap, lost, lost + (STALL_REDISCOVERY_S if reported else 0.0), reported)
