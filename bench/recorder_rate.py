"""
Recorder throughput: the highest publish rate it records without losing a message.

A synthetic publisher process (`cg_testing.recording`) sends N samples at RATE samples/s on
the six per-step topics of the graph (/clock + five JointState topics: 6 messages per sample, the
graph's QoS: reliable, transient local, depth 1000); the recorder writes them; the bag is read
back and the messages counted. The recorder's own figure ("capacity": messages per second of
time spent taking and writing) is taken from its log. For comparison, the lock-step graph runs a
few hundred samples per second (bench_lockstep.py).

Run::

    ./run.sh exec python bench/recorder_rate.py [--seconds 5] [--rates 500 1000 2000 4000]
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path
import re
import signal
import sys
import tempfile
import time

from cg_analysis.bag_run import read_bag  # noqa: E402
from cg_common.interfaces import FIELDS  # noqa: E402
from cg_testing import recording as rf  # noqa: E402


def measure(rate_hz: float, seconds: float, workdir: Path) -> dict:
    """Record ``rate_hz`` samples/s for ``seconds``; return counts and the recorder's figure."""
    n = int(rate_hz * seconds)
    bag = workdir / f'rate_{int(rate_hz)}'
    rec = rf.start_recorder(bag)
    rf.wait_ready()
    t0 = time.monotonic()
    pub = rf.run_publisher(n, rate_hz)
    pub_out, _ = pub.communicate(timeout=600)
    wall = time.monotonic() - t0
    log = rf.stop(rec, signal.SIGINT)
    run = read_bag(bag)
    expected = n * (len(FIELDS) + 1)
    got = sum(run.info.counts.get(t, 0) for t in list(FIELDS) + ['/clock'])
    cap = re.search(r'capacity (\d+) msg/s', log)
    sent = re.search(r'(\d+) msg/s', pub_out)
    return {'rate_hz': rate_hz, 'msg_per_s': rate_hz * (len(FIELDS) + 1),
            'achieved_msg_per_s': int(sent.group(1)) if sent else None,
            'lost': expected - got, 'capacity': int(cap.group(1)) if cap else None,
            'wall_s': wall}


def main() -> int:
    """Print one line per rate."""
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--seconds', type=float, default=5.0)
    p.add_argument('--rates', type=float, nargs='+', default=[500.0, 1000.0, 2000.0, 4000.0])
    args = p.parse_args()
    os.environ.setdefault('ROS_DOMAIN_ID', str(60 + os.getpid() % 30))
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    with tempfile.TemporaryDirectory() as tmp:
        print('| samples/s | msg/s asked | msg/s sent | lost | recorder capacity (msg/s) |')
        print('|---:|---:|---:|---:|---:|')
        for rate in args.rates:
            r = measure(rate, args.seconds, Path(tmp))
            print(f"| {r['rate_hz']:.0f} | {r['msg_per_s']:.0f} | {r['achieved_msg_per_s']} | "
                  f"{r['lost']} | {r['capacity']} |", flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
