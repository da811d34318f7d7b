"""
How long a SIGKILLed node stays in another participant's view of the graph (its DDS lease).

    ./run.sh exec python bench/ghost_lease.py [--rounds N]

Starts a node in a child process, waits until a watcher sees it, SIGKILLs it and measures how
long the watcher still lists it: with Fast DDS's default participant profile (20 s lease) and
with the graph's config/fastdds_graph.xml (4 s lease), side by side in one run. This is why the
graph's checks for another graph wait GHOST_GRACE_S (6 s) for names without samples to go.
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path
import signal
import subprocess
import sys

ROOT = Path(__file__).resolve().parents[1]
PROFILE = ROOT / 'ros2_ws' / 'src' / 'cg_bringup' / 'config' / 'fastdds_graph.xml'
VARS = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')
CHILD = ('import time, rclpy\nfrom rclpy.node import Node\nrclpy.init()\n'
         "node = Node('ghost_probe_node')\ntime.sleep(600)\n")
WATCHER = """
import sys, time, rclpy
rclpy.init()
node = rclpy.create_node('ghost_watcher')
def names():
    rclpy.spin_once(node, timeout_sec=0.02)
    return [n for n, _ in node.get_node_names_and_namespaces()]
end = time.monotonic() + 30
while 'ghost_probe_node' not in names():
    if time.monotonic() > end:
        sys.exit('the node never showed up')
print('seen', flush=True)
sys.stdin.readline()  # the parent has killed the node
t0 = time.monotonic()
while 'ghost_probe_node' in names() and time.monotonic() - t0 < 60:
    pass
print(f'{time.monotonic() - t0:.2f}', flush=True)
"""


def measure(env: dict[str, str]) -> float:
    """Seconds the watcher still lists a SIGKILLed node."""
    child = subprocess.Popen([sys.executable, '-c', CHILD], env=env)
    watcher = subprocess.Popen([sys.executable, '-c', WATCHER], env=env, text=True,
                               stdin=subprocess.PIPE, stdout=subprocess.PIPE)
    try:
        assert watcher.stdout.readline().strip() == 'seen'
        child.send_signal(signal.SIGKILL)
        child.wait()
        watcher.stdin.write('\n')
        watcher.stdin.flush()
        return float(watcher.stdout.readline())
    finally:
        for proc in (child, watcher):
            if proc.poll() is None:
                proc.kill()
                proc.wait()


def main() -> int:
    """Print the ghost time per round, default profile vs the graph's."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--rounds', type=int, default=2)
    args = parser.parse_args()
    sys.path.insert(0, str(ROOT))
    from dds_domain import claim_domain_id

    base = {k: v for k, v in os.environ.items() if k not in VARS}
    base.update(ROS_DOMAIN_ID=str(claim_domain_id()), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    graph = dict(base, **{v: str(PROFILE) for v in VARS})
    for k in range(args.rounds):
        default_s, graph_s = measure(base), measure(graph)
        print(f'round {k + 1}: SIGKILLed node listed for {default_s:.2f} s (Fast DDS default '
              f'profile) vs {graph_s:.2f} s (config/fastdds_graph.xml)', flush=True)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
