"""The node graph (5 processes over DDS, lock-step) gives the in-process simulator's trajectory."""
from __future__ import annotations

import dataclasses

from cg_bringup.supervisor import run_graph
from cg_mrac.laws import make_law
from cg_plant.reference import reference_value
from cg_sim.scenario import SCENARIOS
from cg_sim.simulator import simulate
from graph_helpers import Probe, PROBE_NAME
import numpy as np
import pytest

pytestmark = [pytest.mark.graph, pytest.mark.slow]


def _fly(scenario, tmp_path):
    """Run ``scenario`` through the graph (exit 0 asserted); (stamps, true alpha) it applied."""
    probe = Probe(('/plant/applied',))
    try:
        # A generous MRAC timeout: on a loaded machine a pause must not start the fallback here.
        code = run_graph(scenario, log_dir=tmp_path, sets=[f'plant.wait_for={PROBE_NAME}',
                                                           'plant.mrac_timeout_s=60.0'])
        t_ns, alpha = probe.column('/plant/applied', 'alpha_true')
    finally:
        probe.close()
    assert code == 0, (tmp_path / 'plant.log').read_text()
    return t_ns, alpha


@pytest.mark.timeout(1500)  # 60000 lock-step steps: minutes when the machine is shared
def test_graph_matches_simulate_over_60_s(tmp_path):
    # Aft c.g. with the paper's square wave: the MRAC adapts, so every node's state matters.
    scenario = SCENARIOS['fig3_aft'].replace(duration_s=60.0)
    t_ns, alpha = _fly(scenario, tmp_path)
    n, dt_ns = scenario.n_steps, scenario.plant.dt_ns
    assert len(t_ns) == n == 60000
    np.testing.assert_array_equal(t_ns, np.arange(n, dtype=np.int64) * dt_ns)
    sim = simulate(scenario)
    assert np.max(np.abs(alpha - sim.alpha)) == 0.0  # bit for bit (README: 0 rad)
    # The adaptation really acted, so the MRAC node's state is part of what matched.
    assert np.max(np.abs(sim.K_r)) > 1e-3
    assert np.max(np.abs(sim.u_ad)) > 1e-4


@pytest.mark.timeout(600)
def test_graph_with_servo_and_delay_matches_simulate(tmp_path):
    # The plant node's elevator servo (ADMIRE's defaults) and a fractional input delay: the
    # node steps the same actuator.chain_step as simulate().
    scenario = SCENARIOS['fig3_aft'].replace(
        duration_s=5.0, plant={'servo_enabled': True, 'input_delay_s': 0.0125},
        reference={'period_s': 2.0})
    t_ns, alpha = _fly(scenario, tmp_path)
    assert len(t_ns) == scenario.n_steps
    sim = simulate(scenario)
    assert np.max(np.abs(alpha - sim.alpha)) == 0.0  # bit for bit (README: 0 rad)
    plain = simulate(scenario.replace(plant={'servo_enabled': False, 'input_delay_s': 0.0}))
    assert np.max(np.abs(sim.alpha - plain.alpha)) > 1e-3  # the servo and delay acted


@pytest.mark.timeout(900)
def test_graph_with_the_input_aware_law_matches_simulate(tmp_path):
    # normalised_nominal reads u_{k-1} from /plant/applied: the MRAC node must pair each state
    # with the record of the previous step, with sensor noise, as simulate() does.
    scenario = SCENARIOS['fig3_aft'].replace(
        law='normalised_nominal', duration_s=10.0, reference={'period_s': 2.0},
        plant={'noise_alpha_rad': 5e-4, 'noise_q_rad_s': 2e-3, 'seed': 4},
        mrac={'gamma_n': 20.0})
    assert scenario.mrac.adapt_filter_tau_s == 0.03  # the law's own tuning, not the paper's
    t_ns, alpha = _fly(scenario, tmp_path)
    assert len(t_ns) == scenario.n_steps
    sim = simulate(scenario)
    assert np.max(np.abs(alpha - sim.alpha)) == 0.0  # bit for bit (README: 0 rad)
    assert np.max(np.abs(sim.u_ad)) > 1e-4  # it adapted
    # without the input term the same run differs: the record of u_{k-1} mattered
    other = simulate(scenario.replace(law='normalised', mrac=dataclasses.asdict(scenario.mrac)))
    assert np.max(np.abs(other.alpha - sim.alpha)) > 1e-6
    assert 'u_prev_missing' not in (tmp_path / 'mrac.log').read_text()


@pytest.mark.timeout(900)
def test_graph_with_the_composite_law_behind_the_servo_matches_simulate(tmp_path):
    # The recommended law: its estimator reads the elevator of /plant/applied (the servo's
    # deflection here, not the command), with noise, a store release and a live change of the
    # estimator's state-variable filter: the graph must give simulate()'s trajectory.
    scenario = SCENARIOS['fig3_aft'].replace(
        law='composite', duration_s=6.0, reference={'period_s': 2.0},
        plant={'noise_alpha_rad': 5e-4, 'noise_q_rad_s': 2e-3, 'seed': 5, 'servo_enabled': True,
               'cg_schedule': 'step', 'cg_s_start': 0.0, 'cg_s_end': 1.0, 'cg_t_start_s': 3.0})
    t_ns, alpha = _fly(scenario, tmp_path)
    assert len(t_ns) == scenario.n_steps
    sim = simulate(scenario)
    assert np.max(np.abs(alpha - sim.alpha)) <= 1e-9
    assert np.max(np.abs(sim.u_ad)) > 1e-4 and np.ptp(sim.estimate[:, 0]) > 1.0  # it learnt
    # with the command instead of the deflection as u_prev the same run differs
    assert np.max(np.abs(_fly_in_process_on_the_command(scenario) - sim.alpha)) > 1e-6
    assert 'u_prev_missing' not in (tmp_path / 'mrac.log').read_text()


def _fly_in_process_on_the_command(sc) -> np.ndarray:
    """simulate() with the law given the servo's command, not its deflection, as u_prev."""
    plant, ctrl = sc.plant.make_plant(), sc.baseline.make_controller()
    law = make_law(sc.law, sc.mrac)
    alpha, u_prev, dt = np.zeros(sc.n_steps), 0.0, sc.plant.dt_s
    for k in range(sc.n_steps):
        alpha[k] = plant.x[0]
        y = plant.measure()
        r = reference_value(sc.reference, k * sc.plant.dt_ns)
        u_prev = plant.step(ctrl.step(y, r, dt).u_bl + law.step(y, r, dt, u_prev).u_ad).u_applied
    return alpha
