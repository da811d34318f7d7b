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

"""
Analyse runs: bags and/or in-process simulations -> metrics table (Markdown, JSON) + figures.

Usage::

    analyse BAG [BAG ...] [--sim SCENARIO ...] --out DIR [--label NAME ...] [--no-fig2]

Writes into DIR: ``metrics.md`` and ``metrics.json`` (one column / entry per run, see
``cg_analysis.metrics``), ``figure2.png`` (baseline-only alpha step at forward, middle and aft
c.g., in-process), ``figure3.png`` (the first adaptive run against the first baseline-only run) and
``comparison.png`` (the first two runs side by side). A bag's MRAC fallback intervals (samples the
plant applied without u_ad, /plant/applied ``mrac_ok`` = 0) are listed in the table and shaded in
the figures; samples of another graph (another run id in header.frame_id) are left out and counted.
A bag that was not closed cleanly (recorder killed) is analysed up to its last complete chunk with
a notice.

The nominal response of a run (``metrics.nominal_response``) uses the tuning the run used:
for a bag the parameters in it, live changes included (``metrics.nominal_from_bag``), for
``--sim`` the scenario's; a bag without them gets the defaults and a one-line warning naming them
(``analyse: warning: ...``, also in metrics.md / metrics.json).

Every output file is written atomically (complete or absent). Exit codes: 0 done; 2 bad input (a
bad bag or scenario, ``--out`` not a usable directory); 3 an output could not be written (e.g.
"no space left on DIR"; the files already written are complete, nothing partial is left).
"""
from __future__ import annotations

import argparse
from dataclasses import asdict, dataclass, field
import errno
import json
import os
from pathlib import Path
import sys

from cg_analysis import figures
from cg_analysis.bag_run import read_bag
from cg_analysis.metrics import as_json, compute_metrics, metrics_table, RunMetrics
from cg_analysis.nominal import Nominal, nominal_from_bag, nominal_response, sample_time
from cg_common.cli import OneLineParser
from cg_common.errors import ParameterError
from cg_recording.bag_reader import BagError
from cg_sim.scenario import get_scenario, Scenario
from cg_sim.simulator import SimResult, simulate
import numpy as np

__all__ = ['Analysis', 'Run', 'analyse', 'load_runs', 'main']

FIG2_SCENARIOS = {'c.g. forward (s = 0)': 'fig2_forward', 'c.g. middle (s = 0.5)': 'fig2_middle',
                  'c.g. aft (s = 1)': 'fig2_aft'}


@dataclass
class Run:
    """
    One analysed run: its label, data, where it came from, reader notices and its nominal.

    ``nominal`` None: the default tuning, with a warning (``load_runs`` always sets it).
    """

    name: str
    result: SimResult
    source: str
    notices: list[str] = field(default_factory=list)
    closed_cleanly: bool = True
    mrac_ok: np.ndarray | None = None
    run_id: str = ''
    foreign_samples: dict[str, int] = field(default_factory=dict)
    undecodable_samples: dict[str, int] = field(default_factory=dict)
    nominal: Nominal | None = None
    warnings: list[str] = field(default_factory=list)


@dataclass
class Analysis:
    """What ``analyse`` wrote: files, the figures' titles, and why a figure was not written."""

    metrics: list[RunMetrics]
    files: dict[str, Path]
    notices: list[str]
    titles: dict[str, str] = field(default_factory=dict)
    skipped: dict[str, str] = field(default_factory=dict)


def _sim_scenario(name: str, dt_s: float | None, duration_s: float | None) -> Scenario:
    sc = get_scenario(name)
    if dt_s is not None:
        sc = sc.replace(plant={'dt_s': dt_s})
    if duration_s is not None:
        sc = sc.replace(duration_s=duration_s)
    return sc


def load_runs(bags: list[Path], sims: list[str] = (), labels: list[str] = (), *,
              dt_s: float | None = None, duration_s: float | None = None) -> list[Run]:
    """Read the bags and simulate the scenarios; BagError / ParameterError on bad input."""
    runs = []
    for bag in bags:
        br = read_bag(bag)
        nominal, warnings = nominal_from_bag(br.result, br.parameter_history, str(bag))
        runs.append(Run(br.name or str(bag), br.result, str(bag), list(br.info.notices),
                        br.info.closed_cleanly, br.mrac_ok if br.mrac_in_run else None,
                        br.run_id, dict(br.foreign_samples), dict(br.undecodable_samples),
                        nominal, warnings))
    for name in sims:
        sc = _sim_scenario(name, dt_s, duration_s)
        res = simulate(sc)
        nominal = nominal_response(res.r, sc.plant.dt_s, sc.baseline,
                                   u_limit_rad=sc.plant.u_limit_rad, source='the scenario')
        runs.append(Run(f'sim:{name}', res, f'in-process simulation of {name}',
                        nominal=nominal))
    for run, label in zip(runs, labels):
        run.name = label
    return runs


