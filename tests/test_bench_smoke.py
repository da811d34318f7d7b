"""
Smoke tests of the bench suite: each script runs at a tiny size and prints its table.

No timing assertions: speed is what ``bench/run_all.py`` reports, on demand. These only check
that the scripts run end to end against the real code (real rclpy processes over DDS for the
graph ones) and that what they print is well formed.
"""
from __future__ import annotations

import json
import math
import os
from pathlib import Path
import subprocess
import sys

import pytest

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT / 'bench'
sys.path.insert(0, str(BENCH))

import benchlib  # noqa: E402, I100 (bench/ is put on sys.path just above)


def _run(*args: str, timeout: float = 240.0) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join([str(BENCH), env.get('PYTHONPATH', '')])
    return subprocess.run([sys.executable, *args], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=timeout)


def test_table_has_ratio_and_verdict(capsys):
    """A row's ratio is value / reference; the table prints it with the verdict."""
    rows = [benchlib.Row('a (steps/s)', 300.0, 'ref', 1200.0, '>= 3,000', False),
            benchlib.Row('b (s)', 2.0)]
    assert rows[0].ratio == pytest.approx(0.25)
    assert math.isnan(rows[1].ratio)
    text = benchlib.print_table(rows)
    lines = text.splitlines()
    assert lines[0].startswith('| figure') and 'ratio' in lines[0]
    assert len(lines) == 4 and '| 0.25 ' in lines[2] and 'FAIL' in lines[2]
    assert capsys.readouterr().out.strip() == text


def test_percentile_matches_numpy():
    """The bench's percentile agrees with numpy's linear interpolation."""
    import numpy as np
    xs = [5.0, 1.0, 3.0, 2.0, 4.0, 10.0]
    for q in (0, 50, 99, 100):
        assert benchlib.percentile(xs, q) == pytest.approx(np.percentile(xs, q))


def test_simulator_reference_runs():
    """The in-process simulator reference prints its JSON figure."""
    proc = _run('bench/ref_simulator.py', '--duration-s', '0.3')
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out['steps'] == 300 and out['rate'] > 0


def test_study_rows_parse_the_kernel_script_output():
    """The study row reads the figures bench_study_kernel.py prints."""
    from study_rows import parse
    text = ('batched kernel :    1.500 M scenario-steps/s wall,    2.500 M per CPU second  (B=8)\n'
            'one at a time  :    0.010 M scenario-steps/s wall,    0.020 M per CPU second  (x)\n')
    assert parse(text) == {'batched': (1.5e6, 2.5e6), 'single': (1.0e4, 2.0e4)}


@pytest.mark.graph
def test_pingpong_reference_round_trips():
    """Three real processes over DDS complete the asked number of lock-step round trips."""
    proc = _run('bench/ref_pingpong.py', '--steps', '200', '--executor', 'events_once')
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out['steps'] == 200 and out['p50_us'] > 0 and math.isfinite(out['ctrl_exit_s'])


@pytest.mark.graph
@pytest.mark.slow
def test_lockstep_bench_prints_its_table():
    """The real node graph with the recorder: the table row says nothing was lost."""
    proc = _run('bench/bench_lockstep.py', '--duration-s', '0.5', '--no-plain', timeout=400)
    assert proc.returncode == 0, proc.stderr
    row = next(ln for ln in proc.stdout.splitlines() if ln.startswith('| lock-step graph'))
    assert 'exit 0' in row and '500/500 steps' in row and 'lost 0' in row
