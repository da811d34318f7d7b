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

"""The batched study kernel against one-at-a-time simulation (the nodes' step functions)."""
from cg_analysis.study_kernel import run_batch, schedule_positions
from cg_plant.plant_settings import PlantSettings
from cg_sim.scenario import get_scenario
from cg_sim.simulator import simulate
import numpy as np
import pytest

NOISE = {'noise_alpha_rad': 5e-4, 'noise_q_rad_s': 2e-3}
BASE = get_scenario('fig3_aft').replace(duration_s=2.0, reference={'period_s': 1.0})

#: One scenario per law and option, with noise, c.g. motion, elevator limit and MRAC off.
MIXED = [
    BASE,
    BASE.replace(plant=dict(NOISE, seed=3), mrac={'epsilon': 0.0}),
    BASE.replace(law='normalised', mrac={'gamma_n': 5.0, 'epsilon_n': 0.05}),
    BASE.replace(law='alpha_only', mrac={'modification': 'sigma', 'sigma': 0.5,
                                         'epsilon': 0.001}),
    BASE.replace(law='integral', mrac={'modification': 'e', 'sigma': 0.5, 'epsilon': 0.001,
                                       'ki_max': 0.01, 'gamma_i': 1e4}),
    BASE.replace(law='normalised_integral', plant={'cg_schedule': 'linear', 'cg_t_end_s': 2.0},
                 mrac={'epsilon_n': 0.01, 'gamma_n': 50.0, 'kz_max': 0.05}),
    BASE.replace(law='normalised_alpha', plant={'cg_schedule': 'step', 'cg_t_start_s': 1.0,
                                                'u_limit_rad': 0.02},
                 mrac={'modification': 'e', 'sigma': 2.0, 'epsilon_n': 0.0}),
    BASE.replace(mrac_enabled=False),
    BASE.replace(law='normalised', plant=dict(NOISE, seed=5),
                 mrac={'gamma_n': 5.0, 'epsilon_n': 0.05, 'adapt_filter_tau_s': 0.05}),
    BASE.replace(reference={'profile': 'doublet', 'period_s': 1.5}, baseline={'k_i': 2.0},
                 mrac={'gamma_z': 3000., 'gamma_r': 3000., 'kz_max': 0.1, 'kr_max': 0.02,
                       'epsilon': 0.0, 'adapt_filter_tau_s': 0.02}),
    BASE.replace(law='normalised_nominal', plant=dict(NOISE, seed=7, u_limit_rad=0.04),
                 mrac={'gamma_n': 5.0, 'epsilon_n': 0.05, 'epsilon_a': 0.001}),
    BASE.replace(law='normalised_nominal', plant={'cg_schedule': 'step', 'cg_t_start_s': 1.0},
                 mrac={'gamma_n': 20.0, 'epsilon_n': 0.02, 'adapt_filter_tau_s': 0.03,
                       'modification': 'e', 'sigma': 0.5}),
    BASE.replace(law='normalised_nominal', plant=dict(NOISE, seed=9),
                 mrac={'gamma_n': 10.0, 'noise_floor_k': 3.0, 'noise_window_s': 0.3}),
    BASE.replace(law='normalised', plant=dict(NOISE, seed=11),
                 mrac={'gamma_n': 5.0, 'epsilon_n': 0.05, 'adapt_filter_tau_s': 0.02,
                       'noise_floor_k': 2.0, 'epsilon_a': 0.0002}),
    BASE.replace(law='composite', plant=dict(NOISE, seed=13)),
    BASE.replace(law='composite', plant={'cg_schedule': 'step', 'cg_t_start_s': 1.0},
                 mrac={'gamma_n': 5.0, 'epsilon_n': 0.01, 'forget_time_s': 2.0}),
    BASE.replace(law='paper', mrac={'error_model': 'integral', 'epsilon': 0.0}),
    BASE.replace(law='normalised_nominal', plant=dict(NOISE, seed=15),
                 mrac={'error_model': 'integral', 'epsilon_n': 0.01}),
]
FIELDS = ('alpha', 'q', 'y_alpha', 'y_q', 'r', 'u_bl', 'u_ad', 'u', 'e_norm', 'in_deadzone',
          'projecting', 'K_r', 'dead_zone')
