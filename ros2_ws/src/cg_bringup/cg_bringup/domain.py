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
The ROS domain a graph runs on: claim a free one, and look for another cg-mrac graph on it.

``claim_domain_id()`` takes a ROS_DOMAIN_ID no other process of this machine using this function
holds (an exclusive lock file in ``$TMPDIR/cg_mrac_domains``, held until the process exits):
the supervisor's ``--domain auto``, the test suite (conftest.py) and bench/ use it, so parallel
runs never share a domain. The IDs handed out are 1..100 unless ``CG_MRAC_DOMAINS=LO-HI`` (or
the supervisor's ``--domain-range LO-HI``) says otherwise (``domain_range``); when every one is
held, ``NoFreeDomain`` says so in one line. ``find_graph()`` lists what of a cg-mrac graph is on
the current domain (nodes with the graph's names, publishers of its per-step topics that offer
the graph's QoS: ``cg_common.ros_node.admitted``), waiting out the ghosts of nodes that died
without goodbye, and whether a recorder (started by hand) waits there: a recorder alone is no
graph, it records the next run. ``python -m cg_bringup.domain --check`` prints both as JSON (the
supervisor runs it in a child process, so it never holds DDS threads itself).
"""
from __future__ import annotations

import argparse
import fcntl
import json
import os
import tempfile
import time
from typing import IO

from cg_common.interfaces import NODE_NAMES

__all__ = ['DOMAIN_IDS', 'DOMAIN_RANGE_VAR', 'GRAPH_TOPICS', 'NoFreeDomain', 'claim_domain_id',
           'domain_id', 'domain_range', 'find_graph', 'release_domain_id']

#: The domain IDs handed out by default: 1..100 (0 is ROS's default, where other graphs are
#: likely; 101..232 are left to other users of the machine).
DOMAIN_IDS = range(1, 101)
#: Environment variable with the range to hand out instead, ``LO-HI`` (inclusive, within 0..232).
DOMAIN_RANGE_VAR = 'CG_MRAC_DOMAINS'
#: The largest ROS_DOMAIN_ID ROS 2 takes (Fast DDS's port arithmetic: 232 on Linux).
_MAX_DOMAIN = 232


class NoFreeDomain(RuntimeError):
    """Every ROS_DOMAIN_ID of the range is held by another process of this machine."""


def domain_range(text: str | None = None) -> range:
    """
    Return the domain IDs to hand out: ``text`` (``LO-HI``), else ``$CG_MRAC_DOMAINS``, else 1-100.

    Raises ValueError naming what is wrong with the text.
    """
    source = 'range' if text is not None else DOMAIN_RANGE_VAR
    text = os.environ.get(DOMAIN_RANGE_VAR, '') if text is None else text
    if not text.strip():
        return DOMAIN_IDS
    lo, sep, hi = text.strip().partition('-')
    if not (sep and lo.strip().isdigit() and hi.strip().isdigit()
            and int(lo) <= int(hi) <= _MAX_DOMAIN):
        raise ValueError(f'{source} {text!r}: expected LO-HI, two ROS_DOMAIN_IDs with '
                         f'0 <= LO <= HI <= {_MAX_DOMAIN} (e.g. 1-100)')
    return range(int(lo), int(hi) + 1)


#: Topics that only a cg-mrac graph's own nodes publish.
GRAPH_TOPICS = ('/plant/state', '/plant/applied', '/baseline/output', '/mrac/output')
#: A node killed without goodbye stays listed until its DDS lease expires (4 s with
#: config/fastdds_graph.xml): ``find_graph`` waits this long for such ghosts to go.
GHOST_GRACE_S = 6.0

#: How long ``find_graph`` watches the domain: a loaded machine (load 4-6 on 2 cores) took more
#: than 1 s to show a recorder started by hand to a new participant (the plant watches 3 s).
DISCOVERY_S = 2.0

_LOCKS: dict[int, IO] = {}


def domain_id() -> int:
    """Return this process's ROS_DOMAIN_ID (0 when unset, as ROS takes it)."""
    text = os.environ.get('ROS_DOMAIN_ID', '').strip()
    return int(text) if text.isdigit() else 0


def claim_domain_id(exclude: frozenset[int] = frozenset(), ids: range | None = None) -> int:
    """
    Return a domain ID in ``ids`` (default ``domain_range()``), locked until this process exits.

    The same ID on a second call (unless it is in ``exclude``: then the next free one, the
    excluded one released). Raises ``NoFreeDomain`` when every ID is taken.
    """
    for held in list(_LOCKS):
        if held not in exclude:
            return held
        release_domain_id(held)
    lock_dir = os.path.join(tempfile.gettempdir(), 'cg_mrac_domains')
    os.makedirs(lock_dir, exist_ok=True)
    ids = list(domain_range() if ids is None else ids)
    start = os.getpid() % len(ids)
    for i in range(len(ids)):
        domain = ids[(start + i) % len(ids)]
        if domain in exclude:
            continue
        handle = open(os.path.join(lock_dir, f'{domain}.lock'), 'w')
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        _LOCKS[domain] = handle  # held until this process exits (or released)
        return domain
    raise NoFreeDomain(f'no free ROS_DOMAIN_ID in {ids[0]}..{ids[-1]}: every one is held by '
                       f'another cg-mrac run on this machine (lock files in {lock_dir}); give a '
                       f'wider range ({DOMAIN_RANGE_VAR}=LO-HI or --domain-range LO-HI) or an '
                       'ID yourself (--domain N)')


def release_domain_id(domain: int) -> None:
    """Release a domain ID claimed by this process."""
    handle = _LOCKS.pop(domain, None)
    if handle is not None:
        handle.close()


def _graph_items(node) -> list[str]:
    """List what of a graph ``node`` sees: graph node names (not the recorder), publishers."""
    from cg_common.ros_node import admitted

    names = [n for n, _ in node.get_node_names_and_namespaces()]
    items = [f'node /{n}' for n in NODE_NAMES.values()
             if n in names and n != NODE_NAMES['recorder']]
    for topic in GRAPH_TOPICS:
        ours = sum(admitted(i.qos_profile) for i in node.get_publishers_info_by_topic(topic))
        if ours:
            items.append(f'{ours} publisher(s) on {topic}')
    return items


def find_graph(discovery_s: float = DISCOVERY_S, grace_s: float = GHOST_GRACE_S) -> dict:
    """
    Return ``{'graph': [...], 'recorder': bool}``: what of a cg-mrac graph is on the domain.

    Watches the domain for ``discovery_s`` (DDS discovery). A graph whose plant is stepping
    (/plant/state samples arrive) is there: listed at once. Names and publishers alone may be
    the ghosts of killed nodes, which go when their lease expires: they are listed only if still
    there ``grace_s`` later. ``recorder``: a node named recorder is on the domain (alone it is
    no graph: a recorder started by hand for the next run).
    """
    from cg_common.ros_node import subscriber_qos
    import rclpy
    from rclpy.context import Context
    from rclpy.event_handler import SubscriptionEventCallbacks
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions
    from sensor_msgs.msg import JointState

    context = Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = rclpy.create_node(f'cg_mrac_domain_check_{os.getpid()}', context=context,
                                 enable_rosout=False, start_parameter_services=False)
        samples: list[bytes] = []
        # A graph's plant only (its QoS): a neighbour's /plant/state samples are no graph.
        node.create_subscription(JointState, '/plant/state', samples.append,
                                 subscriber_qos('/plant/state', newest_only=True), raw=True,
                                 event_callbacks=SubscriptionEventCallbacks(
                                     incompatible_qos=lambda _info: None))
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)

        def look(seconds: float, until_empty: bool) -> list[str]:
            end = time.monotonic() + seconds
            items = _graph_items(node)
            while time.monotonic() < end and not samples:
                executor.spin_once(timeout_sec=0.05)
                items = _graph_items(node) if until_empty else (_graph_items(node) or items)
                if until_empty and not items:
                    break
            return items

        items = look(discovery_s, until_empty=False)
        if items and not samples:
            items = look(grace_s, until_empty=True)
        if samples:
            items = ['/plant/state samples arriving (a graph is running)'] + items
        recorder = NODE_NAMES['recorder'] in {n for n, _ in node.get_node_names_and_namespaces()}
        executor.shutdown()
        node.destroy_node()
        return {'graph': items, 'recorder': recorder}
    finally:
        rclpy.try_shutdown(context=context)


def main(argv: list[str] | None = None) -> int:
    """``python -m cg_bringup.domain --check``: print ``find_graph()`` as a JSON object."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--check', action='store_true', required=True)
    parser.add_argument('--discovery-s', type=float, default=DISCOVERY_S)
    parser.add_argument('--grace-s', type=float, default=GHOST_GRACE_S)
    args = parser.parse_args(argv)
    print(json.dumps(find_graph(args.discovery_s, args.grace_s)), flush=True)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
