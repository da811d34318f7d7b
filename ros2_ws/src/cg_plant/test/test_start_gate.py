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

"""The plant's start gate on a fake graph: the handshake and the other-graph check, no DDS."""
from __future__ import annotations

from types import SimpleNamespace

from cg_common.interfaces import MATCHED_KEY, NODE_NAMES
from cg_plant.node_settings import PlantNodeSettings
from cg_plant.start_gate import (DISCOVERY_S, domain_text, GHOST_GRACE_S, INCOMPLETE,
                                 OTHER_GRAPH, START, StartGate, WAIT)
import pytest

GRAPH_LEASE = object()  # the offered QoS of a graph publisher (the fake ``admitted`` says so)


class FakeGraph:
    """Node names, publishers and subscriptions per topic, as a node's graph queries give."""

    def __init__(self) -> None:
        self.names: list[str] = []
        self.pubs: dict[str, list[SimpleNamespace]] = {}
        self.subs: dict[str, list[str]] = {}

    def get_node_names_and_namespaces(self):
        return [(n, '/') for n in self.names]

    def get_publishers_info_by_topic(self, topic):
        return self.pubs.get(topic, [])

    def get_subscriptions_info_by_topic(self, topic):
        return [SimpleNamespace(node_name=n) for n in self.subs.get(topic, [])]

    def publisher(self, node: str, topic: str, graph: bool = True) -> None:
        self.pubs.setdefault(topic, []).append(
            SimpleNamespace(node_name=node, qos_profile=GRAPH_LEASE if graph else None))


class FakePublisher:
    def __init__(self, graph: FakeGraph, topic: str) -> None:
        self._graph, self._topic = graph, topic

    def get_subscription_count(self) -> int:
        return len(self._graph.subs.get(self._topic, []))


def _gate(graph: FakeGraph, **settings) -> StartGate:
    params = SimpleNamespace(settings=PlantNodeSettings(**settings))
    return StartGate(graph, FakePublisher(graph, '/plant/state'),
                     FakePublisher(graph, '/plant/applied'), params, mrac_enabled=True,
                     admitted=lambda qos: qos is GRAPH_LEASE, now=0.0)


def _full_graph() -> FakeGraph:
    graph = FakeGraph()
    nodes = [NODE_NAMES[n] for n in ('baseline', 'reference', 'mrac')]
    graph.names = [NODE_NAMES['plant']] + nodes
    graph.subs['/plant/state'] = list(nodes)
    graph.publisher(NODE_NAMES['plant'], '/plant/state')
    graph.publisher(NODE_NAMES['baseline'], '/baseline/output')
    return graph


def test_domain_text_is_the_domain_ros_takes(monkeypatch):
    monkeypatch.setenv('ROS_DOMAIN_ID', '117')
    assert domain_text() == 'ROS_DOMAIN_ID=117'
    monkeypatch.setenv('ROS_DOMAIN_ID', '')
    assert domain_text() == 'ROS_DOMAIN_ID=0'


def test_starts_once_every_node_is_subscribed_and_discovery_had_its_time():
    gate = _gate(_full_graph())
    assert gate.expected_nodes() == {NODE_NAMES[n] for n in ('baseline', 'reference', 'mrac')}
    assert gate.verdict(DISCOVERY_S - 0.01) == WAIT
    assert gate.verdict(DISCOVERY_S) == START


def test_a_missing_node_ends_the_wait_after_the_start_timeout():
    graph = _full_graph()
    graph.subs['/plant/state'].remove(NODE_NAMES['mrac'])
    gate = _gate(graph, start_timeout_s=10.0)
    assert gate.verdict(DISCOVERY_S) == WAIT
    assert gate.verdict(10.01) == INCOMPLETE
    assert gate.missing == {NODE_NAMES['mrac']}


def test_a_recorder_is_waited_for_until_it_reports_its_matched_publishers():
    graph = _full_graph()
    recorder = NODE_NAMES['recorder']
    graph.names.append(recorder)
    graph.subs['/plant/state'].append(recorder)
    gate = _gate(graph, wait_for_settle_s=1.0)
    assert gate.notice_recorder() is True
    assert gate.notice_recorder() is False  # noticed once
    assert gate.missing_nodes() == {f'{recorder} (its matched-publishers status)'}
    status = SimpleNamespace(name=recorder, values=[
        SimpleNamespace(key=MATCHED_KEY + topic, value='0' if topic == '/clock' else '1')
        for topic in gate.run_topics()])
    gate.on_status(SimpleNamespace(status=[status]))
    assert gate.missing_nodes() == {f'{recorder} /clock'}
    status.values = [SimpleNamespace(key=MATCHED_KEY + t, value='1') for t in gate.run_topics()]
    gate.on_status(SimpleNamespace(status=[status]))
    assert gate.missing_nodes() == set()
    assert gate.verdict(DISCOVERY_S) == WAIT  # settling: the others may match it later
    assert gate.verdict(DISCOVERY_S + 1.0) == START


def test_run_topics_leave_out_what_this_run_does_not_publish():
    gate = _gate(_full_graph(), reference_enabled=False)
    topics = gate.run_topics()
    assert '/reference' not in topics and {'/clock', '/mrac/output'} <= topics


@pytest.mark.parametrize('change, conflict', [
    (lambda g: g.names.append(NODE_NAMES['mrac']), f"nodes /{NODE_NAMES['mrac']} twice"),
    (lambda g: g.publisher('other_plant', '/plant/state'), '2 graph publishers on /plant/state'),
])
def test_another_graph_counts_only_after_the_ghost_grace(change, conflict):
    graph = _full_graph()
    change(graph)
    gate = _gate(graph)
    assert gate.check_domain(1.0) is False
    assert gate.conflict == conflict and gate.conflict_since == 1.0
    assert gate.verdict(1.0 + GHOST_GRACE_S - 0.01) == WAIT
    assert gate.verdict(1.0 + GHOST_GRACE_S) == OTHER_GRAPH


def test_a_conflict_that_goes_is_forgotten():
    graph = _full_graph()
    graph.names.append(NODE_NAMES['baseline'])
    gate = _gate(graph)
    gate.check_domain(1.0)
    graph.names.pop()
    assert gate.check_domain(2.0) is False
    assert (gate.conflict, gate.conflict_since) == ('', None)


def test_publishers_without_the_graph_lease_are_outsiders_not_another_graph():
    graph = _full_graph()
    graph.publisher('talker', '/baseline/output', graph=False)
    gate = _gate(graph)
    assert gate.other_graph() == ''
    assert gate.outsiders == '/talker on /baseline/output'
