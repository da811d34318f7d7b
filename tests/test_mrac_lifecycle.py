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
The MRAC as a managed node (issue 23): engage / disengage through the real lifecycle services.

Real node processes over DDS; the transitions are requested as ``ros2 lifecycle set`` does
(``/mrac/change_state``, lifecycle_msgs/srv/ChangeState). In lock-step the run is exactly
``simulate()`` given the engage/disengage samples the node reports (``engaged`` on
/mrac/output).
"""
from __future__ import annotations

from cg_bringup.graph import build_params
from cg_sim.scenario import SCENARIOS
from cg_sim.simulator import simulate
from graph_helpers import bag_columns, NodeProcesses, Probe, PROBE_NAME, Supervised, wait_until
from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetState
import numpy as np
import pytest
from std_srvs.srv import Trigger

pytestmark = [pytest.mark.graph]

DT = 0.01
S = 1_000_000_000
TOPICS = ('/plant/applied', '/mrac/output')


def _scenario(duration_s: float):
    return SCENARIOS['fig3_aft'].replace(duration_s=duration_s, plant={'dt_s': DT},
                                         law='composite')


def _change(probe: Probe, transition: int) -> bool:
    return probe.call(ChangeState, '/mrac/change_state',
                      ChangeState.Request(transition=Transition(id=transition))).success


def _state(probe: Probe) -> int:
    return probe.call(GetState, '/mrac/get_state', GetState.Request()).current_state.id


def _wait_t(probe: Probe, t_s: float, timeout_s: float = 240.0) -> None:
    wait_until(lambda: probe.last_stamp('/plant/applied') >= int(t_s * S), timeout_s,
               f'the plant at t = {t_s} s')


@pytest.mark.timeout(600)
def test_disengage_and_engage_in_lockstep_are_simulate_with_those_times(tmp_path):
    """
    Deactivate mid-plateau, activate mid-plateau: the run is ``simulate()`` with the schedule.

    u_ad on /plant/applied is exactly 0 once the fade is over, ``mrac_ok`` stays 1 (the plant
    never saw the MRAC lost), the lifecycle state is inactive then active.
    """
    scenario = _scenario(60.0)
    params = build_params(scenario=scenario, mode='lockstep',
                          sets=[f'plant.wait_for={PROBE_NAME}'])
    probe = Probe(TOPICS)
    try:
        with NodeProcesses(params, tmp_path) as graph:
            graph.start_all()
            _wait_t(probe, 25.0)
            assert _state(probe) == State.PRIMARY_STATE_ACTIVE
            assert _change(probe, Transition.TRANSITION_DEACTIVATE)
            assert _state(probe) == State.PRIMARY_STATE_INACTIVE
            _wait_t(probe, 45.0)
            assert _change(probe, Transition.TRANSITION_ACTIVATE)
            graph.procs['plant'].wait(timeout=300)
            code, plant_log, mrac_log = (graph.procs['plant'].returncode, graph.log('plant'),
                                         graph.log('mrac'))
        t_m, engaged = probe.column('/mrac/output', 'engaged')
        t, alpha = probe.column('/plant/applied', 'alpha_true')
        _, u_ad = probe.column('/plant/applied', 'u_ad')
        _, ok = probe.column('/plant/applied', 'mrac_ok')
        _, plant_engaged = probe.column('/plant/applied', 'mrac_engaged')
        _, adapting = probe.column('/mrac/output', 'adapting')
    finally:
        probe.close()
    assert code == 0, plant_log
    assert 'mrac lost' not in plant_log, plant_log
    assert np.all(ok == 1.0)
    off = np.flatnonzero(engaged == 0.0)
    assert off.size > 0 and np.all(np.diff(off) == 1), off
    # The plant reports the engaged flag of the answer it applied; disengaged, nothing adapts.
    np.testing.assert_array_equal(plant_engaged, engaged[np.searchsorted(t_m, t)])
    assert np.all(adapting[off] == 0.0) and np.all(adapting[off[-1] + 1:] == 1.0)
    k_off, k_on = int(t_m[off[0]] // (DT * S)), int(t_m[off[-1]] // (DT * S)) + 1
    assert 25.0 <= k_off * DT < k_on * DT, (k_off, k_on)
    assert 'deactivated: disengaged' in mrac_log and 'activated: engaging' in mrac_log
    sim = simulate(scenario.replace(mrac_schedule=((k_off * DT, False), (k_on * DT, True))))
    np.testing.assert_array_equal(t, np.arange(scenario.n_steps) * scenario.plant.dt_ns)
    assert np.max(np.abs(alpha - sim.alpha)) == 0.0
    fade = int(round(scenario.mrac.disengage_time_s / DT))
    assert np.all(u_ad[k_off + fade + 1:k_on] == 0.0)
    assert np.count_nonzero(u_ad[k_off + 1:k_off + fade]) == fade - 1


@pytest.mark.timeout(600)
def test_autostart_false_answers_disengaged_until_activated_and_refusals_are_clear(tmp_path):
    """
    ``autostart: false``: configured, inactive; the plant flies on u_bl with the MRAC answering.

    Then activate engages; cleanup makes ``~/reset_gains`` refuse; shutdown ends it with 0.
    """
    scenario = _scenario(600.0)
    params = build_params(scenario=scenario, mode='lockstep',
                          sets=[f'plant.wait_for={PROBE_NAME}', 'mrac.autostart=false'])
    probe = Probe(TOPICS)
    try:
        with NodeProcesses(params, tmp_path) as graph:
            graph.start_all()
            _wait_t(probe, 5.0)
            assert _state(probe) == State.PRIMARY_STATE_INACTIVE
            _, u_ad = probe.column('/plant/applied', 'u_ad')
            _, engaged = probe.column('/mrac/output', 'engaged')
            assert np.all(u_ad == 0.0) and np.all(engaged == 0.0)
            _, ok = probe.column('/plant/applied', 'mrac_ok')
            _, plant_engaged = probe.column('/plant/applied', 'mrac_engaged')
            assert np.all(ok == 1.0) and np.all(plant_engaged == 0.0)  # answering: not lost
            assert _change(probe, Transition.TRANSITION_ACTIVATE)
            t_now = probe.last_stamp('/plant/applied') * 1e-9
            _wait_t(probe, t_now + 5.0)
            _, engaged = probe.column('/mrac/output', 'engaged')
            _, u_ad = probe.column('/plant/applied', 'u_ad')
            assert engaged[-1] == 1.0 and np.count_nonzero(u_ad) > 0
            # inactive -> cleanup: unconfigured, the services refuse with the reason
            assert _change(probe, Transition.TRANSITION_DEACTIVATE)
            before_cleanup = graph.log('plant')
            assert _change(probe, Transition.TRANSITION_CLEANUP)
            assert _state(probe) == State.PRIMARY_STATE_UNCONFIGURED
            reply = probe.call(Trigger, '/mrac/reset_gains', Trigger.Request())
            assert not reply.success and 'unconfigured' in reply.message, reply
            assert _change(probe, Transition.TRANSITION_UNCONFIGURED_SHUTDOWN)
            graph.procs['mrac'].wait(timeout=60)
            mrac_code, mrac_log = graph.procs['mrac'].returncode, graph.log('mrac')
    finally:
        probe.close()
    assert mrac_code == 0, mrac_log
    assert 'Traceback' not in mrac_log, mrac_log
    # inactive but answering is not a fault; unconfigured (not answering) is a lost MRAC
    assert 'mrac lost' not in before_cleanup, before_cleanup


def test_a_refused_configuration_at_start_is_exit_2_with_one_line(tmp_path):
    """The composite law on the paper error model: configure refuses; at start, exit code 2."""
    params = build_params(scenario=_scenario(5.0), sets=['mrac.error_model=paper'])
    with NodeProcesses(params, tmp_path) as graph:
        graph.start('mrac')
        graph.procs['mrac'].wait(timeout=120)
        code, log = graph.procs['mrac'].returncode, graph.log('mrac')
    assert code == 2, log
    assert "configure refused: law 'composite' adapts on the integrator-aware error" in log, log
    assert 'Traceback' not in log, log


@pytest.mark.timeout(600)
def test_disengage_and_engage_in_real_time_with_the_recorder(tmp_path):
    """
    Real time at 100 Hz under the supervisor, recorded: the bag holds the transitions.

    Deactivated mid-plateau (t >= 5 s) and activated mid-plateau (t >= 25 s): the bag's
    /mrac/output has engaged 0 over one stretch, /plant/applied u_ad is exactly 0 from the end
    of the fade to the engage, the plant never lost the MRAC, and alpha stays within the
    baseline-only envelope of the run (in real time the inputs are held, not exact).
    """
    bag = tmp_path / 'bag'
    probe = Probe(('/plant/applied',))
    try:
        with Supervised(tmp_path / 'log', '--scenario', 'fig3_aft', '--set', f'plant.dt_s={DT}',
                        '--set', 'mrac.law=composite', '--mode', 'realtime', '--duration-s',
                        '40', '--record', str(bag)) as sup:
            wait_until(lambda: probe.last_stamp('/plant/applied') >= 5 * S, 120, 't = 5 s')
            assert _change(probe, Transition.TRANSITION_DEACTIVATE)
            wait_until(lambda: probe.last_stamp('/plant/applied') >= 25 * S, 120, 't = 25 s')
            assert _change(probe, Transition.TRANSITION_ACTIVATE)
            code = sup.wait(180)
            text, plant_log = sup.text(), sup.node_log('plant')
    finally:
        probe.close()
    assert code == 0, text
    assert 'mrac lost' not in plant_log, plant_log
    t_m, mrac, _ = bag_columns(bag, '/mrac/output')
    t, applied, _ = bag_columns(bag, '/plant/applied')
    off = np.flatnonzero(mrac['engaged'] == 0.0)
    assert off.size > 0 and np.all(np.diff(off) == 1), off
    t_off, t_on = t_m[off[0]], t_m[off[-1]] + int(DT * S)
    assert 5 * S <= t_off < 10 * S and 25 * S <= t_on < 30 * S, (t_off, t_on)
    fade_ns = int(_scenario(1.0).mrac.disengage_time_s * S)
    quiet = (t > t_off + fade_ns + int(0.1 * S)) & (t < t_on)
    assert quiet.sum() > 500 and np.all(applied['u_ad'][quiet] == 0.0)
    assert np.all(applied['mrac_ok'] == 1.0)
    # the plant's own record of the engagement: disengaged, never lost
    assert np.all(applied['mrac_engaged'][quiet] == 0.0)
    assert np.all(applied['mrac_engaged'][t < t_off - int(0.1 * S)] == 1.0)
    assert np.all(applied['mrac_engaged'][t > t_on + int(0.1 * S)] == 1.0)
    envelope = np.max(np.abs(simulate(_scenario(40.0).replace(mrac_enabled=False)).alpha))
    assert np.max(np.abs(applied['alpha_true'])) <= envelope + 0.002, envelope
