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
The recorder's parameter snapshots: each node's parameters, asked for once it is on the graph.

A node declares its parameters while it starts, before discovery has matched the recorder, and
/parameter_events is volatile, so those events are lost. The recorder asks every node that
appears (list_parameters, then get_parameters) and records the answer as that node's
ParameterEvent: ``node`` = the node, ``new_parameters`` = every parameter and its value, stamp =
the recorder's clock. A node that leaves and comes back (a respawn) is asked again.
"""
from __future__ import annotations

import time
from typing import Callable

from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterEvent
from rcl_interfaces.srv import GetParameters, ListParameters

__all__ = ['ParameterSnapshots', 'SNAPSHOT_RESEND_S', 'SNAPSHOT_TIMEOUT_S']

#: A request not answered after this long (s) is sent again (a fresh client can see a service
#: before the server has matched its response reader: the answer is lost) ...
SNAPSHOT_RESEND_S = 2.0
#: ... and a node that has not answered after this long (s) is not asked again (logged).
SNAPSHOT_TIMEOUT_S = 20.0


class _Ask:
    """One node's pending parameter snapshot: the service being called and since when."""

    def __init__(self, fqn: str, now: float) -> None:
        self.fqn = fqn
        self.started = now
        self.sent = 0.0
        self.client = None
        self.future = None
        self.names: list[str] | None = None  # known once list_parameters answered


class ParameterSnapshots:
    """
    Ask each node that appears on the graph for its parameters, as ``ros2 param dump`` does.

    ``node``: the recorder (its graph queries, clients, clock and logger). ``poll`` (the
    recorder's discovery timer) never blocks: it starts, re-sends and finishes the service calls;
    each complete answer goes to ``write(event)`` as a ParameterEvent.
    """

    def __init__(self, node, write: Callable[[ParameterEvent], None]) -> None:
        self._node = node
        self._write = write
        self._present: set[str] = set()
        self._asks: dict[str, _Ask] = {}
        self.written = 0

    def poll(self) -> None:
        """Ask new nodes (or nodes back again); advance the pending calls."""
        me = self._node.get_fully_qualified_name()
        present = {(ns.rstrip('/') + '/' + name) for name, ns in
                   self._node.get_node_names_and_namespaces() if not name.startswith('_')}
        present.discard(me)
        now = time.monotonic()
        for fqn in sorted(present - self._present):
            self._drop(fqn)
            self._asks[fqn] = _Ask(fqn, now)
        self._present = present
        for ask in list(self._asks.values()):
            self._advance(ask, now)

    def _advance(self, ask: _Ask, now: float) -> None:
        if ask.future is not None and ask.future.done():
            response = ask.future.result()
            self._node.destroy_client(ask.client)
            ask.client = ask.future = None
            if ask.names is None:
                ask.names = list(response.result.names)
            else:
                self._finish(ask, list(response.values))
                return
        if now - ask.started > SNAPSHOT_TIMEOUT_S:
            self._node.get_logger().warning(
                f'{ask.fqn} did not answer for its parameters within {SNAPSHOT_TIMEOUT_S:g} s: '
                'its start-up values are not in the bag')
            self._drop(ask.fqn)
            return
        if ask.client is None:
            srv, name = ((ListParameters, 'list_parameters') if ask.names is None
                         else (GetParameters, 'get_parameters'))
            ask.client = self._node.create_client(srv, f'{ask.fqn}/{name}')
        if ask.future is not None and now - ask.sent < SNAPSHOT_RESEND_S:
            return
        if not ask.client.service_is_ready():
            return
        if ask.future is not None:
            ask.client.remove_pending_request(ask.future)
        request = (ListParameters.Request() if ask.names is None
                   else GetParameters.Request(names=ask.names))
        ask.future, ask.sent = ask.client.call_async(request), now

    def _finish(self, ask: _Ask, values: list) -> None:
        del self._asks[ask.fqn]
        if len(values) != len(ask.names):
            self._node.get_logger().warning(
                f'{ask.fqn} answered {len(values)} values for {len(ask.names)} parameters: '
                'not recorded')
            return
        event = ParameterEvent(node=ask.fqn, new_parameters=[
            ParameterMsg(name=n, value=v) for n, v in zip(ask.names, values)])
        event.stamp = self._node.get_clock().now().to_msg()
        self._write(event)
        self.written += 1

    def _drop(self, fqn: str) -> None:
        ask = self._asks.pop(fqn, None)
        if ask is not None and ask.client is not None:
            self._node.destroy_client(ask.client)

    def close(self) -> None:
        """Forget the calls still pending (the recorder is stopping)."""
        for fqn in list(self._asks):
            self._drop(fqn)
