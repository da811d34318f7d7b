# Copyright 2026 cg-mrac developers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

r"""
Robustness study of the adaptive laws: grids / random samples, classified, mapped, resumable.

    study grid --laws paper normalised --gammas 10 100 1000 --epsilons 0.01 0.02 \\
               --amplitudes 0.002 0.02 0.2 --duration 400 --out study_out/paper
    study sample --n 500 --laws paper --gamma-range 1 1000 --epsilon-range 0.001 0.1 ...
    study headline --out study_out/headline     (the recommended law and tuning, 20 noise seeds)
    study headline --law normalised --gamma 2 --epsilon 0.2 --out study_out/headline_normalised
    study margin --laws paper --gammas 100 1000 --epsilons 0.02 --out study_out/margin
    study maps --out study_out/paper        (re-draw the maps of saved results)

Every run goes through the batched kernel (cg_analysis.study_kernel, the nodes' maths); results go
to <out>/results.parquet (and results.csv with --csv), maps to <out>/maps/*.png. Rerunning the
same command with the same --out resumes: finished batches are kept in <out>/parts/.
Local processes by default (--jobs), or a Dask cluster with --scheduler tcp://host:8786.
``margin`` searches the time-delay margin of baseline-only and of each law and tuning given
(cg_analysis.study_margin, in this process): <out>/margin.json, margin.md, margin.png.

Exit codes: 0 done (headline: target met), 1 headline target not met / no saved results (maps),
2 bad arguments or an unreachable scheduler (one line on stderr, before any case runs).

Over 400 lines: one study: its grid, runs and report.
"""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
import sys
from typing import Any, Sequence

from cg_analysis.study_cases import (Case, CG_MOTIONS, grid_cases, sample_cases,
                                     STUDY_DT_S)
from cg_analysis.study_maps import write_maps
from cg_analysis.study_margin import (MarginTest, scenario_delay_margin, search_margins,
                                      write_margin_figure)
from cg_analysis.study_metrics import STATUSES, Thresholds
from cg_analysis.study_runner import (read_results, run_study, SCHEDULER_TIMEOUT_S,
                                      SchedulerUnreachable, write_table)
from cg_common.cli import OneLineParser
from cg_common.errors import ParameterError
from cg_common.settings import with_changes
from cg_common.validation import check_scalar, float_from_text
from cg_mrac.laws import law_settings, LAWS, RECOMMENDED_LAW
from cg_mrac.settings import MracSettings
from cg_plant.plant_settings import ADMIRE_SERVO
import numpy as np

__all__ = ['HEADLINE_AMPLITUDES', 'HEADLINE_LAW', 'HEADLINE_SEEDS', 'HELD_OUT_CASES',
           'HELD_OUT_SEED', 'headline_cases',
           'headline_rows', 'headline_verdict', 'main', 'margin_table', 'summary']

#: The headline's command amplitudes (rad): 0.002 to 0.2 (100x).
HEADLINE_AMPLITUDES = (0.002, 0.005, 0.02, 0.05, 0.1, 0.2)
#: The recommended law: ``study headline`` runs it, with its own tuning, when given no law.
HEADLINE_LAW = RECOMMENDED_LAW
#: Noise seeds of every noisy headline case (the worst one is reported).
HEADLINE_SEEDS = 20
#: A c.g. drift or store release must be back within the bound this long after it (s).
RECOVERY_LIMIT_S = 30.0
#: Error reduction the constant-c.g. lines need, without and with sensor noise.
TARGET_CLEAN = 27.0
TARGET_NOISY = 10.0
#: First of the held-out noise seeds: a range disjoint from the tuning seeds 0..HEADLINE_SEEDS-1.
HELD_OUT_SEED = 1000
#: Cases the tuning never used: (name, c.g. motion, command profile, period (s), duration (s)).
HELD_OUT_CASES = (
    ('mid c.g. 0.5', 'mid', 'square', 20.0, 400.0),
    ('square 10 s', 'aft', 'square', 10.0, 200.0),
    ('square 40 s', 'aft', 'square', 40.0, 400.0),
    ('3-2-1-1', 'aft', 'multistep_3211', 20.0, 200.0),
    ('sweep 0.1-3 rad/s', 'aft', 'sweep', 60.0, 300.0),
)


