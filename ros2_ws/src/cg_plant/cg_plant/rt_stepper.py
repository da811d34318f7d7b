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

"""The plant's real-time step thread: one step per absolute deadline t0 + k * period."""
from __future__ import annotations

import threading
from typing import Callable, ContextManager

from cg_common.deadline import DeadlineLoop, set_timer_slack_ns, Tick

__all__ = ['RealTimeStepper']


class RealTimeStepper:
    """
    Call ``step(tick)`` once per deadline in a thread of its own, holding ``lock``.

    The deadlines are absolute (``cg_common.deadline.DeadlineLoop``, as ros2_control's update
    loop; not an rclpy timer): a step that ends after the next deadline skips it (``Tick``
    counts it), so the schedule does not drift. The thread ends when ``stop()`` is called or,
    checked under the lock before each step, ``done()`` is True.
    """

    def __init__(self, lock: ContextManager, step: Callable[[Tick], None],
                 done: Callable[[], bool]) -> None:
        self._lock = lock
        self._step = step
        self._done = done
        self._halt = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def running(self) -> bool:
        """Return True once ``start`` was called."""
        return self._thread is not None

    def start(self, rate_hz: float) -> None:
        """Start the step thread at ``rate_hz``; the first deadline is one period from now."""
        loop = DeadlineLoop(int(round(1e9 / rate_hz)))
        self._thread = threading.Thread(target=self._run, args=(loop,), name='plant-step',
                                        daemon=True)
        self._thread.start()

    def _run(self, loop: DeadlineLoop) -> None:
        set_timer_slack_ns(1)  # wake-ups not merged (a SCHED_FIFO thread has no slack anyway)
        while not self._halt.is_set():
            tick = loop.wait()
            with self._lock:
                if self._halt.is_set() or self._done():
                    return
                self._step(tick)

    def stop(self) -> None:
        """End the step thread (it finishes the step it is in); safe to call from it."""
        self._halt.set()
        thread = self._thread
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout=5.0)
