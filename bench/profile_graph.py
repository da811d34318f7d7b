"""
Profile every node of a lock-step graph run with py-spy and print the top functions.

Starts the graph (``graphrun.run_graph_bench``), waits past start-up, then samples each node
process for ``--seconds`` with ``py-spy record --format raw`` and prints, per node, the functions
with the most samples (self and inclusive). Raw profiles stay in ``--out``.

    ./run.sh exec python bench/profile_graph.py [--record] [--native] [--duration-s 40]
"""
from __future__ import annotations

import argparse
import collections
import os
from pathlib import Path
import shutil
import subprocess
import sys
import tempfile
import time

from graphrun import run_graph_bench

__all__ = ['main', 'summarise']


def summarise(path: Path, top: int = 12) -> str:
    """Self / inclusive sample shares of a py-spy raw (collapsed stacks) file."""
    self_t: collections.Counter = collections.Counter()
    incl: collections.Counter = collections.Counter()
    total = 0
    for line in path.read_text().splitlines():
        stack, _, n = line.rpartition(' ')
        if not n.isdigit():
            continue
        total += int(n)
        frames = stack.split(';')
        self_t[frames[-1][:110]] += int(n)
        for f in set(frames):
            incl[f[:110]] += int(n)
    out = [f'  {total} samples']
    out += [f'  self {100 * n / total:5.1f}%  {f}' for f, n in self_t.most_common(top)]
    out += [f'  incl {100 * n / total:5.1f}%  {f}' for f, n in incl.most_common(top * 2)]
    return '\n'.join(out)


def main(argv: list[str] | None = None) -> int:
    """Command line."""
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--duration-s', type=float, default=40.0, help='simulated seconds')
    p.add_argument('--seconds', type=float, default=8.0, help='sampling time per node')
    p.add_argument('--record', action='store_true', help='with the recorder')
    p.add_argument('--native', action='store_true', help='include C/C++ frames (pauses nodes)')
    p.add_argument('--out', type=Path, default=Path(tempfile.gettempdir()) / 'cg_bench_prof')
    a = p.parse_args(argv)
    if shutil.which('py-spy') is None:
        print('py-spy not found: ./run.sh setup installs it from requirements.txt',
              file=sys.stderr)
        return 2
    a.out.mkdir(parents=True, exist_ok=True)
    spies: list[subprocess.Popen] = []
    names: list[str] = []
    want = 5 if a.record else 4

    def on_running(pids: dict[str, int]) -> None:
        if names or len(pids) < want:
            return
        time.sleep(6.0)  # past start-up
        for name, pid in pids.items():
            names.append(name)
            cmd = ['py-spy', 'record', '--pid', str(pid), '-d', str(int(a.seconds)), '-r', '200',
                   '--format', 'raw', '-o', str(a.out / f'{name}.txt')]
            cmd += ['--native'] if a.native else ['--nonblocking']
            spies.append(subprocess.Popen(cmd, stdout=subprocess.DEVNULL,
                                          stderr=subprocess.DEVNULL))

    bag = Path(tempfile.mkdtemp(prefix='cg_bench_prof_bag_')) / 'bag' if a.record else None
    run = run_graph_bench(duration_s=a.duration_s, on_running=on_running, record=bag,
                          poll_s=0.5)
    for s in spies:
        s.wait()
    print(f'exit {run.code}, steps/s {run.summary.get("steps_per_s")}')
    for name in names:
        path = a.out / f'{name}.txt'
        print(f'== {name}')
        print(summarise(path) if path.is_file() else '  (no profile: py-spy needs ptrace)')
    if bag is not None:
        shutil.rmtree(bag.parent, ignore_errors=True)
    return 0


if __name__ == '__main__':
    os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
    sys.exit(main())