def _parse_set(items: Sequence[str] | None) -> dict[str, Any]:
    """Return ``NAME=VALUE`` items as MRAC settings (JSON values; else text or the float spelt)."""
    out: dict[str, Any] = {}
    for item in items or ():
        if '=' not in item:
            raise ParameterError(f'--set expects NAME=VALUE; found {item!r}')
        key, text = item.split('=', 1)
        try:
            out[key] = json.loads(text)
        except json.JSONDecodeError:
            number = float_from_text(text)
            out[key] = text if number is None else number
    try:
        with_changes(MracSettings(), **out)
    except (ParameterError, ValueError) as err:
        raise ParameterError(f'--set: {err}') from None
    return out


def _count(name: str, value: int, lo: int) -> None:
    if value < lo:
        raise ParameterError(f'{name} must be an integer >= {lo}; found {value}')


def _check_args(args: argparse.Namespace) -> None:
    """Refuse every out-of-range option before any case is built (ParameterError, one line)."""
    if args.out.exists() and not args.out.is_dir():
        raise ParameterError(f'--out {args.out} exists and is not a directory')
    if args.cmd == 'maps':
        return
    if args.cmd == 'margin':
        _check_margin_args(args)
        return
    if args.jobs is not None:
        _count('--jobs', args.jobs, 1)
    _count('--batch-size', args.batch_size, 1)
    _count('--seed', args.seed, 0)
    check_scalar('--bound-rel', args.bound_rel, lo=0.0, lo_open=True)
    check_scalar('--drift-tol', args.drift_tol, lo=0.0)
    check_scalar('--scheduler-timeout-s', args.scheduler_timeout_s, lo=0.0, lo_open=True)
    if args.cmd == 'headline':
        for name in ('gamma', 'epsilon'):
            if getattr(args, name) is not None:
                check_scalar(f'--{name}', getattr(args, name), lo=0.0)
        check_scalar('--long', args.long, lo=STUDY_DT_S)
        _count('--seeds', args.seeds, 1)
        return
    for level in args.noise:
        check_scalar('--noise', level, lo=0.0)
    if round(check_scalar('--duration', args.duration, lo=0.0, lo_open=True) / STUDY_DT_S) < 1:
        raise ParameterError(f'--duration must be at least one sample ({STUDY_DT_S} s); '
                             f'found {args.duration}')
    check_scalar('--period', args.period, lo=0.0, lo_open=True, hi=1.0e5)
    if args.cmd == 'grid':
        _count('--seeds', args.seeds, 1)
        for g in args.gammas:
            check_scalar('--gammas', g, lo=0.0)
        for e in args.epsilons:
            check_scalar('--epsilons', e, lo=0.0)
        for a in args.amplitudes:
            if check_scalar('--amplitudes', a, lo=-1.0, hi=1.0) == 0.0:
                raise ParameterError('--amplitudes must not hold 0 (the measures are relative '
                                     'to the amplitude); found 0.0')
    else:
        _count('--n', args.n, 1)
        for name, (lo, hi), top in (('--gamma-range', args.gamma_range, None),
                                    ('--epsilon-range', args.epsilon_range, None),
                                    ('--amplitude-range', args.amplitude_range, 1.0)):
            check_scalar(name, lo, lo=0.0, lo_open=True, hi=top)
            check_scalar(name, hi, lo=0.0, lo_open=True, hi=top)
            if hi < lo:
                raise ParameterError(f'{name} needs LO <= HI; found {lo} {hi}')


def _check_margin_args(args: argparse.Namespace) -> None:
    if args.laws and not (args.gammas and args.epsilons):
        raise ParameterError('margin: --laws needs --gammas and --epsilons')
    for g in args.gammas:
        check_scalar('--gammas', g, lo=0.0)
    for e in args.epsilons:
        check_scalar('--epsilons', e, lo=0.0)
    if check_scalar('--amplitude', args.amplitude, lo=-1.0, hi=1.0) == 0.0:
        raise ParameterError('--amplitude must not be 0 (the test is relative to it)')
    check_scalar('--period', args.period, lo=0.0, lo_open=True, hi=1.0e5)
    if round(check_scalar('--duration', args.duration, lo=0.0, lo_open=True)
             / STUDY_DT_S) < round(args.period / STUDY_DT_S):
        raise ParameterError(f'--duration must hold at least one period ({args.period:g} s); '
                             f'found {args.duration}')
    check_scalar('--noise', args.noise, lo=0.0)
    if check_scalar('--delay-on', args.delay_on, lo=0.0) >= 0.75 * args.duration:
        raise ParameterError(f'--delay-on must leave the last quarter of the run after it '
                             f'(< 0.75 --duration = {0.75 * args.duration:g} s); found '
                             f'{args.delay_on:g}')
    check_scalar('--max-delay', args.max_delay, lo=0.0, lo_open=True, hi=1.0)
    check_scalar('--tol', args.tol, lo=0.0, lo_open=True)
    _count('--points', args.points, 1)
    _count('--seed', args.seed, 0)
    check_scalar('--bound-rel', args.bound_rel, lo=0.0, lo_open=True)
    check_scalar('--floor', args.floor, lo=0.0)
    check_scalar('--decay', args.decay, lo=0.0, lo_open=True, hi=1.0)


