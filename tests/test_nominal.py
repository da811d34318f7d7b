"""
The nominal response follows the tuning the run used (issue 12): synthetic bags, no graph.

A baseline-only run at the forward c.g. without noise *is* the nominal response of its own tuning,
so RMS(alpha - nominal) of such a run must be ~0 (1e-17 here) when the analysis takes the tuning
from the bag, live changes included, and is 1e-4 .. 1e-2 rad when it takes the defaults.
"""
from __future__ import annotations

import dataclasses
import json

from cg_analysis.analyse import main as analyse_main
from cg_baseline.settings import BaselineSettings
from cg_sim.scenario import get_scenario
from cg_sim.simulator import SimResult, simulate
import numpy as np
import pytest
from synthetic_bags import parameter_event, write_run_bag

#: forward c.g., no noise, baseline only, square wave of period 2 s: 6 s at 10 ms.
SCENARIO = get_scenario('forward_adaptive').replace(
    duration_s=6.0, plant={'dt_s': 0.01}, reference={'period_s': 2.0}, mrac_enabled=False)
DT_NS = SCENARIO.plant.dt_ns
TUNED = BaselineSettings(q_alpha=4.0, q_q=0.1, r_weight=0.5, k_i=2.0)
K_SWITCH = 317  # the sample from which the baseline uses the live change


def fly(scenario, changes=None) -> SimResult:
    """
    ``simulate(scenario)`` of a baseline-only run whose baseline is retuned live.

    ``changes``: sample k -> BaselineSettings from k on, as the baseline node applies them: k_i
    alone by ``set_k_i`` (``BaselineNode._on_change``); other fields by a controller with the
    new gains that keeps the integrator and x_ref.
    """
    res = simulate(scenario)
    plant, ctrl = scenario.plant.make_plant(), scenario.baseline.make_controller()
    tuning = scenario.baseline
    arrays = {name: np.array(v, dtype=float) for name, v in res.as_arrays().items()}
    for k in range(scenario.n_steps):
        if changes and k in changes:
            new = changes[k]
            if dataclasses.replace(tuning, k_i=new.k_i) == new:
                ctrl.set_k_i(new.k_i)
            else:
                old, ctrl = ctrl, new.make_controller()
                ctrl.integral, ctrl.x_ref = old.integral, old.x_ref.copy()
            tuning = new
        x, y = plant.x.copy(), plant.measure()
        bl = ctrl.step(y, res.r[k], scenario.plant.dt_s)
        applied = plant.step(bl.u_bl)
        for name, value in (('alpha', x[0]), ('q', x[1]), ('y_alpha', y[0]), ('y_q', y[1]),
                            ('y_ref', bl.y_ref), ('u_bl', bl.u_bl), ('u', applied.u_applied)):
            arrays[name][k] = value
    return dataclasses.replace(res, **{n: arrays[n] for n in ('alpha', 'q', 'y_alpha', 'y_q',
                                                              'y_ref', 'u_bl', 'u')})


def declared(settings: BaselineSettings, t_ns: int = 0) -> list[tuple[int, bytes]]:
    """Return the baseline's and the plant's declarations (the recorder's snapshot) at ``t_ns``."""
    return [(t_ns, parameter_event('baseline', dataclasses.asdict(settings), t_ns=t_ns)),
            (t_ns, parameter_event('plant', {'dt_s': SCENARIO.plant.dt_s, 'u_limit_rad': 0.0},
                                   t_ns=t_ns))]


def analysed(tmp_path, res, params=(), name='run'):
    """Write ``res`` as a bag with ``params``, run ``analyse`` on it; (metrics.json, stderr)."""
    bag = write_run_bag(tmp_path / name, res, DT_NS, params=params)
    out = tmp_path / f'{name}_out'
    code = analyse_main([str(bag), '--no-fig2', '--out', str(out)])
    assert code == 0
    return json.loads((out / 'metrics.json').read_text())


def test_fly_is_the_simulator_without_changes():
    want = simulate(SCENARIO)
    got = fly(SCENARIO)
    for name, values in want.as_arrays().items():
        np.testing.assert_array_equal(getattr(got, name), values, err_msg=name)


def test_a_tuned_run_is_judged_against_its_own_tuning(tmp_path, capsys):
    sc = SCENARIO.replace(baseline=dataclasses.asdict(TUNED))
    res = simulate(sc)
    data = analysed(tmp_path, res, declared(TUNED))
    run = data['runs'][0]
    # the run is the nominal of its tuning; the defaults' nominal is 6e-3 rad RMS away
    assert run['rms_alpha_minus_nominal'] <= 1e-12, run['rms_alpha_minus_nominal']
    assert run['rms_alpha_minus_nominal_last_period'] <= 1e-12
    assert data['nominal']['run']['baseline'] == dataclasses.asdict(TUNED)
    assert data['nominal']['run']['switches'] == []
    assert data['warnings'] == []
    assert 'warning' not in capsys.readouterr().err


@pytest.mark.parametrize('log_offset', [-3, 0, 4])
def test_a_live_k_i_change_switches_the_nominal_at_the_sample_the_node_applied_it(
        tmp_path, log_offset):
    """The event's log time is when the recorder got it: the recorded u_bl says from when."""
    sc = SCENARIO.replace(baseline=dataclasses.asdict(TUNED))
    retuned = dataclasses.replace(TUNED, k_i=0.3)
    res = fly(sc, {K_SWITCH: retuned})
    assert np.max(np.abs(res.alpha - simulate(sc).alpha)) > 1e-5  # the change shows
    t_log = (K_SWITCH + log_offset) * DT_NS
    params = declared(TUNED) + [(t_log, parameter_event('baseline', {'k_i': 0.3},
                                                        declared=False, t_ns=t_log))]
    data = analysed(tmp_path, res, params)
    run = data['runs'][0]
    assert run['rms_alpha_minus_nominal'] <= 1e-12, run['rms_alpha_minus_nominal']
    switches = data['nominal']['run']['switches']
    assert [(s['sample'], s['baseline']['k_i']) for s in switches] == [(K_SWITCH, 0.3)]
    assert data['warnings'] == []


