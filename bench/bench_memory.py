"""
Memory: RSS of every node over a long real-time run (default 10 min at 1 kHz, recorder on).

Samples /proc/<pid>/status (VmRSS, VmHWM) of each node process every few seconds. "Start" is the
first sample after a warm-up (imports done, the run going), "end" the last sample before the
run ends; flat = end RSS within 10 % (+ 4 MiB) of start for every node. Peak = VmHWM.

Run alone::

    ./run.sh exec python bench/bench_memory.py [--minutes 10]
"""
from __future__ import annotations

import argparse
from pathlib import Path
import shutil
import tempfile
import time

from benchlib import print_table, Row, rss_kb
from graphrun import cleanup, run_graph_bench

__all__ = ['rows', 'sample_run']

WARMUP_S = 15.0
GROWTH_REL = 0.10
GROWTH_ABS_KIB = 4096


def sample_run(minutes: float, rate_hz: float = 1000.0, record: bool = True,
               every_s: float = 5.0) -> dict:
    """Run real time for ``minutes``; node -> {'start', 'end', 'peak'} RSS in KiB, + exit code."""
    samples: dict[str, list[tuple[float, int, int]]] = {}
    t0 = time.monotonic()
    last = {'t': 0.0}

    def on_running(pids: dict[str, int]) -> None:
        now = time.monotonic()
        if now - last['t'] < every_s:
            return
        last['t'] = now
        for name, pid in pids.items():
            rss, hwm = rss_kb(pid)
            if rss:
                samples.setdefault(name, []).append((now - t0, rss, hwm))

    bag = Path(tempfile.mkdtemp(prefix='cg_bench_mem_')) / 'bag' if record else None
    run = run_graph_bench(mode='realtime', duration_s=minutes * 60.0,
                          sets=(f'plant.dt_s={1.0 / rate_hz!r}',), record=bag,
                          timeout_s=minutes * 60.0 * 3 + 180, on_running=on_running, poll_s=1.0)
    out: dict = {'code': run.code, 'nodes': {}}
    for name, pts in samples.items():
        warm = [p for p in pts if p[0] >= WARMUP_S] or pts
        out['nodes'][name] = {'start': warm[0][1], 'end': warm[-1][1],
                              'peak': max(p[2] for p in pts), 'samples': len(pts),
                              'span_s': warm[-1][0] - warm[0][0]}
    if bag is not None:
        shutil.rmtree(bag.parent, ignore_errors=True)
    if run.code == 0:
        cleanup(run)
    return out


def rows(quick: bool = False, minutes: float | None = None) -> list[Row]:
    """One row per node: end RSS (MiB) vs start RSS, flat or not."""
    minutes = minutes or (0.75 if quick else 10.0)
    res = sample_run(minutes)
    out = []
    for name, m in sorted(res['nodes'].items()):
        flat = m['end'] <= m['start'] * (1 + GROWTH_REL) + GROWTH_ABS_KIB
        out.append(Row(f'RSS {name}, {minutes:g} min real time 1 kHz: end (MiB)',
                       m['end'] / 1024, f'{name} start (MiB)', m['start'] / 1024,
                       'flat (<= +10 % +4 MiB)', flat,
                       f"peak {m['peak'] / 1024:.1f} MiB over {m['span_s']:.0f} s, "
                       f"exit {res['code']}"))
    return out


def main(argv: list[str] | None = None) -> None:
    """Command line."""
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--minutes', type=float, default=10.0)
    a = p.parse_args(argv)
    print_table(rows(minutes=a.minutes))


if __name__ == '__main__':
    main()
