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

"""The study tool: cases, classification, CLI outputs read back, resume, local and Dask runs."""
import csv
import math
import signal
import subprocess
import sys
import time

from cg_analysis.metrics import rms_difference_last_period
from cg_analysis.study import (headline_cases, headline_verdict, HELD_OUT_CASES,
                               main as study_main)
from cg_analysis.study_cases import Case, grid_cases, sample_cases
from cg_analysis.study_kernel import BatchResult
from cg_analysis.study_metrics import case_metrics, STATUSES, Thresholds
from cg_analysis.study_runner import read_results, run_study
from cg_common.errors import ParameterError
from cg_sim.simulator import simulate
import numpy as np
import pyarrow.parquet as pq
import pytest

GRID = ['grid', '--laws', 'paper', 'normalised', '--gammas', '2', '300', '--epsilons', '0.02',
        '--amplitudes', '0.01', '0.1', '--duration', '8', '--period', '4', '--no-progress']


def _synthetic(sq_ad, sq_bl, K_end, K_q3=None, n_proj_last=0.0, frozen=False, max_alpha=0.1):
    """Return a 2-scenario BatchResult (0: adaptive, 1: baseline) with 8 half-period windows."""
    W, win = len(sq_ad), 10
    K = np.zeros((2, W, 2))
    K[0, :] = K_q3 if K_q3 is not None else K_end
    K[0, -1] = K_end
    sq = np.array([sq_ad, sq_bl], dtype=float)
    n_proj = np.zeros((2, W))
    n_proj[0, -1] = n_proj_last
    return BatchResult(window_steps=win, dt_s=1.0, n_steps=W * win, sq_nominal=sq,
                       sq_baseline=sq.copy(), sq_e=sq.copy(), n_adapt=np.zeros((2, W)),
                       n_proj=n_proj, K_z=K, K_r=np.zeros((2, W)), K_i=np.zeros((2, W)),
                       max_alpha=np.array([max_alpha, 0.1]), max_u=np.array([0.1, 0.1]),
                       t_frozen_s=np.array([5.0 if frozen else np.nan, np.nan]),
                       quarter_max=np.zeros((2, W, 4)), quarter_min=np.zeros((2, W, 4)),
                       u_quarter_max=np.zeros((2, W, 4)), u_quarter_min=np.zeros((2, W, 4)))


CASE = Case('paper', 100.0, 0.02, 0.05, 'aft', 0.0, 80.0, period_s=20.0)


@pytest.mark.parametrize('kwargs, status', [
    ({}, 'converged'),
    ({'frozen': True}, 'unstable'),
    ({'max_alpha': 0.6}, 'unstable'),                      # > 10 x amplitude 0.05
    ({'K_end': [0.99, 0.0]}, 'pinned'),                    # on the bound kz_max = 1
    ({'n_proj_last': 5.0}, 'pinned'),                      # projection in 50 % of the window
    ({'K_end': [0.5, 0.0], 'K_q3': [0.4, 0.0]}, 'drifting'),
    ({'sq_ad': [1, 1, 1, 1, 2, 2, 4, 4]}, 'drifting'),     # error growing
])
def test_classification(kwargs, status):
    args = {'sq_ad': [1.0] * 8, 'sq_bl': [100.0] * 8, 'K_end': [0.3, 0.0]}
    args.update(kwargs)
    row = case_metrics(_synthetic(**args), 0, 1, CASE, Thresholds())
    assert row['status'] == status
    if status == 'converged':
        assert row['reduction_end'] == pytest.approx(10.0) and row['reduction_200'] == \
            pytest.approx(10.0)
        assert row['recovery_s'] == 0.0


def test_recovery_time_after_store_release():
    case = Case('paper', 100.0, 0.02, 0.05, 'step', 0.0, 160.0)
    sq_ad = [0.0] * 10 + [100.0, 50.0, 10.0, 1.0, 1.0, 1.0]  # windows of 10 s; step at 100 s
    row = case_metrics(_synthetic(sq_ad, [0.0] * 10 + [100.0] * 6, [0.3, 0.0]), 0, 1, case)
    assert row['t_settled_s'] == 130.0 and row['recovery_s'] == 30.0  # 13th window ends at 130


