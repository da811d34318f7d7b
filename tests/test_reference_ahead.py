"""The reference node publishing r ahead (issue 14): same trajectory, live change at its stamp."""
from __future__ import annotations

import re

from cg_bringup.graph import build_params
from cg_plant.reference import reference_value
from cg_sim.scenario import SCENARIOS
from cg_sim.simulator import simulate
from graph_helpers import NodeProcesses, Probe, PROBE_NAME, wait_until
import numpy as np
import pytest
from rclpy.parameter import Parameter

pytestmark = pytest.mark.graph

AHEAD = 50
NEW_AMPLITUDE = 0.08


def _sequence(t_ns: np.ndarray, r: np.ndarray) -> tuple[float, ...]:
    """Return the recorded r as a 'sequence' profile: (t, v) at every change."""
    edges = [0] + [int(i) for i in np.flatnonzero(np.diff(r)) + 1]
    return tuple(v for i in edges for v in (t_ns[i] * 1e-9, float(r[i])))


@pytest.mark.timeout(900)
def test_reference_ahead_keeps_the_trajectory_and_a_live_change_acts_at_its_stamp(tmp_path):
    scenario = SCENARIOS['fig3_aft'].replace(duration_s=3.0, reference={'period_s': 1.0})
    params = build_params(scenario=scenario, sets=[
        f'plant.wait_for={PROBE_NAME}', 'plant.mrac_timeout_s=60.0',
        f'reference.ahead_samples={AHEAD}'])
    probe = Probe(('/plant/applied', '/reference'))
    try:
        with NodeProcesses(params, tmp_path) as graph:
            graph.start_all(skip=('plant',))
            probe.wait_matched(('/reference',))
            graph.start('plant')
            wait_until(lambda: probe.last_stamp('/plant/applied') >= 1_000_000_000, 120,
                       'the run to reach t = 1 s')
            result = probe.set_parameters('reference', [
                Parameter('amplitude_rad', value=NEW_AMPLITUDE)])[0]
            # the stamp the change acts from is logged by the node
            wait_until(lambda: 'first sample not yet published' in graph.log('reference'), 60,
                       'the reference node to log the change')
            wait_until(lambda: graph.procs['plant'].poll() is not None, 300, 'the run to end')
            plant_rc, plant_log = graph.procs['plant'].returncode, graph.log('plant')
            ref_log = graph.log('reference')
        t_a, alpha = probe.column('/plant/applied', 'alpha_true')
        t_r, r = probe.column('/reference', 'r')
    finally:
        probe.close()
    assert result.successful, result.reason
    assert plant_rc == 0, plant_log
    n, dt_ns = scenario.n_steps, scenario.plant.dt_ns
    np.testing.assert_array_equal(t_a, np.arange(n) * dt_ns)
    # r was published AHEAD samples ahead of the plant, every stamp once (and no more)
    assert t_r[-1] == (n - 1 + AHEAD) * dt_ns
    np.testing.assert_array_equal(t_r, np.arange(n + AHEAD) * dt_ns)
    start_ns = int(re.search(r'\(stamp (\d+) ns, the first sample not yet published\)',
                             ref_log).group(1))
    assert start_ns % dt_ns == 0 and 1_000_000_000 <= start_ns < n * dt_ns
    old = np.array([reference_value(scenario.reference, int(t)) for t in t_r])
    new_ref = scenario.reference.__class__(**{**scenario.reference.__dict__,
                                              'amplitude_rad': NEW_AMPLITUDE})
    new = np.array([reference_value(new_ref, int(t)) for t in t_r])
    before = t_r < start_ns
    np.testing.assert_array_equal(r[before], old[before])
    np.testing.assert_array_equal(r[~before], new[~before])
    # the graph flew exactly the recorded r: simulate() with it as a sequence profile agrees
    recorded = scenario.replace(reference={'profile': 'sequence',
                                           'sequence': _sequence(t_r, r)})
    sim = simulate(recorded)
    assert np.max(np.abs(alpha - sim.alpha)) <= 1e-9
    # and up to the change it is the unchanged scenario's trajectory
    plain = simulate(scenario)
    upto = t_a < start_ns
    assert np.max(np.abs(alpha[upto] - plain.alpha[upto])) <= 1e-9
    assert np.max(np.abs(alpha[~upto] - plain.alpha[~upto])) > 1e-3  # the change mattered
