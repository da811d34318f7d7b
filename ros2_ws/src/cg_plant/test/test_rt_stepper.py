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

"""The plant's real-time step thread, on a fast period: steps under the lock, ends, stops."""
from __future__ import annotations

import threading
import time

from cg_plant.rt_stepper import RealTimeStepper


def test_steps_holding_the_lock_until_done():
    lock = threading.Lock()
    ticks = []

    def step(tick):
        assert lock.locked()
        ticks.append(tick)

    stepper = RealTimeStepper(lock, step, lambda: len(ticks) >= 5)
    assert not stepper.running
    stepper.start(1000.0)
    assert stepper.running
    end = time.monotonic() + 5.0
    while len(ticks) < 5 and time.monotonic() < end:
        time.sleep(0.01)
    stepper.stop()
    assert len(ticks) == 5
    assert all(t.deadline_ns > 0 for t in ticks)


def test_stop_ends_the_thread_and_may_be_called_twice():
    ticks = []
    stepper = RealTimeStepper(threading.Lock(), ticks.append, lambda: False)
    stepper.start(500.0)
    time.sleep(0.05)
    stepper.stop()
    count = len(ticks)
    time.sleep(0.02)
    assert len(ticks) == count
    stepper.stop()


def test_stop_before_start_is_harmless():
    RealTimeStepper(threading.Lock(), lambda tick: None, lambda: False).stop()