def test_cases_validate_and_map_gamma_epsilon_to_the_law():
    assert Case('paper', 7.0, 0.03).mrac_settings().gamma_r == 7.0
    s = Case('normalised', 2.0, 0.2, extra={'m0': 0.01}).mrac_settings()
    assert (s.gamma_n, s.epsilon_n, s.m0) == (2.0, 0.2, 0.01)
    with pytest.raises(ParameterError, match='unknown law'):
        Case('mit')
    with pytest.raises(ParameterError, match="unknown c.g. motion 'middle'"):
        Case(cg='middle')
    with pytest.raises(ParameterError, match='bad MRAC setting'):
        Case(extra={'no_such': 1})
    with pytest.raises(ParameterError, match='sigma must be >= 0.0'):
        Case(extra={'sigma': -1.0})
    assert len(grid_cases(['paper'], [1, 2], [0.1], [0.01, 0.1, 0.2], ['aft', 'step'])) == 12
    a, b = sample_cases(5, ['paper'], (1, 10), (0.01, 0.1), (0.002, 0.2), seed=4), \
        sample_cases(5, ['paper'], (1, 10), (0.01, 0.1), (0.002, 0.2), seed=4)
    assert [c.case_id for c in a] == [c.case_id for c in b]
    assert all(1 <= c.gamma <= 10 and 0.002 <= c.amplitude_rad <= 0.2 for c in a)


def test_cli_grid_writes_tables_and_maps_that_read_back(tmp_path, capsys):
    out = tmp_path / 'grid'
    assert study_main(GRID + ['--out', str(out), '--jobs', '2', '--csv']) == 0
    table = pq.read_table(out / 'results.parquet').to_pylist()
    assert len(table) == 8 and {r['status'] for r in table} <= set(STATUSES)
    with open(out / 'results.csv', newline='') as fh:
        rows = list(csv.DictReader(fh))
    assert [r['case_id'] for r in rows] == [r['case_id'] for r in table]
    assert float(rows[3]['reduction_end']) == pytest.approx(table[3]['reduction_end'])
    import matplotlib.image as mpimg
    maps = sorted((out / 'maps').glob('*.png'))
    assert len(maps) == 2  # (gamma, amplitude) per law; a single epsilon gives no eps map
    for p in maps:
        assert mpimg.imread(p).ndim == 3
    # an independent check of one row with the one-at-a-time simulator and the paper metric
    row = next(r for r in table if r['law'] == 'paper' and r['gamma'] == 300.0
               and r['amplitude_rad'] == 0.1)
    case = Case('paper', 300.0, 0.02, 0.1, 'aft', 0.0, 8.0, period_s=4.0)
    ad, bl, nom = simulate(case.scenario()), simulate(case.baseline()), simulate(case.nominal())
    rms_ad = rms_difference_last_period(ad.t, ad.alpha, nom.alpha, 4.0)
    rms_bl = rms_difference_last_period(bl.t, bl.alpha, nom.alpha, 4.0)
    assert row['rms_end'] == pytest.approx(rms_ad, rel=1e-9)
    assert row['reduction_end'] == pytest.approx(rms_bl / rms_ad, rel=1e-9)
    assert row['K_z_alpha'] == pytest.approx(ad.K_z[-1, 0], abs=0.02)
    # rerun: everything is found, nothing recomputed
    parts = sorted((out / 'parts').glob('*.parquet'))
    mtimes = [p.stat().st_mtime_ns for p in parts]
    capsys.readouterr()
    assert study_main(GRID + ['--out', str(out), '--jobs', '2', '--no-maps']) == 0
    assert '8 of 8 cases already in' in capsys.readouterr().out
    assert [p.stat().st_mtime_ns for p in parts] == mtimes


def test_interrupted_study_resumes_from_saved_parts(tmp_path):
    out = tmp_path / 'resume'
    cmd = [sys.executable, '-m', 'cg_analysis.study', 'grid', '--laws', 'paper', 'alpha_only',
           'integral', '--gammas', '10', '100', '--epsilons', '0.01', '0.02', '--amplitudes',
           '0.01', '0.02', '0.05', '0.1', '--duration', '4', '--period', '2', '--jobs', '1',
           '--no-progress',
           '--no-maps', '--out', str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    deadline = time.monotonic() + 120
    while not list((out / 'parts').glob('*.parquet')) and time.monotonic() < deadline:
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)  # Ctrl-C after the first batch is saved
    proc.wait(timeout=60)
    saved = len(read_results(out))
    assert 16 <= saved < 48, proc.stdout.read()
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert f'{saved} of 48 cases already in' in done.stdout
    assert len(pq.read_table(out / 'results.parquet')) == 48