SERVO = {'servo_enabled': True}
BIG = {'amplitude_rad': 0.3, 'period_s': 0.5}  # edges the servo's rate limit cuts
#: Input delay (whole samples, fractions) and servo (rate limit on and off, position limit), with
#: c.g. motion, noise, other laws, MRAC off, and one scenario without either (it then takes the
#: chained path too, with the plain plant's numbers).
CHAINED = [
    BASE.replace(plant={'input_delay_s': 0.02}),
    BASE.replace(plant={'input_delay_s': 0.0137, 'cg_schedule': 'linear', 'cg_t_end_s': 2.0},
                 law='normalised', mrac={'gamma_n': 50.0, 'epsilon_n': 0.01}),
    BASE.replace(plant=dict(SERVO, input_delay_s=0.0004), reference=BIG),
    BASE.replace(plant=dict(SERVO, servo_rate_limit_rad_s=0.0, input_delay_s=0.0305),
                 reference=BIG, mrac={'epsilon': 0.0}),
    BASE.replace(plant={**SERVO, **NOISE, 'seed': 2, 'servo_limit_rad': 0.03,
                        'cg_schedule': 'step', 'cg_t_start_s': 1.0}, law='integral'),
    BASE.replace(plant=dict(SERVO, u_limit_rad=0.05, input_delay_s=0.01), reference=BIG,
                 mrac_enabled=False),
    BASE.replace(plant={'u_limit_rad': 0.02}),
    BASE.replace(plant=dict(SERVO, input_delay_s=0.0137, servo_limit_rad=0.03), reference=BIG,
                 law='normalised_nominal', mrac={'gamma_n': 20.0, 'epsilon_n': 0.02}),
    BASE.replace(plant=dict(SERVO, **NOISE, seed=4, input_delay_s=0.05), law='composite'),
    BASE.replace(plant={'input_delay_s': 0.0305, 'input_delay_on_s': 1.0}, law='composite'),
    BASE.replace(plant=dict(SERVO, input_delay_s=0.02, input_delay_on_s=0.7), reference=BIG),
]


#: Engage / disengage (Scenario.mrac_schedule): fades, gains kept or zeroed, at once, with
#: noise, input-aware and nominal-loop laws, beside scenarios without a schedule.
FADES = {'engage_time_s': 0.3, 'disengage_time_s': 0.2}
SCHEDULED = [
    BASE.replace(mrac_schedule=((0.55, False), (1.2, True)), mrac=FADES),
    BASE.replace(mrac_schedule=((0.55, False), (1.2, True)),
                 mrac=dict(FADES, engage_keep_gains=False)),
    BASE.replace(mrac_schedule=((0.3, False), (0.9, True), (1.5, False)),
                 mrac={'engage_time_s': 0.0, 'disengage_time_s': 0.0}),
    BASE.replace(law='composite', plant=dict(NOISE, seed=21), mrac=FADES,
                 mrac_schedule=((0.8, False), (1.3, True))),
    BASE.replace(law='composite', plant={'servo_enabled': True}, reference=BIG,
                 mrac_schedule=((0.75, False), (1.25, True)),
                 mrac={'engage_time_s': 0.1, 'disengage_time_s': 0.4,
                       'engage_keep_gains': False}),
    BASE.replace(law='normalised_nominal', plant=dict(NOISE, seed=23),
                 mrac=dict(FADES, gamma_n=5.0, epsilon_n=0.05),
                 mrac_schedule=((0.45, False), (1.05, True))),
    BASE.replace(law='composite', plant=dict(NOISE, seed=21), mrac=FADES),
    BASE,
]


@pytest.fixture(scope='module')
def mixed_batch():
    return run_batch(MIXED, record=True, window_s=0.5, chunk_steps=700)


@pytest.fixture(scope='module')
def single_runs():
    return [simulate(sc) for sc in MIXED]


def test_batched_equals_one_at_a_time_exactly(mixed_batch, single_runs):
    h = mixed_batch.history
    for i, (sc, res) in enumerate(zip(MIXED, single_runs)):
        for name in FIELDS:
            np.testing.assert_allclose(h[name][i], getattr(res, name), rtol=0, atol=0,
                                       err_msg=f'scenario {i} ({sc.law}), {name}')
        np.testing.assert_allclose(h['K_z0'][i], res.K_z[:, 0], rtol=0, atol=0)
        np.testing.assert_allclose(h['K_z1'][i], res.K_z[:, 1], rtol=0, atol=0)
    # the comparison is not vacuous: the laws adapted, projected and sat in the dead zone
    assert all(np.any(res.K_z != 0) for res in single_runs[:7])
    assert any(res.projecting.any() for res in single_runs)
    assert any(0 < res.in_deadzone.mean() < 1 for res in single_runs)


