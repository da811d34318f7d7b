"""
Hostile inputs: one 20 MB message and a flood from a neighbour, side by side with a clean run.

Each round runs the cases one after the other, on the same machine within minutes, all as
``supervisor --mode realtime --set plant.dt_s=0.01 --duration-s D`` (issue 21):

- ``clean``: the run alone;
- ``oversized:/plant/state``, ``oversized:/reference``: ``cg_testing.hostile oversized``
  publishes one sensor_msgs/JointState of 1,000,000 names and positions (20 MB, no run id) on the
  topic ``--at-s`` seconds after step 0 (``--count`` in a row, ``--gap-s`` apart);
- ``flood:/reference``: ``cg_testing.hostile flood`` publishes ``JointState(name=['r'],
  position=[0.05])`` (default QoS, no run id) as fast as one Python process can, for
  ``--flood-s`` seconds from ``--at-s``; its rate is reported;
- ``busy:/cg_unused``: the same flooding process on a topic nobody subscribes: what the flood's
  CPU alone costs the run on this machine (the floor any containment can reach);
- ``...+qos``: the same neighbour publishing with the graph's own QoS (``--graph-qos``), which the
  graph's nodes match: another graph, or a node written with ``cg_common.ros_node`` (the message
  then reaches every node and is refused from its CDR header).

Per case: the run's exit code, missed steps and p99 / max state -> controls latency (the plant's
summary), MRAC losses and fallback steps, RSS growth of every node from just before the message to
``--settle-s`` after it (VmRSS), and, recorded (``--record``), max |alpha| and max |u_ad| over the
run (the bag read back with ``cg_analysis.bag_run``). Figures for docs/faults.md:

    ./run.sh exec python bench/hostile_inputs.py --rounds 3
"""
from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import tempfile
import time

from benchlib import print_table, ros_env, Row, rss_kb
from graphrun import run_graph_bench

__all__ = ['CASES', 'main', 'run_case']

CASES = ('clean', 'oversized:/plant/state', 'oversized:/reference', 'oversized+qos:/plant/state',
         'oversized+qos:/reference', 'flood:/reference', 'flood+qos:/reference', 'busy:/cg_unused')


def _neighbour(case: str, args: argparse.Namespace) -> subprocess.Popen | None:
    kind, _, topic = case.partition(':')
    if kind == 'clean':
        return None
    kind, plus, _ = kind.partition('+')
    cmd = [sys.executable, '-m', 'cg_testing.hostile',
           'flood' if kind in ('flood', 'busy') else kind, '--topic', topic]
    if plus:
        cmd.append('--graph-qos')
    if kind == 'oversized':
        cmd += ['--count', str(args.count), '--gap-s', str(args.gap_s)]
    else:
        cmd += ['--duration-s', str(args.flood_s)]
    if kind == 'busy':
        cmd += ['--match-timeout-s', '0']  # nobody subscribes to its topic
    proc = subprocess.Popen(cmd, env=ros_env(), stdout=subprocess.PIPE, text=True)
    line = proc.stdout.readline()
    if 'ready' not in line:
        raise RuntimeError(f'{case}: the neighbour did not start ({line!r})')
    return proc


