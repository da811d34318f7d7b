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
Node-level tunables that are not part of the control problem: time mode, rates, timeouts.

``PlantNodeSettings`` are the plant node's run parameters (lock-step / real-time, run length,
fault timeouts); the settings every node shares are in ``cg_common.node_settings``. Declared as
a settings dataclass so the node turns it into ROS parameters and the README table is generated
from it.
"""
from __future__ import annotations

from dataclasses import dataclass

from cg_common.settings import setting, validate_settings

__all__ = ['MODES', 'PlantNodeSettings', 'ReferenceNodeSettings']

MODES = ('lockstep', 'realtime')


@dataclass(frozen=True)
class PlantNodeSettings:
    """How the plant node runs the simulation (time mode, run length, fault handling)."""

    mode: str = setting('lockstep', "Time mode: 'lockstep' (advance when u_bl and u_ad for t_k "
                        "arrived) or 'realtime' (a step thread on absolute deadlines, "
                        'zero-order hold)',
                        choices=MODES, read_only=True)
    rate_hz: float = setting(0.0, 'Real-time mode step rate (0: 1/dt_s, i.e. true real time)',
                             unit='Hz', lo=0.0, hi=1.0e5, read_only=True)
    duration_s: float = setting(200.0, 'Run length in simulation time; the run has '
                                'round(duration_s / dt_s) steps', unit='s', lo=0.0,
                                lo_open=True, hi=1.0e6, read_only=True)
    mrac_enabled: bool = setting(True, 'Expect u_ad from the MRAC node (false: baseline alone)',
                                 read_only=True)
    reference_enabled: bool = setting(True, "Wait for the graph's reference node before step 0 "
                                      '(false: the controllers take r from an outside '
                                      'publisher, their parameter external_reference)',
                                      read_only=True)
    mrac_timeout_s: float = setting(1.0, 'Wall time without a valid u_ad (none, or every one '
                                    'rejected) after which the plant goes on with u_ad = 0 '
                                    '(MRAC lost); time the plant itself was stalled does not '
                                    'count', unit='s', lo=0.0, lo_open=True, hi=600.0)
    baseline_timeout_s: float = setting(5.0, 'Wall time without a valid u_bl (none, or every one '
                                        'rejected) after which the run ends with an error '
                                        '(baseline lost); time the plant itself was stalled '
                                        'does not count', unit='s', lo=0.0, lo_open=True,
                                        hi=3600.0)
    start_timeout_s: float = setting(60.0, 'Wall time allowed for the graph to come up and '
                                     'answer step 0', unit='s', lo=0.0, lo_open=True, hi=3600.0)
    wait_for: str = setting('', 'Comma-separated names of extra nodes (e.g. recorder) that '
                            'must subscribe /plant/state or /plant/applied before step 0',
                            read_only=True)
    wait_for_settle_s: float = setting(3.0, 'Wall time the plant still waits, once every node '
                                       'in wait_for is up, before step 0: DDS discovery between '
                                       'the other publishers and e.g. the recorder completes '
                                       'in the meantime', unit='s', lo=0.0, hi=60.0,
                                       read_only=True)
    diagnostics_period_s: float = setting(1.0, 'Period of the /diagnostics status', unit='s',
                                          lo=0.05, hi=60.0, read_only=True)
    resend_period_s: float = setting(0.5, 'Lock-step: wall time after which the plant sends y_k '
                                     'again while it waits for the inputs of step k, so a node '
                                     'restarted mid-run picks the loop up (0: never)', unit='s',
                                     lo=0.0, hi=60.0)

    def __post_init__(self) -> None:
        validate_settings(self)

    def extra_nodes(self) -> tuple[str, ...]:
        """Return the node names listed in ``wait_for``."""
        return tuple(n.strip() for n in self.wait_for.split(',') if n.strip())


@dataclass(frozen=True)
class ReferenceNodeSettings:
    """How far ahead of the plant the reference node publishes r (its read-only parameter)."""

    ahead_samples: int = setting(1, 'On the state stamped t_k, publish r up to t_k + this many '
                                 'samples (r is a function of time alone): the controllers '
                                 'hold r well before the states that need it. A live change of '
                                 'the reference acts from the first sample not yet published '
                                 '(logged)', lo=1, hi=500, read_only=True)

    def __post_init__(self) -> None:
        validate_settings(self)
