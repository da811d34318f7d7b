"""
Memory the plant's real-time latency record takes over a long run (a unit-level bench).

Feeds ``cg_plant.latency.LatencyStats`` the calls a 1 kHz real-time run makes (one
``published`` and two ``answered`` per step) for ``--minutes`` and prints the memory it holds
(tracemalloc) and the process RSS growth. ``--tree DIR`` imports the plant from a copy of
``ros2_ws/src`` (e.g. one with a proposal applied) instead of the workspace::

    ./run.sh exec python bench/latency_memory.py --minutes 10 [--tree /tmp/b]
"""
from __future__ import annotations

import argparse
import json
import time
import tracemalloc

from benchlib import rss_kb

__all__ = ['measure']


def measure(minutes: float = 10.0, rate_hz: float = 1000.0) -> dict:
    """Feed LatencyStats ``minutes`` of steps at ``rate_hz``; memory held and RSS growth."""
    import os
    from cg_plant.latency import LatencyStats
    steps = int(minutes * 60 * rate_hz)
    stats = LatencyStats()
    rss0 = rss_kb(os.getpid())[0]
    tracemalloc.start()
    wall = 0.0
    for k in range(steps):
        wall += 1e-3
        stats.published(k, wall, 2)
        stats.answered(k, wall + 3e-4)
        stats.answered(k, wall + 4e-4)
    held, _peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    t0 = time.perf_counter()
    summary = dict(stats.summary())
    return {'steps': steps, 'held_MiB': held / 2**20,
            'rss_growth_MiB': (rss_kb(os.getpid())[0] - rss0) / 1024,
            'summary_s': time.perf_counter() - t0, 'p99_us': summary['latency_p99_us'],
            'module': __import__('cg_plant.latency').latency.__file__}


def main(argv: list[str] | None = None) -> None:
    """Command line."""
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--minutes', type=float, default=10.0)
    p.add_argument('--tree', help='a copy of ros2_ws/src to import cg_plant from')
    a = p.parse_args(argv)
    if a.tree:
        import os
        import sys
        sys.path[:0] = [os.path.join(a.tree, pkg) for pkg in ('cg_plant', 'cg_common')]
    print(json.dumps(measure(a.minutes)))


if __name__ == '__main__':
    main()
