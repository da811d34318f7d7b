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

"""The one QoS text -> rclpy policy helper (``cg_common.ros_qos``)."""
from __future__ import annotations

from cg_common.errors import ParameterError
from cg_common.interfaces import QOS
from cg_common.ros_node import publisher_qos, subscriber_qos
from cg_common.ros_qos import policy, qos_profile, QosError
import pytest
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSPresetProfiles, ReliabilityPolicy


@pytest.mark.parametrize('kind, name, member', [
    (ReliabilityPolicy, 'reliable', ReliabilityPolicy.RELIABLE),
    (ReliabilityPolicy, 'BEST_EFFORT', ReliabilityPolicy.BEST_EFFORT),
    (DurabilityPolicy, 'transient_local', DurabilityPolicy.TRANSIENT_LOCAL),
    (DurabilityPolicy, 'volatile', DurabilityPolicy.VOLATILE),
    (HistoryPolicy, 'keep_all', HistoryPolicy.KEEP_ALL),
])
def test_short_keys_are_rclpys(kind, name, member) -> None:
    assert policy(kind, name) is member


@pytest.mark.parametrize('name', ['relable', 'unknown', '', 1, None])
def test_a_bad_name_says_what_is_accepted(name) -> None:
    with pytest.raises(QosError, match=r'ReliabilityPolicy: unknown name .*; expected one of '
                       r"\['system_default', 'reliable', 'best_effort', 'best_available'\]"):
        policy(ReliabilityPolicy, name)
    assert issubclass(QosError, ParameterError)


@pytest.mark.parametrize('depth', [0, -1, 2.0, True])
def test_a_bad_depth_is_refused(depth) -> None:
    with pytest.raises(QosError, match='depth must be an integer >= 1'):
        qos_profile(depth=depth)


def test_the_defaults_are_rclpys_default_preset() -> None:
    assert qos_profile() == QoSPresetProfiles.DEFAULT.value


def test_the_graph_profiles_follow_interfaces_qos() -> None:
    for topic, (reliability, durability, depth) in QOS.items():
        for profile, want_depth in ((publisher_qos(topic), depth),
                                    (subscriber_qos(topic, newest_only=True), 1)):
            assert profile.reliability.name.lower() == reliability
            assert profile.durability.name.lower() == durability
            assert (profile.history, profile.depth) == (HistoryPolicy.KEEP_LAST, want_depth)


def test_only_the_graph_publishers_offer_what_the_graph_subscriptions_request() -> None:
    """
    Check who offers the liveliness lease the graph's subscriptions request.

    The lease (interfaces.GRAPH_LEASE_S): per-step topics only, not /reference of an external
    reference, not ROS's default QoS (ros2 topic pub).
    """
    from cg_common.interfaces import ADMITTED_TOPICS, GRAPH_LEASE_S
    from cg_common.ros_node import admitted

    lease = GRAPH_LEASE_S * 1_000_000_000
    for topic in QOS:
        want = lease if topic in ADMITTED_TOPICS else 0
        assert publisher_qos(topic).liveliness_lease_duration.nanoseconds == want, topic
        assert subscriber_qos(topic).liveliness_lease_duration.nanoseconds == want, topic
        assert admitted(publisher_qos(topic)) == (topic in ADMITTED_TOPICS)
    assert subscriber_qos('/reference', any_publisher=True).liveliness_lease_duration \
        .nanoseconds == 0
    assert not admitted(QoSPresetProfiles.DEFAULT.value)
