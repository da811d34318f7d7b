"""
Lock-step closed loop through the real node graph: steps/s and the multiple of real time.

Plant, baseline, MRAC, reference (and the recorder) run as separate processes, dt = 1 ms; the
plant advances as soon as u_bl and u_ad of step k are in. The figure is the plant's own
``steps_per_s`` (shutdown summary, first step to last); the reference is the in-process
simulator on the same scenario, measured in the same run. "Nothing lost": the bag, read back
with the independent ``rosbags`` reader, holds every step on every per-step topic.

Run alone::

    ./run.sh exec python bench/bench_lockstep.py [--duration-s 20] [--no-plain]
"""
from __future__ import annotations

import argparse
import math
import os
from pathlib import Path
import sys
import tempfile
from typing import Optional

from benchlib import BENCH_DIR, print_table, Row
from graphrun import cleanup, CpuSampler, run_graph_bench
import ref_simulator

__all__ = ['PER_STEP_TOPICS', 'bag_counts', 'rows']

#: Topics that carry exactly one message per step in lock-step mode.
PER_STEP_TOPICS = ('/plant/state', '/plant/applied', '/reference', '/baseline/output',
                   '/mrac/output')
TARGET_STEPS_PER_S = 3000.0


def executor_env() -> dict[str, str]:
    """
    Environment that makes the graph's nodes spin a SingleThreadedExecutor.

    ``executor_single/sitecustomize.py`` first on PYTHONPATH: it calls
    ``cg_common.ros_node.set_default_executor`` in each process.
    """
    paths = [os.path.join(BENCH_DIR, 'executor_single'), BENCH_DIR]
    paths += [p for p in os.environ.get('PYTHONPATH', '').split(os.pathsep) if p]
    return {'PYTHONPATH': os.pathsep.join(paths)}


def bag_counts(bag: Path) -> dict[str, int]:
    """Messages per topic in ``bag``, counted by iterating it with ``rosbags``."""
    from rosbags.highlevel import AnyReader
    counts: dict[str, int] = {}
    with AnyReader([bag]) as reader:
        for conn, _t, _raw in reader.messages():
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
    return counts


def lockstep(duration_s: float, record: bool, extra_env: Optional[dict] = None,
             sets: tuple[str, ...] = ()) -> dict:
    """One lock-step run; returns steps/s, exit code and (with ``record``) the lost counts."""
    bag = Path(tempfile.mkdtemp(prefix='cg_bench_bag_')) / 'bag' if record else None
    retried = 0
    while True:
        cpu = CpuSampler(5 if record else 4)
        run = run_graph_bench(mode='lockstep', duration_s=duration_s, record=bag,
                              timeout_s=120 + duration_s * 20, extra_env=extra_env, sets=sets,
                              on_running=cpu, poll_s=0.5)
        # the supervisor's wait for the recorder's 'ready' status sometimes times out on a
        # loaded machine (exit 1 before step 0): that is a start-up failure, not a result
        if run.code == 0 or run.summary or retried >= 2:
            break
        retried += 1
        print(f'  lock-step run did not start (exit {run.code}); retrying', file=sys.stderr)
    n = int(round(duration_s / 1e-3))
    out = {'code': run.code, 'steps_per_s': float(run.summary.get('steps_per_s', math.nan)),
           'steps': int(run.summary.get('step', 0)), 'n_steps': n, 'wall_s': run.wall_s,
           'log_dir': str(run.log_dir), 'retried': retried, 'cores': cpu.cores(),
           'cpu_by_node': cpu.per_node()}
    out['cpu_ms_per_step'] = 1e3 * out['cores'] / out['steps_per_s']
    if bag is not None:
        try:
            counts = bag_counts(bag)
        except Exception as err:  # noqa: BLE001 - a broken bag is a result too
            counts = {}
            out['bag_error'] = str(err)
        out['counts'] = counts
        out['lost'] = sum(max(0, n - counts.get(t, 0)) for t in PER_STEP_TOPICS)
    if run.code == 0:
        cleanup(run)
    return out


#: Samples the reference node publishes ahead in the "reference ahead" rows (issue 14).
AHEAD_SAMPLES = 50