def _source_line(run: Run) -> str:
    extra = []
    if not run.closed_cleanly:
        extra.append('not closed cleanly')
    if run.run_id:
        extra.append(f'run id {run.run_id}')
    if run.foreign_samples:
        extra.append(f'{sum(run.foreign_samples.values())} samples of other graphs left out: '
                     + ', '.join(f'{t} {n}' for t, n in run.foreign_samples.items()))
    if run.undecodable_samples:
        extra.append(f'{sum(run.undecodable_samples.values())} undecodable samples left out: '
                     + ', '.join(f'{t} {n}' for t, n in run.undecodable_samples.items()))
    return f'- {run.name}: {run.source}' + (f' ({"; ".join(extra)})' if extra else '')


def _nominal_json(nominal: Nominal, dt_s: float) -> dict:
    return {'baseline': asdict(nominal.baseline), 'u_limit_rad': nominal.u_limit_rad,
            'source': nominal.source,
            'switches': [{'sample': k, 't_s': k * dt_s, 'baseline': asdict(b)}
                         for k, b in nominal.switches]}


def analyse(runs: list[Run], out: Path, *, fig2: bool = True) -> Analysis:
    """
    Metrics table and figures of ``runs`` into the directory ``out`` (created if missing).

    Raises
    ------
    OSError
        An output could not be written (each file is written atomically: complete or absent).

    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    for r in runs:
        if r.nominal is None:
            r.nominal = nominal_response(r.result.r, sample_time(r.result),
                                         source='defaults: no tuning given')
            r.warnings.append(f'{r.name}: no tuning given: nominal response from the DEFAULT '
                              f'baseline values {r.nominal.describe(sample_time(r.result))}')
    nominals = {id(r): r.nominal.alpha for r in runs}
    metrics = [compute_metrics(r.result, r.name, nominal=nominals[id(r)], mrac_ok=r.mrac_ok)
               for r in runs]
    notices = [n for r in runs for n in r.notices]
    warnings = [w for r in runs for w in r.warnings]
    files: dict[str, Path] = {}
    text = metrics_table(metrics)
    sources = '\n'.join(_source_line(r) for r in runs)
    tunings = '\n'.join(f'- {r.name}: {r.nominal.describe(m.dt_s)}' for r, m in zip(runs, metrics))
    md = (f'# Metrics\n\nRuns:\n\n{sources}\n\nNominal response (forward c.g., baseline only, '
          f"no noise, the run's r), baseline tuning:\n\n{tunings}\n\n{text}")
    if warnings:
        md += '\nWarnings:\n\n' + '\n'.join(f'- {w}' for w in warnings) + '\n'
    if notices:
        md += '\nNotices:\n\n' + '\n'.join(f'- {n}' for n in notices) + '\n'
    files['metrics.md'] = figures.write_atomic(out / 'metrics.md', md)
    summary = as_json(metrics, {
        'sources': {r.name: r.source for r in runs}, 'notices': notices, 'warnings': warnings,
        'nominal': {r.name: _nominal_json(r.nominal, m.dt_s) for r, m in zip(runs, metrics)},
        'run_ids': {r.name: r.run_id for r in runs if r.run_id},
        'foreign_samples': {r.name: r.foreign_samples for r in runs if r.foreign_samples},
        'undecodable_samples': {r.name: r.undecodable_samples for r in runs
                                if r.undecodable_samples}})
    by_id = {id(r): m for r, m in zip(runs, metrics)}
    adaptive = next((r for r, m in zip(runs, metrics) if m.mrac_active), None)
    baseline = next((r for r, m in zip(runs, metrics) if not m.mrac_active), None)
    titles, skipped = _figure_plan(runs, metrics, adaptive, baseline, fig2)
    summary['figures'] = {'titles': titles, 'not_written': skipped}
    files['metrics.json'] = figures.write_atomic(out / 'metrics.json',
                                                 json.dumps(summary, indent=2) + '\n')
    if fig2:
        fig2_runs = {label: simulate(get_scenario(name)) for label, name in FIG2_SCENARIOS.items()}
        files['figure2.png'] = figures.figure2(fig2_runs, out / 'figure2.png')
    if 'figure3.png' in titles:
        files['figure3.png'] = figures.figure3(adaptive.result, baseline.result,
                                               out / 'figure3.png',
                                               nominal=nominals[id(adaptive)],
                                               labels=(adaptive.name, baseline.name),
                                               fallbacks=by_id[id(adaptive)].mrac_fallbacks,
                                               disengaged=by_id[id(adaptive)].mrac_disengaged)
    if 'comparison.png' in titles:
        files['comparison.png'] = figures.comparison(
            runs[0].result, runs[1].result, out / 'comparison.png',
            labels=(runs[0].name, runs[1].name),
            fallbacks=(metrics[0].mrac_fallbacks, metrics[1].mrac_fallbacks),
            disengaged=(metrics[0].mrac_disengaged, metrics[1].mrac_disengaged))
    return Analysis(metrics, files, notices + warnings, titles, skipped)


def _figure_plan(runs: list[Run], metrics: list[RunMetrics], adaptive: Run | None,
                 baseline: Run | None, fig2: bool) -> tuple[dict[str, str], dict[str, str]]:
    """Return (file -> title of each figure to write, file -> why it is not written)."""
    titles: dict[str, str] = {}
    skipped: dict[str, str] = {}
    if fig2:
        titles['figure2.png'] = ('Figure 2: alpha step response, baseline only, c.g. positions '
                                 '(in-process simulations, not the bags)')
    else:
        skipped['figure2.png'] = '--no-fig2'
    n_adaptive = sum(m.mrac_active for m in metrics)
    if adaptive is not None and baseline is not None:
        titles['figure3.png'] = figures.figure3_title(adaptive.result)
    else:
        skipped['figure3.png'] = (
            'needs a run with the MRAC active and one of baseline only; given '
            f'{n_adaptive} with and {len(runs) - n_adaptive} without (add e.g. a --no-mrac '
            'bag or --sim fig2_aft)')
    if len(runs) >= 2:
        a, b = figures.comparison_titles(runs[0].result, runs[1].result,
                                         (runs[0].name, runs[1].name))
        titles['comparison.png'] = f'{a} | {b}'
    else:
        skipped['comparison.png'] = f'needs two runs; given {len(runs)}'
    return titles, skipped


def _out_problem(out: Path) -> str | None:
    """Why ``out`` cannot be the output directory (None if it is one or can be made)."""
    if out.exists() and not out.is_dir():
        return f'--out {out}: exists and is not a directory; give a directory'
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        return f'--out {out}: cannot create the directory ({err.strerror or err})'
    if not os.access(out, os.W_OK | os.X_OK):
        return f'--out {out}: the directory is not writable'
    return None


def _parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog='analyse', description=__doc__.split('\n\n')[0])
    p.add_argument('bags', nargs='*', type=Path, metavar='BAG',
                   help='bag directory or .mcap file')
    p.add_argument('--sim', action='append', default=[], metavar='SCENARIO',
                   help='also simulate this named scenario in-process (repeatable)')
    p.add_argument('--dt-s', type=float, help='sample time of the --sim runs (s)')
    p.add_argument('--duration-s', type=float, help='length of the --sim runs (s)')
    p.add_argument('--label', action='append', default=[], help='run names, in order')
    p.add_argument('--out', type=Path, required=True, help='output directory')
    p.add_argument('--no-fig2', action='store_true', help='skip Figure 2 (3 short simulations)')
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point ``analyse``; exit code 2 on bad input, 3 when an output cannot be written."""
    args = _parser().parse_args(argv)
    if not args.bags and not args.sim:
        print('analyse: error: give at least one BAG or --sim SCENARIO', file=sys.stderr)
        return 2
    created = not args.out.exists()
    problem = _out_problem(args.out)
    if problem:
        print(f'analyse: error: {problem}', file=sys.stderr)
        return 2
    try:
        runs = load_runs(args.bags, args.sim, args.label, dt_s=args.dt_s,
                         duration_s=args.duration_s)
    except (BagError, ParameterError) as err:
        print(f'analyse: error: {err}', file=sys.stderr)
        if created:
            try:
                args.out.rmdir()  # nothing was written: do not leave an empty output directory
            except OSError:
                pass
        return 2
    for run in runs:
        for warning in run.warnings:
            print(f'analyse: warning: {warning}', file=sys.stderr)
        for notice in run.notices:
            print(f'analyse: notice: {notice}', file=sys.stderr)
    try:
        result = analyse(runs, args.out, fig2=not args.no_fig2)
    except OSError as err:
        if err.errno in (errno.ENOSPC, errno.EDQUOT):
            print(f'analyse: error: no space left on {args.out}', file=sys.stderr)
        else:
            print(f'analyse: error: cannot write into {args.out}: {err.strerror or err}',
                  file=sys.stderr)
        return 3
    print(metrics_table(result.metrics, steps=False))
    for name, path in result.files.items():
        title = result.titles.get(name)
        print(f'wrote {path}' + (f' ({title})' if title else ''))
    for name, why in result.skipped.items():
        print(f'not written: {name}: {why}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
