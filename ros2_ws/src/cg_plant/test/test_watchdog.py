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

"""The plant's watchdog arithmetic: waits of a controller, stand-ins, stalls."""
from __future__ import annotations

from cg_plant.watchdog import (InputWatch, STALL_REDISCOVERY_S, STALL_REPORT_S, StallWatch,
                               WATCHDOG_PERIOD_S)
import pytest


def _lockstep(watch, now, pending=True, state_wall=10.0, first_step=False):
    return watch.waited(now, realtime=False, run_wall0=0.0, pending=pending,
                        state_wall=state_wall, first_step=first_step)


def test_lockstep_waits_since_the_unanswered_state():
    watch = InputWatch('u_bl')
    watch.took(True, 9.0)
    assert _lockstep(watch, 12.0) == (2.0, 'no u_bl', False)
    assert _lockstep(watch, 12.0, pending=False)[0] == 0.0


def test_a_row_of_rejected_answers_counts_though_the_stand_ins_keep_the_loop_going():
    watch = InputWatch('u_ad')
    watch.took(True, 1.0)
    watch.took(False, 5.0)
    watch.took(False, 6.0)  # the row started at 5
    assert _lockstep(watch, 11.0, pending=False) == (6.0, 'every u_ad rejected', False)
    watch.took(True, 11.5)
    assert watch.bad_since is None
    assert _lockstep(watch, 12.0, pending=False)[0] == 0.0


def test_the_first_answer_is_due_until_one_came():
    watch = InputWatch('u_bl')
    assert _lockstep(watch, 12.0, first_step=True)[2] is True
    assert watch.waited(12.0, realtime=True, run_wall0=10.0, pending=True, state_wall=0.0,
                        first_step=True) == (2.0, 'no u_bl', True)
    watch.took(True, 11.0)
    assert watch.waited(12.0, realtime=True, run_wall0=10.0, pending=True, state_wall=0.0,
                        first_step=False) == (1.0, 'no u_bl', False)


def test_back_after_a_stall_is_told_once_on_the_first_valid_answer():
    watch = InputWatch('u_ad')
    watch.resumed = 20.0
    assert watch.took(False, 20.1) is None
    assert watch.took(True, 20.25) == pytest.approx(0.25)
    assert watch.took(True, 20.3) is None


def test_shift_moves_only_the_times_that_are_set():
    watch = InputWatch('u_bl')
    watch.shift(1.0)
    assert (watch.seen, watch.bad_since) == (0.0, None)
    watch.took(True, 2.0)
    watch.took(False, 3.0)
    watch.shift(1.5)
    assert (watch.seen, watch.bad_since) == (3.5, 4.5)


def test_stalls_are_gaps_of_the_timer_after_the_start():
    stalls = StallWatch()
    assert stalls.check(1.0, started=True) is None  # the first run: no gap yet
    assert stalls.check(1.0 + WATCHDOG_PERIOD_S, started=True) is None  # on time
    assert stalls.check(2.0, started=False) is None  # before step 0: not counted
    short = stalls.check(2.2, started=True)
    assert short.reported is False and short.grace_s == pytest.approx(short.lost_s)
    assert short.lost_s == pytest.approx(0.2 - 2 * WATCHDOG_PERIOD_S)
    long = stalls.check(2.2 + 5.0, started=True)
    assert long.reported is True and long.gap_s == pytest.approx(5.0)
    assert long.grace_s == pytest.approx(long.lost_s + STALL_REDISCOVERY_S)
    assert (stalls.stalls, stalls.stalled_s) == (1, pytest.approx(5.0))
    assert STALL_REPORT_S < 5.0