def test_a_change_of_the_lq_weights_continues_the_reference_state(tmp_path):
    """Read-only in the node (never live in this graph); a bag that has one is followed."""
    sc = SCENARIO.replace(baseline=dataclasses.asdict(TUNED))
    retuned = dataclasses.replace(TUNED, q_alpha=9.0, k_i=1.0)
    res = fly(sc, {K_SWITCH: retuned})
    t_log = (K_SWITCH + 2) * DT_NS
    params = declared(TUNED) + [(t_log, parameter_event('baseline', {'q_alpha': 9.0, 'k_i': 1.0},
                                                        declared=False, t_ns=t_log))]
    data = analysed(tmp_path, res, params)
    assert data['runs'][0]['rms_alpha_minus_nominal'] <= 1e-12
    assert [s['sample'] for s in data['nominal']['run']['switches']] == [K_SWITCH]


def test_a_bag_without_parameters_gets_the_defaults_and_one_warning_line(tmp_path, capsys):
    sc = SCENARIO.replace(baseline=dataclasses.asdict(TUNED))
    data = analysed(tmp_path, simulate(sc))
    err = [line for line in capsys.readouterr().err.splitlines() if 'warning' in line]
    assert len(err) == 1, err
    assert err[0].startswith('analyse: warning: ')
    for text in ('DEFAULT', 'baseline.q_alpha=1', 'baseline.k_i=0.5', 'plant.u_limit_rad=0',
                 'no parameters'):
        assert text in err[0], err[0]
    assert data['warnings'] == [err[0].removeprefix('analyse: warning: ')]
    assert data['nominal']['run']['baseline'] == dataclasses.asdict(BaselineSettings())
    # and the defaults' nominal is not this run's
    assert data['runs'][0]['rms_alpha_minus_nominal'] > 1e-3


def test_a_live_change_that_u_bl_does_not_show_switches_at_its_log_time(tmp_path, capsys):
    sc = SCENARIO.replace(baseline=dataclasses.asdict(TUNED))
    t_log = K_SWITCH * DT_NS + 1
    params = declared(TUNED) + [(t_log, parameter_event('baseline', {'k_i': 0.3},
                                                        declared=False, t_ns=t_log))]
    data = analysed(tmp_path, simulate(sc), params)  # the run never changed k_i
    assert [s['sample'] for s in data['nominal']['run']['switches']] == [K_SWITCH + 1]
    assert len(data['warnings']) == 1 and 'not seen in the recorded u_bl' in data['warnings'][0]
    assert 'analyse: warning: ' in capsys.readouterr().err


def test_a_sim_run_is_judged_against_its_scenarios_tuning(tmp_path, monkeypatch):
    from cg_analysis import analyse

    sc = SCENARIO.replace(baseline=dataclasses.asdict(TUNED))
    monkeypatch.setattr(analyse, 'get_scenario', lambda name: sc)
    out = tmp_path / 'out'
    assert analyse_main(['--sim', 'tuned', '--no-fig2', '--out', str(out)]) == 0
    data = json.loads((out / 'metrics.json').read_text())
    assert data['runs'][0]['rms_alpha_minus_nominal'] <= 1e-12


def test_one_nominal_for_the_paper_and_the_analysis():
    """nominal_response is the simulator on the nominal scenario, bit for bit."""
    from cg_analysis.nominal import nominal_response

    for sc in (SCENARIO, SCENARIO.replace(baseline=dataclasses.asdict(TUNED),
                                          plant={'u_limit_rad': 0.02, 'cg_s_start': 1.0,
                                                 'noise_alpha_rad': 1e-3})):
        want = simulate(sc.replace(plant={'cg_s_start': 0.0, 'noise_alpha_rad': 0.0}))
        got = nominal_response(want.r, sc.plant.dt_s, sc.baseline,
                               u_limit_rad=sc.plant.u_limit_rad)
        np.testing.assert_array_equal(got.alpha, want.alpha)
        np.testing.assert_array_equal(got.y_ref, want.y_ref)


def test_the_recorders_snapshot_is_exact_cdr():
    """Read back by rclpy and rosbags, byte for byte rosbags' own serialization."""
    from rcl_interfaces.msg import Parameter, ParameterEvent, ParameterValue
    from rclpy.serialization import deserialize_message
    from synthetic_bags import PE, TS

    from cg_recording.recorder_node import parameter_event_cdr

    values = [ParameterValue(type=3, double_value=2.5), ParameterValue(type=1, bool_value=True),
              ParameterValue(type=2, integer_value=-7), ParameterValue(type=4, string_value='é'),
              ParameterValue(type=5, byte_array_value=[b'\x01', b'\xff']),
              ParameterValue(type=6, bool_array_value=[True, False]),
              ParameterValue(type=7, integer_array_value=[1, -2, 3]),
              ParameterValue(type=8, double_array_value=[0.5, 1.5]),
              ParameterValue(type=9, string_array_value=['a', 'bc'])]
    event = ParameterEvent(node='/baseline', new_parameters=[
        Parameter(name=f'p{i}', value=v) for i, v in enumerate(values)])
    event.stamp.sec, event.stamp.nanosec = 12, 345
    data = parameter_event_cdr(event)
    assert deserialize_message(data, ParameterEvent) == event
    assert bytes(TS.serialize_cdr(TS.deserialize_cdr(data, PE), PE)) == data
