"""A bag of the real lock-step graph: complete, equal to the simulator, analysed into figures."""
from __future__ import annotations

import json

from cg_analysis import figures
from cg_analysis.analyse import main as analyse_main
from cg_analysis.bag_run import read_bag
from cg_analysis.metrics import compute_metrics
from cg_common.interfaces import FIELDS
from cg_sim.simulator import simulate
from cg_testing.recording import graph_bag, graph_scenario
from graph_helpers import bag_columns
import matplotlib.axes
from mcap.reader import make_reader
import numpy as np
import pytest

pytestmark = pytest.mark.graph

PNG = b'\x89PNG\r\n\x1a\n'


@pytest.fixture(scope='module')
def graph_run(tmp_path_factory):
    bag, scenario, logs, code = graph_bag(tmp_path_factory.getbasetemp())
    assert code == 0, f'graph run failed; logs in {logs}'
    return bag, scenario


def test_no_message_is_lost_at_the_full_lock_step_rate(graph_run):
    bag, scenario = graph_run
    run = read_bag(bag)
    n = scenario.n_steps
    assert run.info.closed_cleanly and not run.info.notices
    for topic in FIELDS:  # the plant publishes one state per step, every node one output
        assert run.info.counts[topic] >= n, (topic, run.info.counts)
    assert run.info.counts['/plant/applied'] == n
    assert run.info.counts['/clock'] == n
    assert run.info.missing == {}


def test_log_time_is_simulation_time_in_lock_step(graph_run):
    bag, scenario = graph_run
    with open(next(bag.glob('*.mcap')), 'rb') as f:
        for _, channel, m in make_reader(f).iter_messages(topics=list(FIELDS) + ['/clock']):
            # received on the simulation clock: not before the sample's own stamp, and within
            # a second of simulated time of it (wall-clock ns would be ~1.8e18)
            assert 0 <= m.log_time - m.publish_time < 10 ** 9, channel.topic
    assert m.publish_time <= int(scenario.duration_s * 1e9)


def test_bag_equals_the_in_process_simulation(graph_run):
    bag, scenario = graph_run
    got = read_bag(bag).result
    want = simulate(scenario)
    for name, values in want.as_arrays().items():
        np.testing.assert_allclose(getattr(got, name), values, rtol=0, atol=1e-12,
                                   err_msg=name)


def test_metrics_from_the_bag_match_the_simulation(graph_run):
    bag, scenario = graph_run
    a = compute_metrics(read_bag(bag).result, 'bag').as_dict()
    b = compute_metrics(simulate(scenario), 'sim').as_dict()
    a.pop('name'), b.pop('name')
    assert len(a['steps']) == 6  # from rest at t = 0, then an edge every second

    def flat(d, prefix=''):
        for k, v in d.items():
            if isinstance(v, dict):
                yield from flat(v, f'{prefix}{k}.')
            elif isinstance(v, list):
                for i, x in enumerate(v):
                    yield from flat(x if isinstance(x, dict) else {str(i): x},
                                    f'{prefix}{k}[{i}].')
            else:
                yield prefix + k, v
    fa, fb = dict(flat(a)), dict(flat(b))
    assert fa.keys() == fb.keys()
    for key in fa:
        if isinstance(fa[key], float):
            assert fa[key] == pytest.approx(fb[key], rel=1e-9, abs=1e-12), key
        else:
            assert fa[key] == fb[key], key


def test_analyse_writes_the_table_and_the_figures(graph_run, tmp_path, capsys):
    bag, _ = graph_run
    out = tmp_path / 'analysis'
    code = analyse_main([str(bag), '--sim', 'fig2_aft', '--dt-s', '0.01', '--label', 'graph',
                         '--label', 'sim', '--no-fig2', '--out', str(out)])
    assert code == 0
    assert not (out / 'figure2.png').exists()  # written by the demo test
    for name in ('figure3.png', 'comparison.png'):
        data = (out / name).read_bytes()
        assert data.startswith(PNG) and len(data) > 20_000, name
    table = (out / 'metrics.md').read_text()
    assert '| metric | unit | graph | sim |' in table
    runs = json.loads((out / 'metrics.json').read_text())['runs']
    assert [r['name'] for r in runs] == ['graph', 'sim']
    assert runs[0]['mrac_active'] and not runs[1]['mrac_active']


@pytest.fixture(scope='module')
def normalised_run(tmp_path_factory):
    """Fly the same short run with the normalised law (gain gamma_n, dead zone epsilon_n m)."""
    from cg_bringup.supervisor import run_graph

    scenario = graph_scenario().replace(law='normalised')
    base = tmp_path_factory.mktemp('normalised')
    code = run_graph(scenario, record=base / 'bag', log_dir=base / 'logs', timeout_s=120.0)
    assert code == 0, f'graph run failed; logs in {base / "logs"}'
    return base / 'bag', scenario


def test_a_normalised_run_records_and_draws_the_dead_zone_the_law_applied(
        normalised_run, tmp_path, monkeypatch):
    bag, scenario = normalised_run
    run = read_bag(bag)
    got, cfg = run.result, scenario.mrac
    assert run.info.missing == {} and not run.info.notices
    # No adaptation exactly when |e| <= dead_zone (but for the rounding of |e| / m at the edge).
    edge = np.abs(got.e_norm - got.dead_zone) <= 1e-12 * got.dead_zone
    assert np.count_nonzero(edge) < 3
    np.testing.assert_array_equal(got.in_deadzone[~edge], (got.e_norm <= got.dead_zone)[~edge])
    assert 0.0 < got.in_deadzone.mean() < 1.0 and np.ptp(got.dead_zone) > 0.0
    assert not np.array_equal(got.in_deadzone, got.e_norm <= cfg.epsilon)  # the old field
    np.testing.assert_allclose(got.dead_zone, simulate(scenario).dead_zone, rtol=0, atol=1e-15)
    _, cols, _ = bag_columns(bag, '/mrac/output')
    assert np.all(cols['gain_z'] == cfg.gamma_n) and np.all(cols['gain_r'] == cfg.gamma_n)
    # The figures draw that level, sample by sample.
    drawn, plot = [], matplotlib.axes.Axes.plot

    def spy(ax, *args, **kwargs):
        if str(kwargs.get('label', '')).startswith('dead zone'):
            drawn.append(np.asarray(args[1]))
        return plot(ax, *args, **kwargs)

    monkeypatch.setattr(matplotlib.axes.Axes, 'plot', spy)
    figures.figure3(got, got, tmp_path / 'figure3.png')
    figures.comparison(got, got, tmp_path / 'comparison.png')
    assert len(drawn) == 3
    for level in drawn:
        np.testing.assert_array_equal(level, got.dead_zone)


def test_a_bad_bag_is_an_error_naming_the_file(tmp_path, capsys):
    bad = tmp_path / 'bad_bag'
    bad.mkdir()
    (bad / 'bad_bag_0.mcap').write_bytes(b'\x89MCAP0\r\n' + b'\x01' * 40)
    assert analyse_main([str(bad), '--out', str(tmp_path / 'out')]) == 2
    err = capsys.readouterr().err
    assert str(bad / 'bad_bag_0.mcap') in err and 'error' in err
