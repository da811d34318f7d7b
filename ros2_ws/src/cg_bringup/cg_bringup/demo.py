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
The main job: fly the aft-c.g. scenario through the node graph with and without adaptation.

``./run.sh demo`` (``python -m cg_bringup.demo``) starts the graph through the pip-path
supervisor three times (fig3_aft: c.g. aft, square-wave command +/-0.05 rad, period 20 s,
200 s): with the paper's MRAC, with the recommended law (``cg_mrac.laws.RECOMMENDED_LAW``, its
own tuning) and with the baseline alone. It records the runs as rosbag2 MCAP bags, analyses
them (metrics table, the paper's Figures 2 and 3, the paper law and the recommended law side by
side) and checks that the bags hold exactly what the in-process simulator computes for the same
scenarios. All of it lands in ``runs/<timestamp>/``; the paths are printed at the end.

The default sample time is 10 ms (a usual flight-control rate): the lock-step graph runs a few
hundred steps per second on a small machine, so 200 s at 1 ms would take about 10 minutes per
run; ``--dt-s 0.001`` runs the paper's 1 ms. The paper's finding holds at both (in-process:
error reduction 7.3x at 1 ms, 7.6x at 10 ms). ``--json PATH`` also writes the metrics there;
the in-process paper table stays available as ``paper_repro``.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path
import sys
import time

from cg_analysis.analyse import analyse, load_runs
from cg_analysis.metrics import as_json, metrics_table, RunMetrics
from cg_bringup.supervisor import run_graph
from cg_mrac.laws import RECOMMENDED_LAW
from cg_sim.scenario import get_scenario, Scenario
from cg_sim.simulator import simulate
import numpy as np

__all__ = ['DEFAULT_DT_S', 'compare_with_simulation', 'error_reduction', 'main', 'run_demo',
           'simulated_error_reduction']

DEFAULT_DT_S = 0.01
SCENARIO = 'fig3_aft'


def _scenario(dt_s: float, duration_s: float | None) -> Scenario:
    sc = get_scenario(SCENARIO).replace(plant={'dt_s': dt_s})
    return sc.replace(duration_s=duration_s) if duration_s is not None else sc


def compare_with_simulation(bag_result, scenario: Scenario) -> float:
    """Return max |bag - in-process simulation| over every time history (0 when identical)."""
    sim = simulate(scenario)
    worst = 0.0
    for name, values in sim.as_arrays().items():
        got = np.asarray(getattr(bag_result, name), dtype=float)
        want = np.asarray(values, dtype=float)
        if got.shape != want.shape:
            return float('inf')
        worst = max(worst, float(np.max(np.abs(got - want))) if want.size else 0.0)
    return worst


def error_reduction(adaptive: RunMetrics, baseline: RunMetrics) -> float:
    """Return the demo's figure: RMS(alpha - nominal) over the last period, baseline / adaptive."""
    ad = adaptive.rms_alpha_minus_nominal_last_period
    return baseline.rms_alpha_minus_nominal_last_period / ad if ad > 0 else float('inf')


def simulated_error_reduction(dt_s: float = DEFAULT_DT_S, duration_s: float | None = None,
                              out: Path | None = None) -> float:
    """
    Return ``error_reduction`` of the demo's two runs flown in-process (``simulate``).

    The graph's bags hold exactly these runs (``compare_with_simulation`` is 0 in every demo),
    so this is the figure ``./run.sh demo`` reports, without the graph.
    """
    import tempfile

    from cg_analysis.analyse import Run
    from cg_analysis.nominal import nominal_response

    base = _scenario(dt_s, duration_s)
    runs = []
    for name, sc in (('adaptive', base), ('baseline', base.replace(mrac_enabled=False))):
        res = simulate(sc)
        runs.append(Run(name, res, 'in-process', nominal=nominal_response(
            res.r, sc.plant.dt_s, sc.baseline, u_limit_rad=sc.plant.u_limit_rad,
            source='the scenario')))
    with tempfile.TemporaryDirectory() as tmp:
        ad, bl = analyse(runs, Path(out or tmp), fig2=False).metrics
    return error_reduction(ad, bl)


