"""
``analyse`` on faulty runs and outputs: MRAC fallbacks, another graph's samples, full disks.

Bags are real MCAP files written by BagWriter (tests/synthetic_bags.py) from an in-process
simulation and read back by the real reader; the CLI checks run the real ``analyse`` executable.
Exit codes (cg_analysis.analyse): 2 bad input (bag, --out not a directory), 3 an output cannot be
written (one line, e.g. "no space left on DIR"; no partial file is left).
"""
from __future__ import annotations

import json
import os
from pathlib import Path
import subprocess

from cg_analysis.bag_run import read_bag
from cg_analysis.metrics import compute_metrics
from cg_common.interfaces import EARLIER_FIELDS, FIELDS
from cg_sim.simulator import simulate
from cg_testing.recording import graph_scenario, ros_executable
from cg_testing.tmpfs import tmpfs
import matplotlib.image
import numpy as np
import pytest
from synthetic_bags import write_run_bag

DT_NS = 10_000_000
#: Two MRAC fallbacks: samples 200-299 (2.00-2.99 s) and 450-459 (4.50-4.59 s).
FALLBACK = [(200, 299), (450, 459)]
#: tab:orange at alpha 0.18 on white: the shade of a fallback interval in the figures.
SHADE = np.array([1.0, 1 - 0.18 * (1 - 0x7f / 255), 1 - 0.18 * (1 - 0x0e / 255)])


@pytest.fixture(scope='module')
def sim():
    return simulate(graph_scenario())


@pytest.fixture(scope='module')
def fallback_bag(sim, tmp_path_factory):
    return write_run_bag(tmp_path_factory.mktemp('fallback') / 'fallback', sim, DT_NS,
                         fallback=FALLBACK)


@pytest.fixture(scope='module')
def clean_bag(sim, tmp_path_factory):
    return write_run_bag(tmp_path_factory.mktemp('clean') / 'clean', sim, DT_NS)


def run_analyse(*args: str) -> subprocess.CompletedProcess:
    proc = subprocess.run([ros_executable('cg_analysis', 'analyse'), *args], capture_output=True,
                          text=True, timeout=300, env=dict(os.environ))
    assert 'Traceback' not in proc.stderr + proc.stdout, proc.stderr
    return proc


def one_line_error(proc: subprocess.CompletedProcess, code: int) -> str:
    assert proc.returncode == code, (proc.returncode, proc.stdout, proc.stderr)
    lines = [n for n in proc.stderr.strip().splitlines()  # a bag's warnings, notices first
             if not n.startswith(('analyse: notice: ', 'analyse: warning: '))]
    assert len(lines) == 1 and lines[0].startswith('analyse: error: '), proc.stderr
    return lines[0]


def shaded_pixels(png: Path) -> int:
    rgb = matplotlib.image.imread(png)[:, :, :3]
    return int(np.count_nonzero(np.all(np.abs(rgb - SHADE) < 0.012, axis=-1)))


# ---- MRAC fallback intervals ---------------------------------------------------------------
def test_the_reader_gives_the_mrac_ok_flags(fallback_bag):
    run = read_bag(fallback_bag)
    assert run.mrac_in_run
    off = np.flatnonzero(~run.mrac_ok)
    assert list(off) == list(range(200, 300)) + list(range(450, 460))
    assert run.info.missing == {'/mrac/output': 110}


def test_fallback_intervals_count_and_time(fallback_bag):
    run = read_bag(fallback_bag)
    m = compute_metrics(run.result, 'bag', mrac_ok=run.mrac_ok)
    assert m.mrac_fallbacks == [(2.0, 2.99), (4.5, 4.59)]
    assert m.mrac_fallback_count == 2
    assert m.mrac_fallback_time_s == pytest.approx(1.1, abs=1e-12)