def margin_table(results, configs) -> str:
    """Markdown table of the margin search (``configs``: (case or None, label) per result)."""
    lines = ['| configuration | delay margin (ms) | first unstable (ms) | why unstable there | '
             'settled margin (ms) | first ringing (ms) | fixed-gain DM (ms) |',
             '|---|---:|---:|---|---:|---:|---:|']

    def ms(v: float) -> str:
        return f'{v * 1e3:.2f}' if math.isfinite(v) else '-'

    for r, (sc, _) in zip(results, configs):
        why = next((w for d, _, _, w in r.evaluations if d == r.unstable_s), '-')
        why = why.replace('|', '\\|')
        fixed = scenario_delay_margin(sc, r.gains_at_zero)[0]
        note = f' ({r.note})' if r.note else ''
        lines.append(f'| {r.label} | {ms(r.margin_s)} | {ms(r.unstable_s)} | {why}{note} | '
                     f'{ms(r.settled_s)} | {ms(r.unsettled_s)} | {fixed * 1e3:.1f} |')
    return '\n'.join(lines)


def _margin(args: argparse.Namespace) -> int:
    extra = _parse_set(args.set)
    plant: dict[str, Any] = {'servo_enabled': True, **ADMIRE_SERVO} if args.servo else {}
    if args.delay_on:
        plant['input_delay_on_s'] = args.delay_on
    base = Case(amplitude_rad=args.amplitude, cg=args.cg, noise=args.noise,
                duration_s=args.duration, period_s=args.period, seed=args.seed)
    configs = [(base.baseline().replace(plant=plant), 'baseline only')]
    for law in args.laws:
        for g in args.gammas:
            for e in args.epsilons:
                case = Case(law, g, e, args.amplitude, args.cg, args.noise, args.duration,
                            args.period, args.seed, tuple(sorted(extra.items())))
                configs.append((case.scenario().replace(plant=plant),
                                f'{law}, gamma {g:g}, epsilon {e:g}'))
    test = MarginTest(bound_rel=args.bound_rel, floor=args.floor, decay=args.decay)
    results = search_margins([c for c, _ in configs], [lb for _, lb in configs],
                             max_delay_s=args.max_delay, tol_s=args.tol, points=args.points,
                             test=test, log=None if args.no_progress else print)
    args.out.mkdir(parents=True, exist_ok=True)
    table = margin_table(results, configs)
    (args.out / 'margin.md').write_text(table + '\n')
    (args.out / 'margin.json').write_text(json.dumps(
        {'args': {k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items()},
         'results': [r.as_row() for r in results]}, indent=1) + '\n')
    print(table)
    if not args.no_figure:
        write_margin_figure(args.out / 'margin.png', results, [c for c, _ in configs])
        print(f'figure written to {args.out / "margin.png"}')
    return 0


def headline_tuning(law: str, gamma: float | None = None,
                    epsilon: float | None = None) -> tuple[float, float, dict[str, Any]]:
    """Return (gamma, epsilon, further settings): the law's own tuning where not given."""
    cfg = law_settings(law)
    own_gamma, own_eps = ((cfg.gamma_n, cfg.epsilon_n) if LAWS[law].normalised
                          else (cfg.gamma_z, cfg.epsilon))
    extra = {k: v for k, v in LAWS[law].tuning.items()
             if k not in ('gamma_n', 'epsilon_n', 'gamma_z', 'gamma_r', 'gamma_i', 'epsilon')}
    return (own_gamma if gamma is None else gamma, own_eps if epsilon is None else epsilon,
            extra)


