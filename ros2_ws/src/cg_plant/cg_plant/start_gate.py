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

"""The plant's start gate: the handshake before step 0 and the check for another graph."""
from __future__ import annotations

import os
from typing import Callable

from cg_common.interfaces import FIELDS, MATCHED_KEY, NODE_NAMES

__all__ = ['DISCOVERY_S', 'domain_text', 'GHOST_GRACE_S', 'INCOMPLETE', 'OTHER_GRAPH', 'START',
           'StartGate', 'WAIT']

#: How long a conflicting node may stay on the graph before it counts: a node that died without
#: goodbye (SIGKILL) stays listed until its DDS lease expires (4 s with config/fastdds_graph.xml).
GHOST_GRACE_S = 6.0
#: Before step 0 the plant watches the graph at least this long (DDS discovery: a recorder or
#: another graph already on the domain is seen before the plant decides there is none).
DISCOVERY_S = 3.0
#: Topics only this graph's own node publishes (the plant: the first two).
_OWN_TOPICS = ('/plant/state', '/plant/applied', '/baseline/output', '/mrac/output',
               '/reference')
#: What ``StartGate.verdict`` returns.
WAIT, START, OTHER_GRAPH, INCOMPLETE = 'wait', 'start', 'other graph', 'incomplete'


def domain_text() -> str:
    """Return ``ROS_DOMAIN_ID=N`` of this process (0 when unset, as ROS takes it)."""
    return f"ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID', '') or '0'}"


