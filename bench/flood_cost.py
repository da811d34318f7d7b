"""
What one received sample costs a node before any Python code runs: a flood into a bare reader.

A reader process (rclpy, EventsExecutor, raw subscription of /reference with an empty callback,
depth 1000, as a controller's) and ``cg_testing.hostile flood`` (a plain publisher, as fast as one
Python process can) run for ``--seconds``; the reader reports the samples it took and its CPU
time. ``--graph-lease``: the reader requests the graph's liveliness lease, as the graph's own
subscriptions do (the flood is then not matched: docs/faults.md, "Hostile and odd inputs").

    ./run.sh exec python bench/flood_cost.py [--graph-lease]
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time

from benchlib import ros_env

READER = r"""
import json, sys, time
import rclpy
from rclpy.experimental import EventsExecutor
from sensor_msgs.msg import JointState
from cg_common.ros_node import subscriber_qos
from cg_common.ros_qos import qos_profile
seconds, lease = float(sys.argv[1]), sys.argv[2] == '1'
rclpy.init()
node = rclpy.create_node('flood_reader')
n = [0]
qos = subscriber_qos('/reference') if lease else qos_profile('reliable', 'volatile', 1000)
node.create_subscription(JointState, '/reference', lambda _d: n.__setitem__(0, n[0] + 1), qos,
                         raw=True)
ex = EventsExecutor()
ex.add_node(node)
print('ready', flush=True)
t0, c0 = time.monotonic(), time.process_time()
while time.monotonic() - t0 < seconds:
    ex.spin_once(timeout_sec=0.1)
cpu = time.process_time() - c0
print(json.dumps({'samples': n[0], 'cpu_s': round(cpu, 2),
                  'us_per_sample': round(cpu / n[0] * 1e6, 1) if n[0] else None}), flush=True)
"""


def main(argv: list[str] | None = None) -> None:
    """Command line."""
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--seconds', type=float, default=14.0, help='how long the reader listens')
    p.add_argument('--graph-lease', action='store_true')
    args = p.parse_args(argv)
    env = ros_env()
    reader = subprocess.Popen([sys.executable, '-c', READER, str(args.seconds),
                               '1' if args.graph_lease else '0'], env=env,
                              stdout=subprocess.PIPE, text=True)
    assert reader.stdout.readline().strip() == 'ready'
    time.sleep(2.0)
    flood = subprocess.Popen([sys.executable, '-m', 'cg_testing.hostile', 'flood', '--topic',
                              '/reference', '--duration-s', str(args.seconds - 4.0),
                              '--after-s', '0', '--match-timeout-s', '2'], env=env,
                             stdout=subprocess.PIPE, text=True)
    out, _ = reader.communicate(timeout=args.seconds + 60)
    flood.send_signal(2)
    flood_out, _ = flood.communicate(timeout=60)
    sent = [json.loads(ln) for ln in flood_out.splitlines() if ln.startswith('{"sent"')]
    got = json.loads(out.strip().splitlines()[-1])
    print(json.dumps({'graph_lease': args.graph_lease, **got,
                      'flood_rate_hz': sent[-1]['rate_hz'] if sent else None}))


if __name__ == '__main__':
    main()