def headline_cases(law: str = HEADLINE_LAW, gamma: float | None = None,
                   epsilon: float | None = None, extra: dict[str, Any] | None = None,
                   amplitudes: Sequence[float] = HEADLINE_AMPLITUDES, long_s: float = 1000.0,
                   seed: int = 0, seeds: int = HEADLINE_SEEDS,
                   held_out_seed: int = HELD_OUT_SEED, held_out_cases: bool = True) -> list[Case]:
    """
    Build the headline cases of one law and tuning (its own where ``gamma``/``epsilon`` are None).

    The target cases, at every amplitude: aft c.g. to ``long_s``, forward c.g. to 200 s, c.g.
    drift 0 -> 1 over 0-300 s (400 s) and store release at 100 s (300 s); without noise (seed
    ``seed``) and with noise level 1 over ``seeds`` seeds from ``seed`` on (the tuning set) and
    as many from ``held_out_seed`` on (held out). With ``held_out_cases`` also
    ``HELD_OUT_CASES`` at every amplitude, without noise and over the held-out seeds.
    """
    gamma, epsilon, own = headline_tuning(law, gamma, epsilon)
    ex = tuple(sorted({**own, **(extra or {})}.items()))
    runs = (('aft', 'square', 20.0, long_s), ('forward', 'square', 20.0, 200.0),
            ('drift', 'square', 20.0, 400.0), ('step', 'square', 20.0, 300.0))
    tuning = list(range(seed, seed + seeds))
    held = list(range(held_out_seed, held_out_seed + seeds))
    if set(tuning) & set(held):
        raise ParameterError(f'the held-out seeds ({held_out_seed}..{held[-1]}) overlap the '
                             f'tuning seeds ({seed}..{tuning[-1]})')
    plan = [(r, (0.0, [seed]), (1.0, tuning + held)) for r in runs]
    if held_out_cases:
        plan += [((cg, profile, period, duration), (0.0, [seed]), (1.0, held))
                 for _, cg, profile, period, duration in HELD_OUT_CASES]
    cases = []
    for (cg, profile, period, duration), *noises in plan:
        for noise, seed_list in noises:
            for a in amplitudes:
                cases += [Case(law, gamma, epsilon, a, cg, noise, duration, period, s, ex,
                               profile) for s in seed_list]
    return cases


def _targets(noise: float) -> float:
    """Return the error reduction a constant-c.g. line needs, with noise or without."""
    return TARGET_NOISY if noise > 0.0 else TARGET_CLEAN


def _row_ok(r: dict[str, Any], target: float) -> bool:
    if r['cg'] in ('aft', 'mid'):
        return (r['status'] == 'converged' and r['reduction_200'] >= target
                and r['reduction_end'] >= target)
    if r['cg'] == 'forward':
        limit = 1.0 if r['noise'] > 0.0 else 0.0005  # 0.000 % as printed, without noise
        return r['status'] != 'unstable' and r['rms_vs_baseline_pct'] < limit
    return r['status'] != 'unstable' and r['recovery_s'] <= RECOVERY_LIMIT_S


def _line(r: dict[str, Any]) -> str:
    """Return the name of a headline line: the c.g. motion, or the held-out case."""
    label = r['cg']
    for name, cg, profile, period, _ in HELD_OUT_CASES:
        if (cg, profile, period) == (r['cg'], r['profile'], r['period_s']):
            return name
    return label


