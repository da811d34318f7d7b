"""
Throughput of the batched study kernel against one-at-a-time simulation, in one run.

Prints scenario-steps per second of ``cg_analysis.study_kernel.run_batch`` (B scenarios per numpy
step) and of ``cg_sim.simulator.simulate`` (one scenario, the nodes' step functions), both
per wall-clock second and per CPU second of this process (the kernel is single-threaded, so the
CPU-second figure is the one-core rate even on a loaded machine).

    ./run.sh exec python bench/bench_study_kernel.py [--batch 1024] [--seconds 10]
"""
from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
os.environ.setdefault('OMP_NUM_THREADS', '1')

from cg_analysis.study_kernel import run_batch  # noqa: E402
from cg_sim.scenario import get_scenario  # noqa: E402
from cg_sim.simulator import simulate  # noqa: E402
import numpy as np  # noqa: E402


def _timed(fn):
    w0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - w0, time.process_time() - c0


def main(argv: list[str] | None = None) -> int:
    """Run both measurements and print them."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--batch', type=int, default=1024, help='scenarios per batch')
    parser.add_argument('--seconds', type=float, default=10.0,
                        help='simulated seconds per batched scenario')
    parser.add_argument('--single-seconds', type=float, default=5.0,
                        help='simulated seconds of the one-at-a-time run')
    parser.add_argument('--law', default='paper')
    args = parser.parse_args(argv)
    base = get_scenario('fig3_aft').replace(duration_s=args.seconds, law=args.law)
    amps = np.geomspace(0.002, 0.2, args.batch)
    gammas = np.geomspace(10.0, 1000.0, args.batch)[::-1]
    scs = [base.replace(reference={'amplitude_rad': float(a)},
                        mrac={'gamma_z': float(g), 'gamma_r': float(g)})
           for a, g in zip(amps, gammas)]
    steps = len(scs) * scs[0].n_steps
    _, wall, cpu = _timed(lambda: run_batch(scs))
    single = base.replace(duration_s=args.single_seconds)
    _, wall1, cpu1 = _timed(lambda: simulate(single))
    steps1 = single.n_steps
    print(f'batched kernel : {steps / wall / 1e6:8.3f} M scenario-steps/s wall, '
          f'{steps / cpu / 1e6:8.3f} M per CPU second  (B={len(scs)}, {scs[0].n_steps} steps, '
          f'law {args.law})')
    print(f'one at a time  : {steps1 / wall1 / 1e6:8.4f} M scenario-steps/s wall, '
          f'{steps1 / cpu1 / 1e6:8.4f} M per CPU second  (simulate, {steps1} steps)')
    print(f'speed-up       : {(steps / cpu) / (steps1 / cpu1):8.1f} x per CPU second')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
