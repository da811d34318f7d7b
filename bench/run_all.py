"""
Run every benchmark and print ONE table: figure, value, same-run reference, ratio, target, pass.

On demand only (never from the test suite)::

    ./run.sh exec python bench/run_all.py            # full: about 25 min (10 min memory run)
    ./run.sh exec python bench/run_all.py --quick    # small sizes: about 5 min
    ./run.sh exec python bench/run_all.py --only lockstep,realtime --minutes 2

Each benchmark is also a script of its own (``bench/bench_*.py``, ``bench/ref_*.py``). Every
ratio is value / reference measured in the same run, so it holds on a noisy machine better than
the absolute figures do. ``--json FILE`` also writes the rows as JSON.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import time
import traceback
from typing import Callable

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

import bench_analysis  # noqa: E402
import bench_lockstep  # noqa: E402
import bench_memory  # noqa: E402
import bench_realtime  # noqa: E402
import bench_recorder  # noqa: E402
from benchlib import print_table, Row  # noqa: E402
import ref_pingpong  # noqa: E402
import study_rows  # noqa: E402

__all__ = ['BENCHMARKS', 'machine', 'main']


#: name -> function(quick, minutes) -> rows, in the order they run.
BENCHMARKS: dict[str, Callable[[bool, float | None], list[Row]]] = {
    'pingpong': lambda q, m: ref_pingpong.rows(q),
    'lockstep': lambda q, m: bench_lockstep.rows(q),
    'realtime': lambda q, m: bench_realtime.rows(q, rates=(500.0, 1000.0), record=True, rt=True,
                                                 ahead=50),
    'recorder': lambda q, m: bench_recorder.rows(q),
    'analysis': lambda q, m: bench_analysis.rows(q),
    'study': lambda q, m: study_rows.rows(q),
    'memory': lambda q, m: bench_memory.rows(q, m),
}


def machine() -> str:
    """One line about this machine: cores, CPU model, load, Python, rclpy."""
    model = '?'
    try:
        with open('/proc/cpuinfo') as fh:
            model = next(ln.split(':', 1)[1].strip() for ln in fh if ln.startswith('model name'))
    except (OSError, StopIteration):
        pass
    try:
        from importlib.metadata import version
        rclpy_v = version('ros-jazzy-rclpy')
    except Exception:  # noqa: BLE001 - informative only
        rclpy_v = '?'
    load = ' '.join(f'{x:.2f}' for x in os.getloadavg())
    return (f'{os.cpu_count()} cores, {model}; load {load}; Python {platform.python_version()}; '
            f'ros-jazzy-rclpy {rclpy_v}; RMW {os.environ.get("RMW_IMPLEMENTATION", "default")}')


def main(argv: list[str] | None = None) -> int:
    """Run the selected benchmarks; print the table; exit 0 (targets are reported, not fatal)."""
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--quick', action='store_true', help='small sizes (minutes, not half an hour)')
    p.add_argument('--minutes', type=float, help='length of the memory run (default 10, '
                   'quick 0.75)')
    p.add_argument('--only', help=f'comma-separated subset of {",".join(BENCHMARKS)}')
    p.add_argument('--json', help='also write the rows to this JSON file')
    a = p.parse_args(argv)
    chosen = a.only.split(',') if a.only else list(BENCHMARKS)
    unknown = sorted(set(chosen) - set(BENCHMARKS))
    if unknown:
        p.error(f'unknown benchmark(s) {unknown}; expected some of {list(BENCHMARKS)}')
    print(f'# bench {time.strftime("%Y-%m-%d %H:%M:%S")} ({"quick" if a.quick else "full"})',
          flush=True)
    print(f'# machine: {machine()}', flush=True)
    rows: list[Row] = []
    for name in chosen:
        t0 = time.monotonic()
        print(f'# running {name} ...', file=sys.stderr, flush=True)
        try:
            got = BENCHMARKS[name](a.quick, a.minutes)
        except Exception as err:  # noqa: BLE001 - one broken bench must not hide the others
            traceback.print_exc()
            got = [Row(f'{name}: failed', math.nan, note=f'{type(err).__name__}: {err}'[:120])]
        rows += got
        print(f'# {name} done in {time.monotonic() - t0:.0f} s', file=sys.stderr, flush=True)
    print(f'# finished {time.strftime("%H:%M:%S")}; load now '
          f'{" ".join(f"{x:.2f}" for x in os.getloadavg())}')
    print_table(rows)
    if a.json:
        with open(a.json, 'w') as fh:
            json.dump({'machine': machine(), 'rows': [r.as_dict() for r in rows]}, fh, indent=1,
                      default=str)
    return 0


if __name__ == '__main__':
    sys.exit(main())
