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
Which graph a sample comes from: the run id in header.frame_id (pure, no rclpy).

Two cg-mrac graphs on one ROS domain publish on the same topics, and rclpy 7.1.6's message info
carries no publisher GID, so every per-step sample names its graph: ``header.frame_id`` holds the
run id. The supervisor and the launch file give every node of a run the same ``run_id``
parameter; a plant started without one makes one up (``new_run_id``); a controller or reference
node started without one adopts the run id of the first /plant/state it takes, and re-adopts
when a new plant run starts (its first sample is stamped 0): restarting only the plant works.
A sample with another run id is foreign: counted, reported, never used.
"""
from __future__ import annotations

import secrets

__all__ = ['NEW_RUN', 'OWN', 'FOREIGN', 'RunSource', 'new_run_id']

OWN = 'own'
FOREIGN = 'foreign'
NEW_RUN = 'new_run'


def new_run_id() -> str:
    """Return a fresh run id (``run-`` and 8 hex digits)."""
    return f'run-{secrets.token_hex(4)}'


class RunSource:
    """
    The run whose samples a node takes, fixed or adopted from the plant.

    Parameters
    ----------
    run_id : str
        The configured run id; empty: adopt the plant's (see module docstring).

    """

    def __init__(self, run_id: str = '') -> None:
        self.fixed = bool(run_id)
        self.run_id: str | None = run_id or None
        self.foreign = 0
        self.runs = 0  # runs started (adopted or restarted) so far

    def classify_state(self, frame_id: str | None, t_ns: int | None,
                       last_ns: int | None) -> str:
        """
        Classify a /plant/state sample: ``OWN``, ``FOREIGN`` or ``NEW_RUN`` (adopt, reset).

        ``last_ns`` is the newest stamp this node took in the current run (None: none yet). A
        sample stamped 0 after later ones is a new run of the plant; with an adopted run id, a
        sample of another run id starts a new run only at stamp 0 (a plant's first step), any
        other is foreign. A sample with no readable frame_id or stamp is foreign.
        """
        if frame_id is None or t_ns is None:
            self.foreign += 1
            return FOREIGN
        if self.run_id is None:
            return NEW_RUN
        restart = t_ns == 0 and last_ns is not None and last_ns > 0
        if frame_id == self.run_id:
            return NEW_RUN if restart else OWN
        if not self.fixed and t_ns == 0:
            return NEW_RUN
        self.foreign += 1
        return FOREIGN

    def adopt(self, frame_id: str) -> None:
        """Take ``frame_id`` as the current run (after ``NEW_RUN``)."""
        if not self.fixed:
            self.run_id = frame_id
        self.runs += 1
