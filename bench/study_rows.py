"""
Study kernel rows for the bench table: runs ``bench_study_kernel.py`` (issue 6) and parses it.

That script prints, in one run, the batched kernel's and ``simulate``'s scenario-steps per
second, per wall second and per CPU second of its process; the table takes the CPU-second
figures (the kernel is single-threaded, so they hold on a shared machine) and the wall ones in
the note. Run alone::

    ./run.sh exec python bench/study_rows.py [--quick]
"""
from __future__ import annotations

import argparse
import math
import os
import re
import subprocess
import sys

from benchlib import BENCH_DIR, print_table, ros_env, Row

__all__ = ['parse', 'rows']

TARGET = 2.0e6
_LINE = re.compile(r'^(batched kernel|one at a time)\s*:\s*([\d.]+) M scenario-steps/s wall,\s*'
                   r'([\d.]+) M per CPU second', re.M)


def parse(text: str) -> dict[str, tuple[float, float]]:
    """'batched' / 'single' -> (wall, cpu) scenario-steps/s from the script's output."""
    out = {}
    for m in _LINE.finditer(text):
        key = 'batched' if m.group(1).startswith('batched') else 'single'
        out[key] = (float(m.group(2)) * 1e6, float(m.group(3)) * 1e6)
    return out


def rows(quick: bool = False) -> list[Row]:
    """Row: batched kernel vs one scenario at a time, scenario-steps per CPU second."""
    args = ['--batch', '256', '--seconds', '2', '--single-seconds', '2'] if quick else []
    script = os.path.join(BENCH_DIR, 'bench_study_kernel.py')
    if not os.path.isfile(script):
        return [Row('study kernel (scenario-steps/s)', math.nan,
                    note='bench/bench_study_kernel.py (issue 6) is missing')]
    proc = subprocess.run([sys.executable, script, *args], env=ros_env(), capture_output=True,
                          text=True, timeout=1200)
    got = parse(proc.stdout)
    if 'batched' not in got or 'single' not in got:
        return [Row('study kernel (scenario-steps/s)', math.nan,
                    note=f'no figures (exit {proc.returncode}): {proc.stderr[-120:]!r}')]
    (bw, bc), (sw, sc) = got['batched'], got['single']
    return [Row('study kernel batched (scenario-steps per CPU s)', bc,
                'one at a time, simulate()', sc, f'>= {TARGET / 1e6:g} M/s', bc >= TARGET,
                f'wall: {bw / 1e6:.2f} M/s vs {sw / 1e6:.4f} M/s'
                + (' (quick: B=256, 2 s)' if quick else ' (B=1024, 10 s)'))]


def main(argv: list[str] | None = None) -> None:
    """Command line."""
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--quick', action='store_true')
    print_table(rows(p.parse_args(argv).quick))


if __name__ == '__main__':
    main()