def run_case(case: str, args: argparse.Namespace) -> dict:
    """Run one case; return its figures (see module docstring)."""
    neighbour = _neighbour(case, args)
    log_dir = Path(tempfile.mkdtemp(prefix='cg_bench_hostile_'))
    bag = log_dir / 'bag' if args.record else None
    state = {'t0': None, 'fired': None, 'before': {}, 'after': {}}

    def on_running(pids: dict[str, int]) -> None:
        now = time.monotonic()
        plant_log = log_dir / 'plant.log'
        if state['t0'] is None:
            if plant_log.is_file() and 'all nodes up' in plant_log.read_text(errors='replace'):
                state['t0'] = now
            return
        if state['fired'] is None and now - state['t0'] >= args.at_s:
            state['before'] = {n: rss_kb(p)[0] for n, p in pids.items()}
            state['fired'] = now
            if neighbour is not None:
                neighbour.send_signal(signal.SIGUSR1)
        elif state['fired'] is not None and not state['after'] \
                and now - state['fired'] >= args.settle_s:
            state['after'] = {n: rss_kb(p)[0] for n, p in pids.items()}

    try:
        run = run_graph_bench(scenario=args.scenario, mode='realtime',
                              duration_s=args.duration_s, sets=(f'plant.dt_s={args.dt_s}',),
                              record=bag, log_dir=log_dir, on_running=on_running, poll_s=0.1,
                              timeout_s=args.duration_s * 5 + 120)
    finally:
        report = {}
        if neighbour is not None:
            neighbour.send_signal(signal.SIGINT)
            try:
                out, _ = neighbour.communicate(timeout=20)
                lines = [ln for ln in out.splitlines() if ln.startswith('{')]
                report = json.loads(lines[-1]) if lines else {}
            except subprocess.TimeoutExpired:
                neighbour.kill()
                neighbour.wait()
    s = run.summary
    growth = {n: (state['after'].get(n, 0) - v) / 1024 for n, v in state['before'].items()
              if state['after'].get(n)}
    out = {'case': case, 'code': run.code, 'missed_steps': s.get('missed_steps'),
           'deadlines': s.get('deadlines'), 'p99_ms': _ms(s.get('latency_p99_us')),
           'max_ms': _ms(s.get('latency_max_us')), 'mrac_losses': s.get('mrac_losses'),
           'fallback_steps': s.get('fallback_steps'), 'rss_growth_mib': growth,
           'neighbour': report, 'fired': state['fired'] is not None}
    if bag is not None and run.code == 0:
        from cg_analysis.bag_run import read_bag
        res = read_bag(bag).result
        out['max_abs_alpha'] = float(abs(res.alpha).max())
        out['max_abs_u_ad'] = float(abs(res.u_ad).max())
    if run.code == 0:
        shutil.rmtree(log_dir, ignore_errors=True)
    else:
        out['log_dir'] = str(log_dir)
    return out


def _ms(us: object) -> float:
    return round(float(us) / 1000.0, 2) if isinstance(us, float) else float('nan')


def rows(results: list[dict]) -> list[Row]:
    """Bench rows: each case's missed steps against the clean run of its round."""
    out = []
    by_round: dict[int, dict[str, dict]] = {}
    for r in results:
        by_round.setdefault(r['round'], {})[r['case']] = r
    for rnd, cases in sorted(by_round.items()):
        clean = cases.get('clean', {})
        for case, r in cases.items():
            if case == 'clean':
                continue
            worst = max(r['rss_growth_mib'].values(), default=float('nan'))
            base = max(clean.get('rss_growth_mib', {}).values(), default=float('nan'))
            note = (f"exit {r['code']}, p99 {r['p99_ms']} ms (clean {clean.get('p99_ms')}), "
                    f"max {r['max_ms']} ms, mrac_losses {r['mrac_losses']}, RSS growth worst "
                    f'node {worst:+.1f} MiB (clean {base:+.1f})')
            if r.get('neighbour', {}).get('rate_hz') and case.startswith(('flood', 'busy')):
                note += f", neighbour {r['neighbour']['rate_hz']:,.0f} msg/s"
            if 'max_abs_alpha' in r:
                note += (f", max|alpha| {r['max_abs_alpha']:.4f} rad (clean "
                         f"{clean.get('max_abs_alpha', float('nan')):.4f})")
            out.append(Row(f'round {rnd} {case}: missed steps', float(r['missed_steps'] or 0),
                           'clean run, same round', float(clean.get('missed_steps') or 0),
                           '', None, note))
    return out


def main(argv: list[str] | None = None) -> None:
    """Command line."""
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--rounds', type=int, default=1)
    p.add_argument('--cases', nargs='+', default=list(CASES), choices=CASES)
    p.add_argument('--scenario', default='fig3_aft')
    p.add_argument('--duration-s', type=float, default=20.0)
    p.add_argument('--dt-s', type=float, default=0.01)
    p.add_argument('--at-s', type=float, default=5.0, help='neighbour starts this long after '
                   'step 0')
    p.add_argument('--settle-s', type=float, default=8.0, help='RSS is sampled this long after')
    p.add_argument('--count', type=int, default=1, help='oversized messages in a row')
    p.add_argument('--gap-s', type=float, default=1.0)
    p.add_argument('--flood-s', type=float, default=10.0)
    p.add_argument('--record', action='store_true', help='record and read max |alpha| back')
    p.add_argument('--json', type=Path, help='write every case as JSON lines here')
    args = p.parse_args(argv)
    results = []
    for rnd in range(1, args.rounds + 1):
        for case in args.cases:
            r = run_case(case, args)
            r['round'] = rnd
            results.append(r)
            print(json.dumps(r), flush=True)
            if args.json:
                with open(args.json, 'a', encoding='utf-8') as fh:
                    fh.write(json.dumps(r) + '\n')
    print()
    print(f'load average {os.getloadavg()}')
    print_table(rows(results))


if __name__ == '__main__':
    main()
