"""
The MRAC node's per-sample law cost, this tree against another build, side by side.

Times ``make_law(law).step`` as the MRAC node calls it (one sample of a square-wave run at aft
c.g. with sensor noise, the law's own tuning), in microseconds per sample, for each law the
reference build also has. With ``--ref WS`` (a colcon workspace of another checkout, built, e.g.
a ``git worktree`` of an older commit) every round runs the same measurement in a fresh process
of each build in turn, so both see the same machine load; the medians and their ratio are
printed (ratio < 1: this tree is cheaper).

    ./run.sh exec python bench/bench_mrac_step.py [--ref ../old/ros2_ws] [--rounds 5]
"""
from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import statistics
import subprocess
import sys

_PROBE = r"""
import json, sys, time
import numpy as np
from cg_mrac.laws import LAWS, make_law
n = int(sys.argv[1])
rng = np.random.default_rng(0)
y = rng.normal(0.0, 1.0, (n, 2)) * [5e-4, 2e-3]
out = {}
for name in sorted(LAWS):
    law = make_law(name)
    # a plausible state: the aft loop's alpha, q around a 0.05 rad square wave
    best = float('inf')
    for _ in range(3):
        law.reset()
        t0 = time.perf_counter()
        for k in range(n):
            r = 0.05 if (k // 2000) % 2 == 0 else -0.05
            law.step((r + y[k, 0], y[k, 1]), r, 0.001, 0.01)
        best = min(best, (time.perf_counter() - t0) / n * 1e6)
    out[name] = best
print(json.dumps(out))
"""


def _measure(env: dict[str, str] | None, samples: int) -> dict[str, float]:
    out = subprocess.run([sys.executable, '-c', _PROBE, str(samples)], env=env,
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def _ref_env(ws: Path) -> dict[str, str]:
    """Return the environment with ``ws``'s install space in front (its setup.bash, sourced)."""
    setup = ws / 'install' / 'setup.bash'
    if not setup.is_file():
        raise SystemExit(f'bench_mrac_step: {setup} not found (build that workspace first)')
    dump = subprocess.run(['bash', '-c', f'source "{setup}" >/dev/null 2>&1; env -0'],
                          capture_output=True, check=True, env=os.environ.copy()).stdout
    return dict(item.split('=', 1) for item in dump.decode().split('\0') if '=' in item)


def main(argv: list[str] | None = None) -> int:
    """Run the rounds and print the table."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--ref', type=Path, help='colcon workspace of the build to compare with')
    p.add_argument('--rounds', type=int, default=5)
    p.add_argument('--samples', type=int, default=20000, help='samples per measurement')
    args = p.parse_args(argv)
    builds = {'this tree': None}
    if args.ref is not None:
        builds['reference'] = _ref_env(args.ref.resolve())
    runs: dict[str, list[dict[str, float]]] = {b: [] for b in builds}
    for _ in range(args.rounds):
        for name, env in builds.items():
            runs[name].append(_measure(env, args.samples))
    laws = sorted(set.intersection(*(set(r[0]) for r in runs.values())) if args.ref
                  else runs['this tree'][0])
    new_only = sorted(set(runs['this tree'][0]) - set(laws))
    head = '| law | ' + ' | '.join(f'{b} (us/sample)' for b in builds) + (
        ' | ratio |' if args.ref else ' |')
    print(head)
    print('|---|' + '---:|' * (len(builds) + bool(args.ref)))
    for law in laws + new_only:
        med = {b: statistics.median(r[law] for r in rs) if law in rs[0] else None
               for b, rs in runs.items()}
        cells = [f'{v:.1f}' if v is not None else '-' for v in med.values()]
        ratio = (f" | {med['this tree'] / med['reference']:.2f}" if args.ref and
                 med.get('reference') else (' | -' if args.ref else ''))
        print(f'| {law} | ' + ' | '.join(cells) + ratio + ' |')
    print(f'medians of {args.rounds} rounds, {args.samples} samples each, best of 3 per round')
    return 0


if __name__ == '__main__':
    sys.exit(main())