def test_analyse_reports_and_shades_the_fallbacks(fallback_bag, clean_bag, tmp_path):
    out = tmp_path / 'analysis'
    proc = run_analyse(str(fallback_bag), str(clean_bag), '--sim', 'fig2_aft', '--dt-s', '0.01',
                       '--duration-s', '6', '--no-fig2', '--out', str(out))
    assert proc.returncode == 0, proc.stderr
    md = (out / 'metrics.md').read_text()
    assert '| MRAC fallbacks (mrac_ok = 0) |  | 2 | 0 | - |' in md
    assert '| time on baseline only (MRAC fallback) | s | 1.10 | 0.00 | - |' in md
    assert ('MRAC fallbacks of fallback (plant on baseline only, mrac_ok = 0):\n\n'
            '| t start (s) | t end (s) | duration (s) |\n|---:|---:|---:|\n'
            '| 2.000 | 2.990 | 1.000 |\n| 4.500 | 4.590 | 0.100 |') in md
    runs = json.loads((out / 'metrics.json').read_text())['runs']
    assert runs[0]['mrac_fallbacks'] == [[2.0, 2.99], [4.5, 4.59]]
    assert runs[0]['mrac_fallback_time_s'] == pytest.approx(1.1)
    assert runs[1]['mrac_fallback_count'] == 0 and runs[2]['mrac_fallback_count'] is None
    # figure3: the fallback bag (first adaptive run) against sim:fig2_aft (baseline only);
    # comparison: fallback bag | clean bag. The shade covers 1.1 s of the 6 s time axis.
    assert shaded_pixels(out / 'figure3.png') > 20_000
    assert shaded_pixels(out / 'comparison.png') > 20_000
    clean = tmp_path / 'clean'
    proc = run_analyse(str(clean_bag), str(clean_bag), '--sim', 'fig2_aft', '--dt-s', '0.01',
                       '--duration-s', '6', '--no-fig2', '--out', str(clean))
    assert proc.returncode == 0, proc.stderr
    assert shaded_pixels(clean / 'figure3.png') < 500  # orange line edges only
    assert shaded_pixels(clean / 'comparison.png') < 500


# ---- samples of another graph -----------------------------------------------------------------
def test_samples_of_another_graph_are_left_out_and_counted(sim, tmp_path):
    bag = write_run_bag(tmp_path / 'mixed', sim, DT_NS, run_id='run-aaaa1111',
                        foreign={'/baseline/output': range(100, 200)},
                        foreign_id='run-bbbb2222')
    run = read_bag(bag)
    assert run.run_id == 'run-aaaa1111'
    assert run.foreign_samples == {'/baseline/output': 100}
    np.testing.assert_array_equal(run.result.y_ref, sim.y_ref)  # own samples only
    np.testing.assert_array_equal(run.result.u_bl, sim.u_bl)
    assert any('left out 100 message(s) of other graphs' in n for n in run.info.notices)
    out = tmp_path / 'analysis'
    assert run_analyse(str(bag), '--no-fig2', '--out', str(out)).returncode == 0
    md = (out / 'metrics.md').read_text()
    assert (f'- mixed: {bag} (run id run-aaaa1111; 100 samples of other graphs left out: '
            '/baseline/output 100)') in md
    summary = json.loads((out / 'metrics.json').read_text())
    assert summary['foreign_samples'] == {'mixed': {'/baseline/output': 100}}


def test_a_bag_without_run_ids_keeps_every_sample(sim, tmp_path):
    bag = write_run_bag(tmp_path / 'old', sim, DT_NS, run_id='',
                        foreign={'/baseline/output': range(100, 200)}, foreign_id='')
    run = read_bag(bag)
    assert run.run_id == '' and run.foreign_samples == {}
    np.testing.assert_array_equal(run.result.y_ref[100:200], sim.y_ref[100:200] + 1.0)