def test_batched_delay_and_servo_equal_one_at_a_time_exactly():
    res = run_batch(CHAINED, record=True, window_s=0.5, chunk_steps=600)
    h = res.history
    for i, sc in enumerate(CHAINED):
        run = simulate(sc)
        for name in FIELDS:
            np.testing.assert_allclose(h[name][i], getattr(run, name), rtol=0, atol=0,
                                       err_msg=f'scenario {i} ({sc.plant}), {name}')
        np.testing.assert_allclose(h['K_z0'][i], run.K_z[:, 0], rtol=0, atol=0)
        np.testing.assert_allclose(h['K_z1'][i], run.K_z[:, 1], rtol=0, atol=0)
    # not vacuous: the delay shifted the response, the rate and position limits acted
    plain = run_batch([BASE], record=True, window_s=0.5).history['alpha'][0]
    assert np.max(np.abs(h['alpha'][0] - plain)) > 1e-3
    rates = np.abs(np.diff(h['deflection'], axis=1)) / BASE.plant.dt_s
    R = CHAINED[2].plant.servo_rate_limit_rad_s
    assert np.max(rates[2]) == pytest.approx(R, rel=1e-12) and np.max(rates[3]) > 1.5 * R
    assert np.max(np.abs(h['deflection'][4])) == pytest.approx(0.03, rel=1e-3)
    assert not h['deflection'][[0, 1, 6]].any()
    # a delay switched on at 1 s: the run without delay until then, another one after
    free = run_batch([CHAINED[9].replace(plant={'input_delay_s': 0.0})], record=True,
                     window_s=0.5).history['alpha'][0]
    assert np.array_equal(h['alpha'][9][:1001], free[:1001])
    assert np.max(np.abs(h['alpha'][9][1001:] - free[1001:])) > 1e-3


def test_scheduled_engage_and_disengage_equal_one_at_a_time_exactly():
    h = run_batch(SCHEDULED, record=True, window_s=0.5, chunk_steps=500).history
    for i, sc in enumerate(SCHEDULED):
        run = simulate(sc)
        for name in FIELDS + ('engaged', 'K_u'):
            np.testing.assert_allclose(h[name][i], getattr(run, name), rtol=0, atol=0,
                                       err_msg=f'scenario {i} ({sc.law}), {name}')
        np.testing.assert_allclose(h['K_z0'][i], run.K_z[:, 0], rtol=0, atol=0)
    # not vacuous: each schedule disengaged (u_ad exactly 0 once faded out) and engaged again,
    # the fades lie between, and zeroed gains differ from kept ones
    for i, sc in enumerate(SCHEDULED[:6]):
        off = h['engaged'][i] == 0.0
        assert off.any() and h['engaged'][i][-1] == float(sc.mrac_schedule[-1][1])
        assert np.any(h['u_ad'][i][off] == 0.0) and np.any(h['u_ad'][i][~off] != 0.0)
    assert np.any(h['K_r'][0] != h['K_r'][1])
    assert not np.array_equal(h['alpha'][3], h['alpha'][6])  # the same run, unscheduled


def test_integral_gain_history_matches_the_law(mixed_batch):
    from cg_mrac.laws import make_law
    sc = MIXED[4]
    plant, ctrl = sc.plant.make_plant(), sc.baseline.make_controller()
    law = make_law(sc.law, sc.mrac)
    K_i = []
    for k in range(sc.n_steps):
        y = plant.measure()
        from cg_plant.reference import reference_value as rv
        r = rv(sc.reference, k * sc.plant.dt_ns)
        out = law.step(y, r, sc.plant.dt_s)
        K_i.append(out.K_i)
        plant.step(ctrl.step(y, r, sc.plant.dt_s).u_bl + out.u_ad)
    np.testing.assert_allclose(mixed_batch.history['K_i'][4], K_i, rtol=0, atol=0)
    assert np.max(np.abs(K_i)) > 1e-4


