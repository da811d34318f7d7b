"""
The nominal of a real graph run is the tuning it flew: --set at start, a live param set.

Both runs are baseline only at the forward c.g. without noise, so each run *is* the nominal
response of its own tuning: the analysis must find RMS(alpha - nominal) ~0 (the graph equals the
simulator to ~1e-17), not the 1e-2 rad of the default tuning's nominal.
"""
from __future__ import annotations

import dataclasses
import json

from cg_analysis.analyse import main as analyse_main
from cg_analysis.bag_run import read_bag
from cg_baseline.settings import BaselineSettings
from cg_sim.scenario import get_scenario
from cg_sim.simulator import simulate
from graph_helpers import Probe, PROBE_NAME, simulate_alpha, Supervised, wait_until
from mcap_ros2.reader import read_ros2_messages
import numpy as np
import pytest
from rclpy.parameter import Parameter

pytestmark = pytest.mark.graph

#: baseline only, forward c.g., no noise, square wave; 10 ms.
BASE = get_scenario('forward_adaptive').replace(plant={'dt_s': 0.01}, mrac_enabled=False)
TUNED = BaselineSettings(q_alpha=4.0, q_q=0.0, r_weight=0.5, k_i=2.0)
SETS = [f'baseline.{name}={value!r}' for name, value in dataclasses.asdict(TUNED).items()]
COMMON = ('--scenario', 'forward_adaptive', '--no-mrac', '--set', 'plant.dt_s=0.01')
LIVE_K_I = 0.3


def _analysed(bag, out) -> dict:
    assert analyse_main([str(bag), '--no-fig2', '--out', str(out)]) == 0
    return json.loads((out / 'metrics.json').read_text())


@pytest.fixture(scope='module')
def tuned_run(tmp_path_factory):
    """3 s with the tuning of ``--set baseline.*=...`` (the supervisor, as a user runs it)."""
    base = tmp_path_factory.mktemp('tuned')
    bag = base / 'bag'
    args = [a for s in SETS for a in ('--set', s)]
    with Supervised(base / 'log', *COMMON, '--duration-s', '3', '--set', 'reference.period_s=1.0',
                    *args, '--record', str(bag)) as sup:
        code = sup.wait(300)
        text = sup.text()
    assert code == 0, text
    return bag, BASE.replace(duration_s=3.0, reference={'period_s': 1.0},
                             baseline=dataclasses.asdict(TUNED))


@pytest.fixture(scope='module')
def live_run(tmp_path_factory):
    """10 s at k_i = 2; after t = 1 s q_alpha = 9 (refused: read-only), then k_i = 0.3."""
    base = tmp_path_factory.mktemp('live')
    bag = base / 'bag'
    out = {'bag': bag, 'scenario': BASE.replace(duration_s=10.0, reference={'period_s': 2.0},
                                                baseline={'k_i': 2.0})}
    probe = Probe(('/plant/applied', '/baseline/output'))  # wait_for: /plant/applied
    try:
        with Supervised(base / 'log', *COMMON, '--duration-s', '10', '--set',
                        'reference.period_s=2.0', '--set', 'baseline.k_i=2.0', '--set',
                        f'plant.wait_for={PROBE_NAME}', '--record', str(bag)) as sup:
            wait_until(lambda: probe.last_stamp('/baseline/output') >= 1_000_000_000, 300,
                       'the run to reach t = 1 s')
            out['q_alpha'] = probe.set_parameters('baseline', [Parameter('q_alpha', value=9.0)])[0]
            out['k_i'] = probe.set_parameters('baseline', [Parameter('k_i', value=LIVE_K_I)])[0]
            out['code'] = sup.wait(300)
            out['text'] = sup.text()
    finally:
        probe.close()
    return out


def test_the_recorder_stores_each_nodes_parameters(tuned_run):
    """One ParameterEvent per node with every parameter: the recorder's snapshot."""
    bag, _ = tuned_run
    snapshots = {}
    for m in read_ros2_messages(str(next(bag.glob('*.mcap'))), topics=['/parameter_events']):
        values = {p.name: p.value for p in m.ros_msg.new_parameters}
        if len(values) > 1:
            snapshots[m.ros_msg.node] = values
    assert {'/baseline', '/plant', '/reference'} <= set(snapshots), sorted(snapshots)
    assert {n: snapshots['/baseline'][n].double_value for n in dataclasses.asdict(TUNED)} == \
        dataclasses.asdict(TUNED)
    assert snapshots['/plant']['dt_s'].double_value == 0.01
    assert read_bag(bag).params['baseline']['k_i'] == TUNED.k_i


def test_a_tuned_run_is_judged_against_its_tuning(tuned_run, tmp_path):
    bag, _ = tuned_run
    data = _analysed(bag, tmp_path / 'out')
    run = data['runs'][0]
    assert run['rms_alpha_minus_nominal'] <= 1e-12, run['rms_alpha_minus_nominal']
    assert data['warnings'] == []


def test_the_nominal_of_a_tuned_run_is_the_baseline_nodes_own(tuned_run):
    """Its y_ref is the one the baseline node published, its alpha the simulator's."""
    from cg_analysis.nominal import nominal_from_bag, nominal_response

    bag, scenario = tuned_run
    run = read_bag(bag)
    nominal, warnings = nominal_from_bag(run.result, run.parameter_history)
    assert warnings == []
    assert nominal.baseline == TUNED and nominal.switches == ()
    np.testing.assert_allclose(nominal.y_ref, run.result.y_ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(nominal.alpha, run.result.alpha, rtol=0, atol=1e-12)
    np.testing.assert_allclose(nominal.alpha, simulate(scenario).alpha, rtol=0, atol=1e-12)
    # what the analysis compared this run with before: the default tuning's nominal
    default = nominal_response(run.result.r, 0.01).alpha
    assert np.sqrt(np.mean((run.result.alpha - default) ** 2)) > 1e-3


def test_a_live_k_i_change_switches_the_nominal_where_the_node_applied_it(live_run, tmp_path):
    assert live_run['code'] == 0, live_run['text']
    refused, accepted = live_run['q_alpha'], live_run['k_i']
    assert not refused.successful and 'read-only' in refused.reason, refused
    assert accepted.successful, accepted.reason
    sc = live_run['scenario']
    run = read_bag(live_run['bag'])
    alpha = run.result.alpha
    # the sample from which the baseline used k_i = 0.3, from the data alone: u at k* is the
    # first that differs, so alpha from k* + 1 on
    unchanged = simulate(sc).alpha
    k_star = int(np.flatnonzero(np.abs(alpha - unchanged) > 1e-12)[0]) - 1
    assert 100 <= k_star < sc.n_steps
    np.testing.assert_allclose(alpha, simulate_alpha(sc, k_i_changes={k_star: LIVE_K_I}),
                               rtol=0, atol=1e-12)
    data = _analysed(live_run['bag'], tmp_path / 'out')
    m = data['runs'][0]
    assert m['rms_alpha_minus_nominal'] <= 1e-12, m['rms_alpha_minus_nominal']
    nominal = data['nominal'][run.name]
    assert nominal['baseline']['k_i'] == 2.0 and nominal['baseline']['q_alpha'] == 1.0
    assert [(s['sample'], s['baseline']) for s in nominal['switches']] == [
        (k_star, dataclasses.asdict(BaselineSettings(k_i=LIVE_K_I)))]
    assert data['warnings'] == []