def headline_rows(rows: Sequence[dict[str, Any]], target: float | None = None,
                  held_out_seed: int = HELD_OUT_SEED) -> list[dict[str, Any]]:
    """
    One row per (seed set, line, noise, amplitude): the worst seed of each measure.

    ``set``: 'tuning' (seeds below ``held_out_seed``) or 'held-out' (a noise-free run belongs to
    both); ``seeds``: how many runs; ``failed``: how many of them miss the requirement
    (``target`` x error reduction, default 27 without noise and 10 with it); ``status`` the
    worst class (unstable > pinned > drifting > converged); reductions the smallest, RMS vs
    baseline and recovery the largest over the seeds.
    """
    groups: dict[tuple, list[dict[str, Any]]] = {}
    for r in rows:
        line = _line(r)
        sets = (('tuning', 'held-out') if r['noise'] == 0.0 else
                ('held-out',) if r['seed'] >= held_out_seed else ('tuning',))
        if line not in ('aft', 'forward', 'drift', 'step'):
            sets = ('held-out',)
        for st in sets:
            groups.setdefault((st, line, r['noise'], r['amplitude_rad']), []).append(r)
    out = []
    for (st, line, noise, amp), rs in groups.items():
        tg = _targets(noise) if target is None else target
        out.append({'set': st, 'line': line, 'cg': rs[0]['cg'], 'noise': noise,
                    'amplitude_rad': amp, 'seeds': len(rs), 'target': tg,
                    'failed': sum(not _row_ok(r, tg) for r in rs),
                    'status': min((r['status'] for r in rs), key=STATUSES.index),
                    'reduction_200': min(r['reduction_200'] for r in rs),
                    'reduction_end': min(r['reduction_end'] for r in rs),
                    'rms_vs_baseline_pct': max(r['rms_vs_baseline_pct'] for r in rs),
                    'recovery_s': max(r['recovery_s'] for r in rs)})
    order = ['aft', 'forward', 'drift', 'step'] + [c[0] for c in HELD_OUT_CASES]
    return sorted(out, key=lambda r: (r['set'] != 'tuning', order.index(r['line']), r['noise'],
                                      r['amplitude_rad']))


def headline_verdict(rows: Sequence[dict[str, Any]], target: float | None = None,
                     held_out_seed: int = HELD_OUT_SEED) -> tuple[str, bool]:
    """
    Markdown tables of the headline (worst seed per line) and whether the held-out lines meet it.

    aft: converged and >= the target error reduction (27 x without noise, 10 x with it) at 200 s
    and at the end; forward: RMS(adaptive - baseline only) < 1 % of the amplitude with noise,
    0.000 % without; drift and step: back within the bound <= RECOVERY_LIMIT_S after the end of
    the drift / the release. None unstable. The verdict is on the held-out seeds of these four
    lines; the tuning seeds and the held-out cases (``HELD_OUT_CASES``, judged like aft) are
    reported beside them.
    """
    head = ('| c.g. / case | noise | amplitude (rad) | seeds | worst class | reduction @200 s | '
            'reduction @end | RMS vs baseline (% amp) | recovery (s) | runs failing | ok |\n'
            '|---|---|---:|---:|---|---:|---:|---:|---:|---:|---|')
    parts, all_ok = [], True
    lines = headline_rows(rows, target, held_out_seed)
    for st, title in (('tuning', 'Tuning set (the seeds the tuning was chosen on)'),
                      ('held-out', 'Held-out seeds and cases (never used for tuning)')):
        body = []
        for r in (x for x in lines if x['set'] == st):
            ok = r['failed'] == 0
            if st == 'held-out' and r['line'] in ('aft', 'forward', 'drift', 'step'):
                all_ok &= ok
            body.append(f"| {r['line']} | x{r['noise']:g} | {r['amplitude_rad']:g} | "
                        f"{r['seeds']} | {r['status']} | {r['reduction_200']:.1f} | "
                        f"{r['reduction_end']:.1f} | {r['rms_vs_baseline_pct']:.3f} | "
                        f"{r['recovery_s']:.0f} | {r['failed']} | {'yes' if ok else 'NO'} |")
        if body:
            parts.append(f'**{title}**\n\n{head}\n' + '\n'.join(body))
    return '\n\n'.join(parts), all_ok


def summary(rows: Sequence[dict[str, Any]]) -> str:
    """Count run classes per law, with and the median error reduction of the converged runs."""
    lines = ['| law | runs | ' + ' | '.join(STATUSES) + ' | median reduction (converged) |',
             '|---|---:|' + '---:|' * len(STATUSES) + '---:|']
    for law in sorted({r['law'] for r in rows}):
        sub = [r for r in rows if r['law'] == law]
        counts = [sum(r['status'] == s for r in sub) for s in STATUSES]
        conv = [r['reduction_end'] for r in sub if r['status'] == 'converged']
        med = f'{np.median(conv):.1f}' if conv else '-'
        lines.append(f'| {law} | {len(sub)} | ' + ' | '.join(map(str, counts)) + f' | {med} |')
    return '\n'.join(lines)


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument('--out', type=Path, required=True, help='output directory (resume key)')
    p.add_argument('--jobs', type=int, default=None, help='local worker processes (default: all '
                   'cores this process may use)')
    p.add_argument('--scheduler', default=None, help='Dask distributed scheduler address, e.g. '
                   'tcp://10.0.0.5:8786 (default: local processes)')
    p.add_argument('--scheduler-timeout-s', type=float, default=SCHEDULER_TIMEOUT_S,
                   help='give up reaching --scheduler after this long (s); exit code 2')
    p.add_argument('--batch-size', type=int, default=256, help='cases per kernel batch')
    p.add_argument('--csv', action='store_true', help='also write results.csv')
    p.add_argument('--no-progress', action='store_true', help='no progress bar')
    p.add_argument('--no-maps', action='store_true', help='do not draw the PNG maps')
    p.add_argument('--set', nargs='*', metavar='NAME=VALUE',
                   help='further MRAC settings for every case (m0=0.002 modification=sigma ...)')
    p.add_argument('--seed', type=int, default=0, help='noise (and sampling) seed')
    p.add_argument('--bound-rel', type=float, default=Thresholds.bound_rel,
                   help='unstable when max |alpha| or |u| exceeds this times the amplitude')
    p.add_argument('--drift-tol', type=float, default=Thresholds.drift_tol,
                   help='drifting when |K(T) - K(3T/4)| exceeds this')