def test_window_statistics_are_the_histories_summed(mixed_batch):
    res = mixed_batch
    a = res.history['alpha']
    n, win = res.n_steps, res.window_steps
    assert res.sq_nominal.shape == (len(MIXED), -(-n // win))
    # no nominal / baseline index given: those sums are NaN, |e|^2 sums are real
    assert np.isnan(res.sq_nominal).all() and np.isnan(res.sq_baseline).all()
    e2 = res.history['e_norm'] ** 2
    for w in range(res.sq_e.shape[1]):
        sl = slice(w * win, min(n, (w + 1) * win))
        np.testing.assert_allclose(res.sq_e[:, w], e2[:, sl].sum(axis=1), rtol=1e-12)
        np.testing.assert_allclose(res.K_z[:, w, 0], res.history['K_z0'][:, sl.stop]
                                   if sl.stop < n else res.K_z[:, w, 0], rtol=1e-12)
    np.testing.assert_allclose(res.max_alpha, np.abs(a).max(axis=1), rtol=0)
    # the range of alpha - r per quarter window (the margin search's oscillation measure)
    err = a - res.history['r']
    quarter = (np.arange(n) % win) * 4 // win
    for w in range(res.sq_e.shape[1]):
        for j in range(4):
            sl = (np.arange(n) // win == w) & (quarter == j)
            np.testing.assert_array_equal(res.quarter_range()[:, w, j],
                                          np.ptp(err[:, sl], axis=1))
            np.testing.assert_array_equal(res.quarter_range('u')[:, w, j],
                                          np.ptp(res.history['u'][:, sl], axis=1))


def test_nominal_and_baseline_differences(single_runs):
    scs = [BASE.replace(mrac_enabled=False, plant={'cg_s_start': 0.0}),  # nominal
           BASE.replace(mrac_enabled=False), BASE]
    res = run_batch(scs, window_s=0.5, nominal_index=[0, 0, 0], baseline_index=[-1, -1, 1])
    nominal = simulate(scs[0])
    for i, run in ((1, simulate(scs[1])), (2, single_runs[0])):
        d = run.alpha - nominal.alpha
        rms = np.sqrt([np.mean(d[k:k + 500] ** 2) for k in range(0, len(d), 500)])
        np.testing.assert_allclose(res.window_rms('nominal')[i], rms, rtol=1e-9)
    assert np.all(res.window_rms('nominal')[0] == 0.0)
    assert np.isnan(res.sq_baseline[:2]).all() and np.all(res.sq_baseline[2] > 0)


def test_unstable_runs_are_frozen_not_overflowing():
    wild = BASE.replace(duration_s=6.0, reference={'amplitude_rad': 0.2},
                        mrac={'gamma_z': 1e6, 'gamma_r': 1e6, 'epsilon': 0.0, 'kz_max': 100.0,
                              'kr_max': 100.0})
    with np.errstate(all='raise'):
        res = run_batch([BASE.replace(duration_s=6.0), wild], window_s=1.0, chunk_steps=500)
    assert np.isnan(res.t_frozen_s[0]) and np.isfinite(res.t_frozen_s[1])
    assert res.max_alpha[1] == np.inf and np.isfinite(res.max_alpha[0])


def test_the_schedule_positions_are_the_plants():
    k = np.arange(0, 40000, 7)
    for ps in (PlantSettings(cg_schedule='linear', cg_s_start=0.2, cg_s_end=0.9,
                             cg_t_start_s=3.0, cg_t_end_s=31.0),
               PlantSettings(cg_schedule='step', cg_t_start_s=10.0),
               PlantSettings(cg_s_start=0.4)):
        sch = ps.schedule()
        assert schedule_positions(ps, k).tolist() == [sch.position(kk * ps.dt_s) for kk in k]


def test_batch_rejects_mixed_lengths_and_bad_indices():
    with pytest.raises(ValueError, match='the batch needs dt_s=0.001, n_steps=2000'):
        run_batch([BASE, BASE.replace(duration_s=3.0)])
    with pytest.raises(ValueError, match='nominal_index must hold 1 indices'):
        run_batch([BASE], nominal_index=[3])
    with pytest.raises(ValueError, match='at least one scenario'):
        run_batch([])
