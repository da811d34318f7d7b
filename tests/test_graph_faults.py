"""Faults in the live graph: MRAC killed/restarted, malformed inputs, baseline lost, services."""
from __future__ import annotations

import math

from cg_bringup.graph import build_params
from cg_common.interfaces import FIELDS
from cg_common.ros_node import publisher_qos
from cg_sim.scenario import SCENARIOS
from diagnostic_msgs.msg import DiagnosticStatus
from graph_helpers import NodeProcesses, Probe, PROBE_NAME, wait_until
import numpy as np
import pytest
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger

pytestmark = pytest.mark.graph

S = 1_000_000_000


def test_mrac_killed_then_restarted_falls_back_and_recovers(tmp_path):
    scenario = SCENARIOS['fig3_aft'].replace(duration_s=60.0)
    params = build_params(scenario=scenario, sets=[f'plant.wait_for={PROBE_NAME}',
                                                   'plant.mrac_timeout_s=1.0'])
    probe = Probe(('/plant/applied', '/mrac/output'))
    try:
        with NodeProcesses(params, tmp_path) as graph:
            graph.start_all(skip=('plant',))
            probe.wait_matched(('/mrac/output',))
            graph.start('plant')
            wait_until(lambda: probe.last_stamp('/mrac/output') >= S // 2, 120, 't = 0.5 s')
            t_ask = probe.last_stamp('/mrac/output')
            reset = probe.call(Trigger, '/mrac/reset_gains', Trigger.Request())
            t_reset = probe.last_stamp('/mrac/output')
            wait_until(lambda: probe.last_stamp('/mrac/output') >= t_reset + S // 2, 120,
                       '0.5 s after the reset')
            t_kill = probe.last_stamp('/mrac/output')
            graph.procs['mrac'].kill()  # SIGKILL: no goodbye
            graph.procs['mrac'].wait()
            wait_until(lambda: probe.find_status('plant', 'mrac lost') is not None, 60,
                       "the plant's 'mrac lost' status")
            lost = probe.find_status('plant', 'mrac lost')
            t_lost = probe.last_stamp('/plant/applied')
            wait_until(lambda: probe.last_stamp('/plant/applied') > t_lost + S // 10, 60,
                       'steps on u_bl alone')
            graph.start('mrac')
            wait_until(lambda: probe.find_status('plant', 'mrac back') is not None, 120,
                       "the plant's 'mrac back' status")
            t_back = probe.last_stamp('/plant/applied')
            # The restarted MRAC starts its reference model from the measured state, so on a
            # settled plateau its error stays inside the dead zone and u_ad is exactly 0 until
            # the square wave's next edge (every 10 s): run 2 s past that edge.
            edge = (t_back // (10 * S) + 1) * 10 * S
            wait_until(lambda: probe.last_stamp('/plant/applied') > max(t_back + S // 2,
                                                                        edge + 2 * S),
                       120, 'steps 2 s past the edge after the recovery')
            assert graph.procs['plant'].poll() is None, graph.log('plant')
            adapt_off = probe.call(SetBool, '/mrac/set_adaptation', SetBool.Request(data=False))
            t_off = probe.last_stamp('/mrac/output')
            wait_until(lambda: probe.last_stamp('/mrac/output') > t_off + S // 5, 60,
                       'steps without adaptation')
        t, mrac_ok = probe.column('/plant/applied', 'mrac_ok')
        _, u_ad = probe.column('/plant/applied', 'u_ad')
        mt, k_r = probe.column('/mrac/output', 'K_r')
        _, k_a = probe.column('/mrac/output', 'K_alpha')
        _, adapting = probe.column('/mrac/output', 'adapting')
    finally:
        probe.close()
    assert reset.success
    assert lost.level == DiagnosticStatus.WARN and 'u_ad = 0' in lost.message
    assert adapt_off.success
    # The plant never skipped nor repeated a step.
    np.testing.assert_array_equal(t, np.arange(len(t)) * scenario.plant.dt_ns)
    # Fallback: a stretch with mrac_ok = 0 and u_ad = 0 exactly, then MRAC back.
    off = np.flatnonzero(mrac_ok == 0.0)
    assert off.size > 50
    assert np.all(u_ad[off] == 0.0)
    assert np.all(mrac_ok[:off[0]] == 1.0) and np.all(mrac_ok[off[-1] + 1:] == 1.0)
    after = slice(off[-1] + 1, None)
    assert np.count_nonzero(u_ad[after]) > 100
    # The reset zeroed adapted gains (exact zeros right after non-zero ones) between the request
    # and (the probe lags a little) its answer; first MRAC process only (the restarted one
    # starts from zero).
    zero = (k_r == 0.0) & (k_a == 0.0)
    resets = np.flatnonzero(zero[1:] & ~zero[:-1] & (mt[1:] <= t_kill)) + 1
    assert len(resets) >= 1 and t_ask < mt[resets[0]] <= t_reset + S // 10
    # With adaptation off the gains hold and the data says so.
    off_idx = np.flatnonzero(adapting == 0.0)
    assert off_idx.size > 10
    assert np.all(k_r[off_idx] == k_r[off_idx[0]])


@pytest.mark.parametrize('law,zeroed', [('paper', 'K_z and K_r'), ('integral', 'K_z and K_i'),
                                        ('alpha_only', 'K_z')])
def test_reset_gains_answers_which_gains_it_zeroed(tmp_path, law, zeroed):
    """The real /mrac/reset_gains reply names the active law's gains (K_i for the integral law)."""
    params = build_params(sets=[f'mrac.law={law}'])
    probe = Probe(('/mrac/output',))
    try:
        with NodeProcesses(params, tmp_path) as graph:
            graph.start('mrac')
            reset = probe.call(Trigger, '/mrac/reset_gains', Trigger.Request())
            log = graph.log('mrac')
    finally:
        probe.close()
    assert reset.success
    assert reset.message == f'{zeroed} zeroed after t = 0.000 s', log


def test_malformed_inputs_are_rejected_then_baseline_lost_ends_the_run(tmp_path):
    """Play the baseline: good u_bl, then NaN, wrong length, wrong names, then silence."""
    bad_steps = {5: 'nan', 6: 'short', 7: 'names'}
    sent: dict[int, float] = {}

    def setup(node):
        pub = node.create_publisher(JointState, '/baseline/output',
                                    publisher_qos('/baseline/output'))  # the graph's contract

        def on_state(msg: JointState) -> None:
            k = (msg.header.stamp.sec * S + msg.header.stamp.nanosec) // 1_000_000
            if k > 20:
                return  # baseline "lost"
            out = JointState(header=msg.header, name=list(FIELDS['/baseline/output']))
            value = 1e-3 * (k + 1)
            out.position = [value, 0.0, 0.0]
            if bad_steps.get(k) == 'nan':
                out.position = [math.nan, 0.0, 0.0]
            elif bad_steps.get(k) == 'short':
                out.position = [value]
            elif bad_steps.get(k) == 'names':
                out.name = ['a', 'b', 'c']
            else:
                sent[k] = value
            pub.publish(out)
        node.create_subscription(JointState, '/plant/state', on_state, 10)

    scenario = SCENARIOS['fig2_aft'].replace(duration_s=10.0)
    params = build_params(scenario=scenario, sets=['plant.baseline_timeout_s=1.0'])
    probe = Probe(('/plant/applied',), name='baseline', setup=setup)
    try:
        with NodeProcesses(params, tmp_path) as graph:
            graph.start('reference')
            graph.start('plant')
            wait_until(lambda: graph.procs['plant'].poll() is not None, 120,
                       'the plant to end the run')
            code = graph.procs['plant'].returncode
            log = graph.log('plant')
        _, u_bl = probe.column('/plant/applied', 'u_bl')
        lost = probe.find_status('plant', 'baseline lost')
    finally:
        probe.close()
    assert code == 3, log
    assert 'baseline lost' in log and 'Traceback' not in log
    assert lost is not None and lost.level == DiagnosticStatus.ERROR
    assert {v.key: v.value for v in lost.values}['rejected_u_bl'] == '3'
    assert len(u_bl) == 21  # steps 0..20 applied, then the plant held
    expected = [sent.get(k, sent[4]) for k in range(21)]  # the last good value stands in
    np.testing.assert_array_equal(u_bl, expected)
