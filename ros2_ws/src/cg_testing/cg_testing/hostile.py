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
A careless or hostile neighbour on the ROS domain, for the tests and bench/hostile_inputs.py.

``python -m cg_testing.hostile CASE --topic T [options]`` starts an rclpy node with no publisher
(so the plant's check before step 0 sees nothing), prints ``{"ready": pid}`` and waits for
SIGUSR1 (or ``--after-s`` seconds). Then it creates a publisher with the default QoS (reliable,
volatile, depth 10: what ``ros2 topic pub`` and a user's node use; ``--graph-qos``: the QoS of
the graph's own publishers, ``cg_common.ros_node.publisher_qos``, which the graph's nodes match),
waits until a subscriber matched (up to ``--match-timeout-s``, 10 s) and does CASE:

- ``oversized``: ``--count`` JointStates of ``--names`` names and positions each (1,000,000:
  20 MB), ``--gap-s`` apart, no run id (``--frame-id`` to give one), as serialised bytes built
  with ``cg_common.cdr_vector`` (building 10^6 Python strings into a message object would take
  the publisher longer than the run);
- ``flood``: ``JointState(name=['r'], position=[0.05])`` objects, as fast as this Python process
  can publish them, for ``--duration-s``;
- ``stray``: one JointState with other field names (``--names-list x``) stamped ``--stamp-s``.

When done it prints one JSON line (``sent``, ``bytes``, ``rate_hz``, ``wall_s``), waits until
every subscriber acknowledged (up to 5 s) and holds until SIGINT/SIGTERM, so its publisher stays
on the graph as a real neighbour's would.
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import threading
import time

__all__ = ['main', 'oversized_message']

_DONE = threading.Event()
_GO = threading.Event()


def oversized_message(n_names: int, frame_id: str = '', stamp_ns: int = 0) -> bytes:
    """Return a JointState's CDR bytes with ``n_names`` names ``jN`` and as many positions."""
    from cg_common.cdr_vector import encode_joint_state

    names = [f'j{i:07d}' for i in range(n_names)]
    return encode_joint_state(stamp_ns, names, [0.1] * n_names, frame_id)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='python -m cg_testing.hostile',
                                description=__doc__.split('\n\n')[0])
    p.add_argument('case', choices=('oversized', 'flood', 'stray'))
    p.add_argument('--topic', required=True)
    p.add_argument('--names', type=int, default=1_000_000, help='oversized: names per message')
    p.add_argument('--count', type=int, default=1, help='oversized: messages')
    p.add_argument('--gap-s', type=float, default=1.0, help='oversized: time between messages')
    p.add_argument('--frame-id', default='', help='header.frame_id (default none: no run id)')
    p.add_argument('--duration-s', type=float, default=10.0, help='flood: how long')
    p.add_argument('--names-list', nargs='+', default=['x'], help='stray: the field names')
    p.add_argument('--stamp-s', type=float, default=0.0, help='stray: the stamp')
    p.add_argument('--after-s', type=float, default=None,
                   help='start after this many seconds instead of on SIGUSR1')
    p.add_argument('--match-timeout-s', type=float, default=10.0,
                   help='wait this long at most for a subscriber to match')
    p.add_argument('--graph-qos', action='store_true',
                   help="publish with the graph's QoS (default: ROS's default QoS)")
    p.add_argument('--node-name', default='neighbour')
    return p


def _print(obj: dict) -> None:
    print(json.dumps(obj), flush=True)


def main(argv: list[str] | None = None) -> int:
    """Entry point (see module docstring)."""
    args = _parser().parse_args(argv)
    signal.signal(signal.SIGUSR1, lambda *_: _GO.set())
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: (_GO.set(), _DONE.set()))
    import rclpy
    from rclpy.duration import Duration
    from rclpy.signals import SignalHandlerOptions
    from sensor_msgs.msg import JointState

    payload = b''
    if args.case == 'oversized':
        payload = oversized_message(args.names, args.frame_id)
    elif args.case == 'stray':
        from cg_common.cdr_vector import encode_joint_state
        payload = encode_joint_state(int(round(args.stamp_s * 1e9)), args.names_list,
                                     [0.0] * len(args.names_list), args.frame_id)
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(args.node_name)
    _print({'ready': os.getpid(), 'bytes': len(payload)})
    if args.after_s is not None:
        _GO.wait(args.after_s)
    else:
        _GO.wait()
    if _DONE.is_set():
        rclpy.try_shutdown()
        return 0
    if args.graph_qos:
        from cg_common.ros_node import publisher_qos
        pub = node.create_publisher(JointState, args.topic, publisher_qos(args.topic))
    else:
        pub = node.create_publisher(JointState, args.topic, 10)
    end = time.monotonic() + args.match_timeout_s
    while pub.get_subscription_count() == 0 and time.monotonic() < end:
        time.sleep(0.01)
    matched = pub.get_subscription_count()
    t0 = time.monotonic()
    sent = 0
    if args.case == 'oversized':
        for i in range(args.count):
            if i:
                time.sleep(args.gap_s)
            pub.publish(payload)
            sent += 1
    elif args.case == 'stray':
        pub.publish(payload)
        sent = 1
    else:
        msg = JointState(name=['r'], position=[0.05])
        stop = t0 + args.duration_s
        while not _DONE.is_set():
            for _ in range(100):
                pub.publish(msg)
            sent += 100
            if time.monotonic() >= stop:
                break
    wall = time.monotonic() - t0
    _print({'sent': sent, 'bytes': len(payload) * sent if payload else sent,
            'wall_s': round(wall, 3), 'rate_hz': round(sent / wall, 1) if wall > 0 else 0.0,
            'matched': matched})
    pub.wait_for_all_acked(Duration(seconds=5.0))
    _DONE.wait()
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