def run_demo(out_root: Path, *, dt_s: float = DEFAULT_DT_S, duration_s: float | None = None,
             timeout_s: float | None = None) -> tuple[Path, list[RunMetrics], dict]:
    """Fly, record, analyse; return (run folder, metrics, summary)."""
    run_dir = Path(out_root) / time.strftime('%Y%m%d-%H%M%S')
    while run_dir.exists():
        run_dir = run_dir.with_name(run_dir.name + '-1')
    run_dir.mkdir(parents=True)
    base = _scenario(dt_s, duration_s)
    cases = {'adaptive': base, 'recommended': base.replace(law=RECOMMENDED_LAW),
             'baseline': base.replace(mrac_enabled=False)}
    bags, wall = {}, {}
    for name, sc in cases.items():
        bags[name] = run_dir / 'bags' / name
        print(f'demo: flying {sc.name} ({name}, {sc.n_steps} steps of {sc.plant.dt_s} s) '
              f'through the node graph, recording {bags[name]}', flush=True)
        t0 = time.monotonic()
        code = run_graph(sc, record=bags[name], log_dir=run_dir / 'logs' / name,
                         timeout_s=timeout_s)
        wall[name] = time.monotonic() - t0
        if code != 0:
            raise RuntimeError(f'the {name} run ended with exit code {code}; logs in '
                               f'{run_dir / "logs" / name}')
        print(f'demo: {name} run done in {wall[name]:.1f} s wall', flush=True)
    runs = load_runs([bags['adaptive'], bags['recommended'], bags['baseline']],
                     labels=['paper law (graph)', f'{RECOMMENDED_LAW} (graph)',
                             'baseline only (graph)'])
    analysis = analyse(runs, run_dir)
    deviation = {name: compare_with_simulation(run.result, cases[name])
                 for name, run in zip(cases, runs)}
    for name, run in zip(cases, runs):
        if len(run.result.t) != cases[name].n_steps:  # say why the comparison fails
            analysis.notices.append(
                f'the {name} bag holds {len(run.result.t)} of {cases[name].n_steps} samples: '
                f'the recording is incomplete (see {run_dir / "logs" / name})')
    ad, rec, bl = analysis.metrics
    summary = {'scenario': base.name, 'dt_s': base.plant.dt_s, 'duration_s': base.duration_s,
               'wall_s': wall, 'bags': {k: str(v) for k, v in bags.items()},
               'max_abs_bag_minus_simulation': deviation,
               'error_reduction_last_period': error_reduction(ad, bl), 'paper_requirement': '>= 5',
               'recommended_law': RECOMMENDED_LAW,
               'recommended_error_reduction_last_period': error_reduction(rec, bl),
               'notices': analysis.notices}
    (run_dir / 'summary.json').write_text(json.dumps(summary, indent=2) + '\n')
    return run_dir, analysis.metrics, summary


def main(argv: list[str] | None = None) -> int:
    """Entry point ``demo``; exit code 0 when both runs completed and match the simulator."""
    p = argparse.ArgumentParser(prog='demo', description=__doc__.strip().split('\n\n')[0])
    p.add_argument('--dt-s', type=float, default=DEFAULT_DT_S,
                   help=f'sample time (s), default {DEFAULT_DT_S}')
    p.add_argument('--duration-s', type=float, help='run length (s), default 200')
    p.add_argument('--out', type=Path, default=Path('runs'), help='parent of the run folder')
    p.add_argument('--json', type=Path, metavar='PATH', help='also write the metrics as JSON')
    p.add_argument('--timeout-s', type=float, help='wall-time limit per run (s)')
    args = p.parse_args(argv)
    t0 = time.monotonic()
    try:
        run_dir, metrics, summary = run_demo(args.out, dt_s=args.dt_s,
                                             duration_s=args.duration_s,
                                             timeout_s=args.timeout_s)
    except (RuntimeError, ValueError, FileNotFoundError) as err:
        print(f'demo: error: {err}', file=sys.stderr)
        return 1
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(as_json(metrics, {'summary': summary}), indent=2) + '\n')
        print(f'metrics written to {args.json}')
    print(metrics_table(metrics, steps=False))
    for notice in summary['notices']:
        print(f'notice: {notice}')
    dev = summary['max_abs_bag_minus_simulation']
    ratio = summary['error_reduction_last_period']
    print(f'error reduction RMS(alpha - nominal), last period: paper law {ratio:.2f}x (paper: '
          f">= 5), {summary['recommended_law']} "
          f"{summary['recommended_error_reduction_last_period']:.2f}x")
    print('bags vs in-process simulation, max abs difference: '
          + ', '.join(f'{k} {v:.1e}' for k, v in dev.items()))
    print(f'demo: total {time.monotonic() - t0:.0f} s; results in {run_dir}/ (metrics.md, '
          'metrics.json, figure2.png, figure3.png (paper law), comparison.png (paper law and '
          f'{RECOMMENDED_LAW}), bags/, logs/)')
    ok = all(v <= 1e-9 for v in dev.values())
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
