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
QoS policies and profiles from their text names ('reliable', 'transient_local'), by rclpy's API.

The project writes QoS as text (``cg_common.interfaces.QOS``, a bag's ``offered_qos_profiles``):
the short keys of rclpy's policy enums, as ``ros2 topic pub --qos-reliability`` takes them.
``policy`` turns one into the enum member with rclpy's own ``get_from_short_key``;
``qos_profile`` builds a keep-last profile on rclpy's default preset. A bad name is a
``QosError`` that says what was given and what is accepted.
"""
from __future__ import annotations

from cg_common.errors import ParameterError
from rclpy.duration import Duration
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSPolicyEnum, QoSPresetProfiles,
                       QoSProfile, ReliabilityPolicy)

__all__ = ['QosError', 'policy', 'qos_profile']


class QosError(ParameterError):
    """A QoS policy name or depth that rclpy has no use for."""


def policy(kind: type[QoSPolicyEnum], name: str) -> QoSPolicyEnum:
    """
    Return the member of ``kind`` (e.g. ``ReliabilityPolicy``) whose short key is ``name``.

    ``name`` is case-insensitive ('reliable', 'BEST_EFFORT', 'transient_local', ...). 'unknown'
    (what discovery reports when it cannot tell) is refused: nothing can request it.
    """
    accepted = [k for k in kind.short_keys() if k != 'unknown']
    if not isinstance(name, str) or name.lower() not in accepted:
        raise QosError(f'{kind.__name__}: unknown name {name!r}; expected one of {accepted}')
    return kind(kind.get_from_short_key(name))


def qos_profile(reliability: str = 'reliable', durability: str = 'volatile',
                depth: int = 10, lease_s: float | None = None) -> QoSProfile:
    """
    Return a keep-last ``depth`` profile with the named reliability and durability.

    The other policies (deadline, lifespan, liveliness) are those of rclpy's default preset
    (``QoSPresetProfiles.DEFAULT``: keep last 10, reliable, volatile), which the defaults here
    reproduce; ``lease_s`` sets a finite liveliness lease duration (s) instead of the preset's
    infinite one (``cg_common.interfaces.GRAPH_LEASE_S``).
    """
    if isinstance(depth, bool) or not isinstance(depth, int) or depth < 1:
        raise QosError(f'QoS depth must be an integer >= 1; found {depth!r}')
    base = QoSPresetProfiles.DEFAULT.value
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=policy(ReliabilityPolicy, reliability),
                      durability=policy(DurabilityPolicy, durability),
                      deadline=base.deadline, lifespan=base.lifespan,
                      liveliness=base.liveliness,
                      liveliness_lease_duration=(base.liveliness_lease_duration
                                                 if lease_s is None
                                                 else Duration(seconds=lease_s)))