class StartGate:
    """
    Decide when the plant may take step 0, and watch the domain for another cg-mrac graph.

    ``graph``: the plant node (its graph queries: ``get_node_names_and_namespaces``,
    ``get_publishers_info_by_topic``, ``get_subscriptions_info_by_topic``); ``pub_state`` and
    ``pub_applied``: its publishers (``get_subscription_count``); ``run_params.settings``: the
    ``PlantNodeSettings``; ``admitted(qos)``: True for a graph publisher's offered QoS
    (``cg_common.ros_node.admitted``); ``now``: the plant's creation (monotonic s).
    """

    def __init__(self, graph, pub_state, pub_applied, run_params, *, mrac_enabled: bool,
                 admitted: Callable[[object], bool], now: float) -> None:
        self._graph = graph
        self._pubs = (pub_state, pub_applied)
        self._run_params = run_params
        self._mrac_enabled = mrac_enabled
        self._admitted = admitted
        self.created = now
        self._all_up: float | None = None
        self.recorder_seen = False
        #: Before step 0: who of the nodes waited for has matched which publishers.
        self.matched: dict[str, dict[str, str]] = {}
        self.conflict = ''  # another graph seen on the domain ('' if none) ...
        self.conflict_since: float | None = None  # ... since
        self.outsiders = ''  # publishers of the graph's topics that are not of a graph
        self.missing: set[str] = set()  # what ``verdict`` found missing (INCOMPLETE)

    def expected_nodes(self) -> set[str]:
        """Return the nodes step 0 waits for."""
        settings = self._run_params.settings
        names = {NODE_NAMES['baseline']}
        if settings.reference_enabled:
            names.add(NODE_NAMES['reference'])
        if self._mrac_enabled:
            names.add(NODE_NAMES['mrac'])
        if self.recorder_seen:
            names.add(NODE_NAMES['recorder'])
        return names | set(settings.extra_nodes())

    def notice_recorder(self) -> bool:
        """Return True the first time a recorder is on the graph (step 0 then waits for it)."""
        if self.recorder_seen or NODE_NAMES['recorder'] not in {
                n for n, _ in self._graph.get_node_names_and_namespaces()}:
            return False
        self.recorder_seen = True
        return True

    def verdict(self, now: float) -> str:
        """Return WAIT, START, OTHER_GRAPH (``conflict``) or INCOMPLETE (``missing``)."""
        cfg = self._run_params.settings
        if self.check_domain(now):
            return OTHER_GRAPH
        if now - self.created < DISCOVERY_S:
            return WAIT
        missing = self.missing_nodes()
        if not missing and self.conflict:
            return WAIT  # a killed node's ghost goes within GHOST_GRACE_S
        if not missing and (cfg.extra_nodes() or self.recorder_seen):
            # The plant sees the extra node (recorder) subscribed, but the other publishers
            # (baseline, reference, MRAC) may match it a little later: give discovery time.
            self._all_up = self._all_up or now
            return START if now - self._all_up >= cfg.wait_for_settle_s else WAIT
        if not missing:
            return START
        if now - self.created > cfg.start_timeout_s:
            self.missing = missing
            return INCOMPLETE
        return WAIT

    def other_graph(self) -> str:
        """
        Describe another cg-mrac graph on the domain ('' if none): names twice, publishers.

        Only publishers that offer the graph's QoS (``admitted``: a graph node's) count; the
        others are not of any graph, are never matched with the loop and go to ``outsiders``
        (reported, not refused).
        """
        graph = self._graph
        names = [n for n, _ in graph.get_node_names_and_namespaces()]
        twice = sorted({n for n in NODE_NAMES.values() if names.count(n) > 1})
        external = not self._run_params.settings.reference_enabled
        allowed = {'/plant/state': 1, '/plant/applied': 1,
                   '/reference': 10 ** 6 if external else 1}
        extra, outsiders = [], []
        for topic in _OWN_TOPICS:
            infos = graph.get_publishers_info_by_topic(topic)
            ours = sum(self._admitted(i.qos_profile) for i in infos)
            if ours > allowed.get(topic, 1):
                extra.append(f'{ours} graph publishers on {topic}')
            if not (external and topic == '/reference'):  # there any publisher is taken
                outsiders += [f'/{i.node_name} on {topic}' for i in infos
                              if not self._admitted(i.qos_profile)]
        self.outsiders = ', '.join(sorted(outsiders))
        parts = ([f"nodes {', '.join('/' + n for n in twice)} twice"] if twice else []) + extra
        return '; '.join(parts)

    def check_domain(self, now: float, conflict: str | None = None) -> bool:
        """
        Return True while another graph has been on the domain for GHOST_GRACE_S.

        ``conflict``: ``other_graph()`` if the caller asked the graph already.
        """
        conflict = self.other_graph() if conflict is None else conflict
        if not conflict:
            self.conflict_since, self.conflict = None, ''
            return False
        self.conflict = conflict
        if self.conflict_since is None:
            self.conflict_since = now
        return now - self.conflict_since >= GHOST_GRACE_S

    def missing_nodes(self) -> set[str]:
        """Return what step 0 still waits for: nodes, matching, handshake topics."""
        graph = self._graph
        on_state = {i.node_name for i in graph.get_subscriptions_info_by_topic('/plant/state')}
        on_applied = {i.node_name for i in
                      graph.get_subscriptions_info_by_topic('/plant/applied')}
        extra = set(self._run_params.settings.extra_nodes())
        if self.recorder_seen:
            extra.add(NODE_NAMES['recorder'])
        missing = (self.expected_nodes() - extra - on_state) | (extra - on_state - on_applied)
        pub_state, pub_applied = self._pubs
        if not missing and pub_state.get_subscription_count() < len(on_state):
            missing = {'(matching /plant/state)'}
        if not missing and pub_applied.get_subscription_count() < len(on_applied):
            missing = {'(matching /plant/applied)'}  # an input-aware MRAC needs every record
        if not missing:
            missing = self.unmatched(extra)
        return missing

    def on_status(self, msg) -> None:
        """Take the ``matched:<topic>`` values of a /diagnostics DiagnosticArray (handshake)."""
        for status in msg.status:
            matched = {v.key[len(MATCHED_KEY):]: v.value for v in status.values
                       if v.key.startswith(MATCHED_KEY)}
            if matched:
                self.matched[status.name] = matched

    def run_topics(self) -> set[str]:
        """Return the per-step topics this run publishes (the handshake checks them)."""
        skip = set()
        if not self._mrac_enabled:
            skip.add('/mrac/output')
        if not self._run_params.settings.reference_enabled:
            skip.add('/reference')
        return (set(FIELDS) | {'/clock'}) - skip

    def unmatched(self, waited: set[str]) -> set[str]:
        """Return '<node> <topic>' for each topic a waited-for node has not matched yet."""
        out = set()
        for node in waited:
            matched = self.matched.get(node)
            if matched is None:
                if node == NODE_NAMES['recorder']:  # it always reports: wait for it
                    out.add(f'{node} (its matched-publishers status)')
                continue
            out |= {f'{node} {topic}' for topic in self.run_topics() & set(matched)
                    if not matched[topic].isdigit() or int(matched[topic]) < 1}
        return out