def test_dask_local_cluster_gives_the_local_results(tmp_path):
    from distributed import LocalCluster
    cases = grid_cases(['normalised'], [2.0], [0.2], [0.005, 0.05], duration_s=4.0,
                       period_s=2.0)
    local = run_study(cases, tmp_path / 'local', jobs=1, progress=False, log=lambda s: None)
    with LocalCluster(n_workers=1, processes=False, protocol='tcp://', host='127.0.0.1',
                      dashboard_address=None) as cluster:
        assert cluster.scheduler_address.startswith('tcp://127.0.0.1:')
        remote = run_study(cases, tmp_path / 'dask', scheduler=cluster.scheduler_address,
                           progress=False, log=lambda s: None)
    assert [r['case_id'] for r in remote] == [r['case_id'] for r in local]
    for a, b in zip(local, remote):
        assert a['rms_end'] == b['rms_end'] and a['status'] == b['status']


def _row(**kw):
    row = {'cg': 'aft', 'noise': 0.0, 'amplitude_rad': 0.002, 'status': 'converged',
           'reduction_200': 30.0, 'reduction_end': 30.0, 'rms_vs_baseline_pct': 50.0,
           'recovery_s': 0.0, 'seed': 0, 'profile': 'square', 'period_s': 20.0}
    row.update(kw)
    return row


def test_headline_verdict_requires_every_held_out_line():
    good = _row()
    fwd = _row(cg='forward', rms_vs_baseline_pct=0.0001)
    noisy = _row(noise=1.0, seed=1000, reduction_200=11.0, reduction_end=11.0)
    table, ok = headline_verdict([good, fwd, noisy])
    assert ok and 'Held-out seeds' in table and 'Tuning set' in table
    # the targets: 27 x without noise, 10 x with it; forward 0.000 % without noise, 1 % with it
    assert not headline_verdict([_row(reduction_200=26.0), fwd, noisy])[1]
    assert not headline_verdict([good, fwd, dict(noisy, reduction_end=9.0)])[1]
    assert not headline_verdict([good, _row(cg='forward', rms_vs_baseline_pct=0.001)])[1]
    assert headline_verdict([good, _row(cg='forward', noise=1.0, seed=1000,
                                        rms_vs_baseline_pct=0.9)])[1]
    assert not headline_verdict([dict(good, status='drifting'), fwd])[1]
    assert not headline_verdict([_row(cg='step', recovery_s=math.inf), fwd])[1]
    # a tuning seed (below the held-out range) that fails does not decide the verdict
    table, ok = headline_verdict([good, fwd, noisy, dict(noisy, seed=3, reduction_200=2.0)])
    assert ok and '| NO |' in table
    # nor does a held-out case: it is reported beside the target lines
    table, ok = headline_verdict([good, fwd, _row(cg='mid', noise=1.0, seed=1000,
                                                  reduction_200=2.0, reduction_end=2.0)])
    assert ok and 'mid c.g. 0.5' in table


def test_headline_cases_keep_the_held_out_seeds_apart():
    cases = headline_cases(amplitudes=(0.05,), long_s=100.0, seeds=3)
    noisy = [c for c in cases if c.noise > 0]
    assert {c.seed for c in noisy if c.cg in ('aft', 'forward', 'drift', 'step')} == {
        0, 1, 2, 1000, 1001, 1002}
    held_cases = {(c.cg, c.profile, c.period_s) for c in cases} - {
        (cg, 'square', 20.0) for cg in ('aft', 'forward', 'drift', 'step')}
    assert len(held_cases) == len(HELD_OUT_CASES)
    assert all(c.seed >= 1000 for c in noisy if (c.cg, c.profile, c.period_s) in held_cases)
    with pytest.raises(ParameterError, match='overlap'):
        headline_cases(seeds=3, held_out_seed=2)
