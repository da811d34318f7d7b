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
Pair each sensed state y_k with the reference r_k of the same stamp (pure, no rclpy).

The controller nodes receive /plant/state and /reference on separate topics; a sample is ready
when both values stamped t_k are in. Samples are released in stamp order; anything older than the
last released stamp is stale and dropped.
"""
from __future__ import annotations

import numpy as np

__all__ = ['SamplePairing']


class SamplePairing:
    """Buffers of y and r by integer-ns stamp; ``ready()`` pops the complete pairs in order."""

    def __init__(self) -> None:
        self._y: dict[int, np.ndarray] = {}
        self._r: dict[int, float] = {}
        self.last_ns: int | None = None
        self.stale = 0

    def _is_stale(self, t_ns: int) -> bool:
        if self.last_ns is not None and t_ns <= self.last_ns:
            self.stale += 1
            return True
        return False

    def add_state(self, t_ns: int, y: np.ndarray) -> None:
        """Store the sensed state stamped ``t_ns``."""
        if not self._is_stale(t_ns):
            self._y[t_ns] = y

    def add_reference(self, t_ns: int, r: float) -> None:
        """Store the reference stamped ``t_ns`` (it may arrive before or after the state)."""
        if self.last_ns is None or t_ns > self.last_ns:
            self._r[t_ns] = float(r)

    def ready(self) -> list[tuple[int, np.ndarray, float]]:
        """Pop every (t_ns, y, r) whose y and r are both in, oldest first."""
        out = []
        for t_ns in sorted(t for t in self._y if t in self._r):
            out.append((t_ns, self._y.pop(t_ns), self._r.pop(t_ns)))
            self.last_ns = t_ns
        if out:
            self._y = {t: v for t, v in self._y.items() if t > self.last_ns}
            self._r = {t: v for t, v in self._r.items() if t > self.last_ns}
        return out

    @property
    def waiting(self) -> int:
        """Return the number of states waiting for their reference."""
        return len(self._y)