def rows(quick: bool = False, duration_s: Optional[float] = None, plain: bool = True,
         extra_env: Optional[dict] = None, ahead: bool = True) -> list[Row]:
    """
    Rows: graph with recorder, graph without recorder, both against ``simulate``.

    With ``ahead`` also both with the reference node ``AHEAD_SAMPLES`` samples ahead
    (``reference.ahead_samples``), each beside the default (one sample ahead) of the same run.
    """
    d = duration_s or (5.0 if quick else 20.0)
    sim = ref_simulator.measure('fig3_aft', d)
    rec = lockstep(d, True, extra_env)
    note = (f"exit {rec['code']}, {rec['steps']}/{rec['n_steps']} steps, lost {rec.get('lost')}"
            f", {rec['steps_per_s'] * 1e-3:.2f}x real time")
    if rec['retried']:
        note += f", {rec['retried']} start-up retries"

    if rec.get('bag_error'):
        note += f", bag: {rec['bag_error'][:60]}"
    ok = rec['code'] == 0 and rec.get('lost') == 0 and rec['steps_per_s'] >= TARGET_STEPS_PER_S
    nodes = ', '.join(f'{n} {1e3 * c / rec["steps_per_s"]:.2f}'
                      for n, c in sorted(rec['cpu_by_node'].items()))
    out = [Row('lock-step graph + recorder, dt 1 ms (steps/s)', rec['steps_per_s'],
               'simulate() in-process', sim['rate'], f'>= {TARGET_STEPS_PER_S:,.0f}, 0 lost',
               ok, note),
           Row('lock-step graph + recorder: CPU per step, all nodes (ms)',
               rec['cpu_ms_per_step'], 'simulate() wall time per step (ms)', 1e3 / sim['rate'],
               f'<= {2e3 / TARGET_STEPS_PER_S:.2f} (2 cores at 3,000 steps/s)',
               rec['cpu_ms_per_step'] <= 2e3 / TARGET_STEPS_PER_S, nodes)]
    if plain:
        bare = lockstep(d, False, extra_env)
        out.append(Row('lock-step graph, no recorder (steps/s)', bare['steps_per_s'],
                       'simulate() in-process', sim['rate'], f'>= {TARGET_STEPS_PER_S:,.0f}',
                       bare['code'] == 0 and bare['steps_per_s'] >= TARGET_STEPS_PER_S,
                       f"exit {bare['code']}, {bare['steps_per_s'] * 1e-3:.2f}x real time, "
                       f"CPU {bare['cpu_ms_per_step']:.2f} ms/step"))
    if ahead:
        sets = (f'reference.ahead_samples={AHEAD_SAMPLES}',)
        for record, base in ([(False, bare)] if plain else []) + [(True, rec)]:
            run = lockstep(d, record, extra_env, sets=sets)
            label = 'with recorder' if record else 'no recorder'
            lost = f", lost {run.get('lost')}" if record else ''
            out.append(Row(f'lock-step graph, reference {AHEAD_SAMPLES} samples ahead, {label} '
                           '(steps/s)', run['steps_per_s'],
                           'the same, reference 1 sample ahead (above)',
                           base['steps_per_s'],
                           '0 lost' if record else '-',
                           run['code'] == 0 and (not record or run.get('lost') == 0),
                           f"exit {run['code']}{lost}, CPU {run['cpu_ms_per_step']:.2f} ms/step"))
    return out


def main(argv: list[str] | None = None) -> None:
    """Command line."""
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--duration-s', type=float, default=20.0, help='simulated seconds per run')
    p.add_argument('--no-plain', action='store_true', help='skip the run without recorder')
    p.add_argument('--no-ahead', action='store_true',
                   help=f'skip the runs with the reference {AHEAD_SAMPLES} samples ahead')
    p.add_argument('--executor', choices=('events', 'single'),
                   help="the nodes' executor (default: the nodes' own, events)")
    a = p.parse_args(argv)
    env = executor_env() if a.executor == 'single' else None
    print_table(rows(duration_s=a.duration_s, plain=not a.no_plain, extra_env=env,
                     ahead=not a.no_ahead))


if __name__ == '__main__':
    os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
    main()