def _space(p: argparse.ArgumentParser) -> None:
    p.add_argument('--laws', nargs='+', default=['paper'], choices=sorted(LAWS))
    p.add_argument('--cg', nargs='+', default=['aft'], choices=list(CG_MOTIONS))
    p.add_argument('--noise', nargs='+', type=float, default=[0.0],
                   help='noise levels, multiples of std (0.0005 rad, 0.002 rad/s)')
    p.add_argument('--duration', type=float, default=200.0, help='run length (s)')
    p.add_argument('--period', type=float, default=20.0, help='square-wave period (s)')


def build_parser() -> argparse.ArgumentParser:
    """Build the command-line interface (sub-commands grid, sample, headline, margin, maps)."""
    parser = OneLineParser(prog='study', description=__doc__.splitlines()[1])
    sub = parser.add_subparsers(dest='cmd', required=True)
    g = sub.add_parser('grid', help='full factorial grid')
    _space(g)
    g.add_argument('--gammas', nargs='+', type=float, required=True)
    g.add_argument('--epsilons', nargs='+', type=float, required=True)
    g.add_argument('--amplitudes', nargs='+', type=float, required=True)
    g.add_argument('--seeds', type=int, default=1, help='noise seeds per noisy case (from '
                   '--seed on)')
    _common(g)
    s = sub.add_parser('sample', help='random (log-uniform) samples')
    _space(s)
    s.add_argument('--n', type=int, required=True)
    s.add_argument('--gamma-range', nargs=2, type=float, required=True)
    s.add_argument('--epsilon-range', nargs=2, type=float, required=True)
    s.add_argument('--amplitude-range', nargs=2, type=float, default=[0.002, 0.2])
    _common(s)
    h = sub.add_parser('headline', help='the scale-invariance target for one law and tuning')
    h.add_argument('--law', default=HEADLINE_LAW, choices=sorted(LAWS),
                   help=f'adaptive law (default: the recommended {HEADLINE_LAW})')
    h.add_argument('--gamma', type=float, default=None,
                   help="adaptation gain (default: the law's own)")
    h.add_argument('--epsilon', type=float, default=None, help="dead zone (default: the law's "
                   'own)')
    h.add_argument('--long', type=float, default=1000.0, help='aft-c.g. run length (s)')
    h.add_argument('--seeds', type=int, default=HEADLINE_SEEDS,
                   help='noise seeds per noisy case and seed set (the worst is reported)')
    h.add_argument('--held-out-seed', type=int, default=HELD_OUT_SEED,
                   help='first held-out noise seed (the tuning seeds are --seed on)')
    h.add_argument('--no-held-out-cases', action='store_true',
                   help='only the target cases (aft, forward, drift, step)')
    _common(h)
    d = sub.add_parser('margin', help='time-delay margin of baseline only and of laws, tunings')
    d.add_argument('--laws', nargs='*', default=[], choices=sorted(LAWS))
    d.add_argument('--gammas', nargs='*', type=float, default=[])
    d.add_argument('--epsilons', nargs='*', type=float, default=[])
    d.add_argument('--amplitude', type=float, default=0.05, help='square-wave amplitude (rad)')
    d.add_argument('--period', type=float, default=20.0, help='square-wave period (s)')
    d.add_argument('--duration', type=float, default=200.0, help='run length (s)')
    d.add_argument('--cg', default='aft', choices=['aft', 'forward'])
    d.add_argument('--noise', type=float, default=0.0, help='noise level (multiple of std)')
    d.add_argument('--servo', action='store_true', help="with ADMIRE's elevator servo (20 rad/s, "
                   '150 deg/s, 30 deg)')
    d.add_argument('--delay-on', type=float, default=0.0,
                   help='time the delay begins (s; 0: from the start): e.g. once the gains have '
                   'converged; the run must go on long enough after it')
    d.add_argument('--max-delay', type=float, default=0.3, help='largest delay tried (s)')
    d.add_argument('--tol', type=float, default=0.001, help='bracket width to stop at (s)')
    d.add_argument('--points', type=int, default=29, help='delays per configuration and round '
                   '(1: bisection; the default samples 0-300 ms every 10 ms, then the first '
                   'failing interval every 1/3 ms)')
    d.add_argument('--set', nargs='*', metavar='NAME=VALUE', help='further MRAC settings')
    d.add_argument('--seed', type=int, default=0, help='noise seed')
    d.add_argument('--bound-rel', type=float, default=MarginTest.bound_rel,
                   help='unbounded when max |alpha| exceeds this times the amplitude')
    d.add_argument('--floor', type=float, default=MarginTest.floor,
                   help='settled when the late peak-to-peak of alpha - r (of u) is below this '
                   'times the amplitude')
    d.add_argument('--decay', type=float, default=MarginTest.decay,
                   help='what oscillates must shrink by this factor from the third to the last '
                   'quarter of each half period')
    d.add_argument('--out', type=Path, required=True)
    d.add_argument('--no-progress', action='store_true', help='no line per round')
    d.add_argument('--no-figure', action='store_true', help='do not draw margin.png')
    m = sub.add_parser('maps', help='re-draw maps and tables from saved results')
    m.add_argument('--out', type=Path, required=True)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``study`` executable; returns the exit code (see the module doc)."""
    args = build_parser().parse_args(argv)
    try:
        _check_args(args)
        return _run(args)
    except (ParameterError, SchedulerUnreachable) as err:
        print(f'study: {err}', file=sys.stderr)
        return 2


def _run(args: argparse.Namespace) -> int:
    if args.cmd == 'margin':
        return _margin(args)
    if args.cmd == 'maps':
        rows = read_results(args.out)
        if not rows:
            print(f'study: no results under {args.out}/parts', file=sys.stderr)
            return 1
        for p in write_maps(rows, args.out / 'maps'):
            print(f'map written to {p}')
        print(summary(rows))
        return 0
    extra = _parse_set(args.set)
    if args.cmd == 'grid':
        cases = grid_cases(args.laws, args.gammas, args.epsilons, args.amplitudes, args.cg,
                           args.noise, args.duration, extra, args.seed, args.period, args.seeds)
    elif args.cmd == 'sample':
        cases = sample_cases(args.n, args.laws, tuple(args.gamma_range),
                             tuple(args.epsilon_range), tuple(args.amplitude_range), args.cg,
                             args.noise, args.duration, extra, args.seed, args.period)
    else:
        cases = headline_cases(args.law, args.gamma, args.epsilon, extra, long_s=args.long,
                               seed=args.seed, seeds=args.seeds, held_out_seed=args.held_out_seed,
                               held_out_cases=not args.no_held_out_cases)
    th = Thresholds(bound_rel=args.bound_rel, drift_tol=args.drift_tol)
    rows = run_study(cases, args.out, jobs=args.jobs, scheduler=args.scheduler,
                     batch_size=args.batch_size, thresholds=th, progress=not args.no_progress,
                     scheduler_timeout_s=args.scheduler_timeout_s)
    write_table(rows, args.out / 'results.parquet')
    print(f'results written to {args.out / "results.parquet"} ({len(rows)} runs)')
    if args.csv:
        write_table(rows, args.out / 'results.csv')
    if not args.no_maps and args.cmd != 'headline':
        for p in write_maps(rows, args.out / 'maps'):
            print(f'map written to {p}')
    print(summary(rows))
    if args.cmd == 'headline':
        table, ok = headline_verdict(rows, held_out_seed=args.held_out_seed)
        (args.out / 'headline.md').write_text(table + '\n')
        print(table)
        print(f'headline target {"met" if ok else "not met"}')
        return 0 if ok else 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
