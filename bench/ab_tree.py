"""
Measure a proposed patch: the same benchmark on two source trees, interleaved, in one run.

Each tree is a copy of ``ros2_ws/src`` (e.g. ``cp -r ros2_ws/src /tmp/a; cp -r ros2_ws/src
/tmp/b``, then change /tmp/b); a run puts the tree's package
directories first on PYTHONPATH, so the installed entry points import that tree's modules.
Runs alternate A, B, A, B, ... so that the machine's load drifts over both alike; each ratio is
median(B) / median(A), per figure (steps/s and CPU ms per step, the latter less disturbed by
the load of other processes).

    ./run.sh exec python bench/ab_tree.py /tmp/a /tmp/b --bench lockstep-rec --rounds 3
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import sys

import bench_lockstep
import bench_realtime

__all__ = ['BENCHES', 'main', 'with_tree']

PACKAGES = ('cg_common', 'cg_plant', 'cg_baseline', 'cg_mrac', 'cg_sim', 'cg_recording',
            'cg_analysis', 'cg_bringup', 'cg_testing')


def with_tree(tree: str) -> None:
    """Put ``tree``'s package directories first on PYTHONPATH (children inherit it)."""
    base = [p for p in os.environ.get('PYTHONPATH', '').split(os.pathsep)
            if p and not p.startswith(os.environ.get('CG_AB_PREFIX', '/nonexistent'))]
    os.environ['PYTHONPATH'] = os.pathsep.join([os.path.join(tree, p) for p in PACKAGES] + base)
    # The tree's own parameter file: another tree's may hold parameters this one lacks.
    os.environ['CG_BENCH_PARAMS'] = os.path.join(tree, 'cg_bringup', 'config', 'cg_mrac.yaml')


def _lockstep(record: bool, seconds: float) -> dict[str, float]:
    res = bench_lockstep.lockstep(seconds, record)
    if res['code'] != 0 or (record and res.get('lost')):
        print(f'  run failed or lost messages: {res}', file=sys.stderr)
    out = {'steps_per_s': res['steps_per_s'], 'cpu_ms_per_step': res['cpu_ms_per_step']}
    for node, cores in sorted(res.get('cpu_by_node', {}).items()):
        out[f'cpu_ms_per_step_{node}'] = 1e3 * cores / res['steps_per_s']
    return out


def _realtime_p99(seconds: float) -> dict[str, float]:
    res = bench_realtime.realtime(1000.0, seconds)
    # late_controls_pct: ticks whose controls were not both in, the one count both the old
    # (rclpy timer) and the new plant (deadline loop) report; missed_pct adds skipped deadlines
    return {'p99_us': res['p99_us'], 'p50_us': res['p50_us'],
            'missed_pct': 100 * res['missed_share'],
            'late_controls_pct': 100 * res['late_controls'] / res['ticks']}


BENCHES = {
    'lockstep-rec': lambda s: _lockstep(True, s),
    'lockstep': lambda s: _lockstep(False, s),
    'realtime-p99': _realtime_p99,
}


def main(argv: list[str] | None = None) -> int:
    """Command line."""
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('tree_a')
    p.add_argument('tree_b')
    p.add_argument('--bench', choices=sorted(BENCHES), default='lockstep-rec')
    p.add_argument('--rounds', type=int, default=3)
    p.add_argument('--seconds', type=float, default=10.0, help='simulated seconds per run')
    a = p.parse_args(argv)
    original = os.environ.get('PYTHONPATH', '')
    got: dict[str, list[dict[str, float]]] = {'A': [], 'B': []}
    for i in range(a.rounds):
        for label, tree in (('A', a.tree_a), ('B', a.tree_b)):
            os.environ['PYTHONPATH'] = original
            with_tree(tree)
            value = BENCHES[a.bench](a.seconds)
            got[label].append(value)
            print(f'round {i + 1} {label} ({tree}): {value}', file=sys.stderr, flush=True)
    os.environ['PYTHONPATH'] = original
    summary = {'bench': a.bench, 'runs': got}
    for key in got['A'][0]:
        ma = statistics.median(r[key] for r in got['A'])
        mb = statistics.median(r[key] for r in got['B'])
        summary[key] = {'median_A': ma, 'median_B': mb, 'ratio_B_over_A': mb / ma if ma else None}
    print(json.dumps(summary))
    return 0


if __name__ == '__main__':
    sys.exit(main())