# ---- the dead zone of every law, and bags of the earlier /mrac/output layout ------------------
def test_an_in_process_normalised_run_has_the_dead_zone_the_law_applied():
    scenario = graph_scenario().replace(law='normalised')
    res = simulate(scenario)
    cfg = scenario.mrac
    assert np.all(res.dead_zone > 0.0) and np.ptp(res.dead_zone) > 0.0  # epsilon_n m, m moves
    edge = np.abs(res.e_norm - res.dead_zone) <= 1e-12 * res.dead_zone  # rounding of |e|/m
    assert np.count_nonzero(edge) < 3
    np.testing.assert_array_equal(res.in_deadzone[~edge], (res.e_norm <= res.dead_zone)[~edge])
    assert 0.0 < res.in_deadzone.mean() < 1.0
    # the paper law's epsilon (what /mrac/output used to carry for every law) is not it
    assert not np.array_equal(res.in_deadzone, res.e_norm <= cfg.epsilon)


@pytest.mark.parametrize('layout', [0, 1])
def test_a_bag_of_an_earlier_mrac_layout_reads_the_fields_added_since_as_before(
        sim, tmp_path, layout):
    earlier = EARLIER_FIELDS['/mrac/output'][layout]
    bag = write_run_bag(tmp_path / 'earlier', sim, DT_NS, mrac_fields=earlier)
    run = read_bag(bag)
    np.testing.assert_array_equal(run.result.e_norm, sim.e_norm)
    np.testing.assert_array_equal(run.result.dead_zone, sim.dead_zone)
    assert not run.undecodable_samples.get('/mrac/output')
    added = FIELDS['/mrac/output'][len(earlier):]
    assert added and 'engaged' in added and ('e_dz' in added) == (layout == 0)
    # a bag from before the lifecycle MRAC was always engaged; the other added fields read 0
    assert np.all(run.result.engaged == 1.0)
    if layout == 0:
        assert np.all(run.result.K_u == 0.0)


# ---- output directory problems -----------------------------------------------------------
def test_out_is_an_existing_file(clean_bag, tmp_path):
    target = tmp_path / 'metrics.md'
    target.write_text('keep me\n')
    line = one_line_error(run_analyse(str(clean_bag), '--no-fig2', '--out', str(target)), 2)
    assert f'--out {target}: exists and is not a directory' in line
    assert target.read_text() == 'keep me\n'


@pytest.fixture
def tiny_tmpfs(tmp_path):
    """Mount a 64 KiB tmpfs (skipped where mounting is not allowed)."""
    with tmpfs(tmp_path / 'tiny', '64k', unavailable=pytest.skip) as mnt:
        yield mnt


def leftovers(directory: Path) -> list[str]:
    return sorted(p.name for p in directory.iterdir() if p.name.endswith('.tmp'))


def test_a_full_disk_leaves_no_partial_metrics(clean_bag, tiny_tmpfs):
    (tiny_tmpfs / 'filler').write_bytes(b'\0' * 64 * 1024)  # the whole tmpfs
    proc = run_analyse(str(clean_bag), '--no-fig2', '--out', str(tiny_tmpfs))
    assert one_line_error(proc, 3) == f'analyse: error: no space left on {tiny_tmpfs}'
    assert sorted(p.name for p in tiny_tmpfs.iterdir()) == ['filler']


def test_a_full_disk_keeps_the_complete_tables_and_no_partial_figure(clean_bag, fallback_bag,
                                                                     tiny_tmpfs):
    proc = run_analyse(str(fallback_bag), str(clean_bag), '--no-fig2', '--out', str(tiny_tmpfs))
    assert one_line_error(proc, 3) == f'analyse: error: no space left on {tiny_tmpfs}'
    assert leftovers(tiny_tmpfs) == []
    names = sorted(p.name for p in tiny_tmpfs.iterdir())
    assert names == ['metrics.json', 'metrics.md']  # the PNGs do not fit: none is left
    assert (tiny_tmpfs / 'metrics.md').read_text().rstrip().endswith('samples missing')
    json.loads((tiny_tmpfs / 'metrics.json').read_text())
