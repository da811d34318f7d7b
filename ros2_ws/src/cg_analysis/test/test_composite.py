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

"""The composite law in closed loop: estimate, placed gains, noise floor, change, envelope."""
from cg_analysis.study_cases import Case
from cg_analysis.study_kernel import run_batch
from cg_mrac.design import delta_model, design_mrac, placement
from cg_mrac.estimator import estimator_constants
from cg_mrac.laws import law_settings
import numpy as np
import pytest

AMPLITUDES = (0.002, 0.005, 0.02, 0.05, 0.1, 0.2)
DT = 0.001


def _runs(law: str, cg: str, noise: float, duration: float, **extra):
    cases = [Case(law, *_own(law), a, cg, noise, duration, seed=7, extra=tuple(extra.items()))
             for a in AMPLITUDES]
    return run_batch([c.scenario() for c in cases], record=True, window_s=10.0).history


def _own(law):
    cfg = law_settings(law)
    return (cfg.gamma_n, cfg.epsilon_n) if law != 'paper' else (cfg.gamma_z, cfg.epsilon)


@pytest.fixture(scope='module')
def aft_clean():
    return _runs('composite', 'aft', 0.0, 100.0)


def test_the_noise_floor_is_zero_without_noise(aft_clean):
    """Issue 19 item 5: <= 1e-6 rad at every sample of the noise-free aft runs (0.002-0.2)."""
    h = aft_clean
    floor = h['dead_zone'] - law_settings('composite').epsilon_n * h['m']
    assert np.max(floor) <= 1e-6, np.max(floor, axis=1)


def test_the_noise_floor_sees_the_noise():
    h = _runs('composite', 'aft', 1.0, 30.0)
    floor = (h['dead_zone'] - law_settings('composite').epsilon_n * h['m'])[:, 10000:]
    # 5 sigma of the noise in the filtered P-bar norm: the same at every command size
    assert np.all(floor > 1e-4) and np.ptp(np.median(floor, axis=1)) < 0.2 * np.median(floor)


def test_the_previous_floor_was_not_zero_without_noise():
    """What the test above guards against: normalised_nominal's floor (issue 19, 3.3e-3 rad)."""
    h = _runs('normalised_nominal', 'aft', 0.0, 100.0)
    floor = h['dead_zone'] - law_settings('normalised_nominal').epsilon_n * h['m']
    assert np.max(floor) > 1e-3


def test_noise_free_the_estimate_is_the_aft_row_and_the_gains_are_placed(aft_clean):
    h = aft_clean
    a, b = delta_model(DT, 1.0)
    aft = (a[1, 0], a[1, 1], b[1])
    for name, true in zip(('a21_hat', 'a22_hat', 'b2_hat'), aft):
        np.testing.assert_allclose(h[name][:, -1], true, rtol=1e-6)
    th_a, th_q, th_u = placement(DT).gains(*aft)
    np.testing.assert_allclose(h['K_u'][:, -1], th_u, rtol=1e-3)
    # in the paper's z: theta_alpha alpha + theta_q q = -(K_z0 alpha + K_z1 (a11 alpha + a12 q))
    a11, a12 = design_mrac().T[1]
    kz1 = -th_q / a12
    np.testing.assert_allclose(h['K_z1'][:, -1], kz1, rtol=1e-3, atol=1e-6)
    np.testing.assert_allclose(h['K_z0'][:, -1], -th_a - kz1 * a11, rtol=1e-3)


def test_a_healthy_aircraft_is_left_alone():
    h = _runs('composite', 'forward', 0.0, 60.0)
    assert np.max(np.abs(h['u_ad'])) < 1e-12 * np.max(np.abs(h['u']))


def test_a_store_release_is_detected_and_relearnt():
    h = _runs('composite', 'step', 0.0, 160.0)
    k_rel = 100000  # the release at 100 s
    assert not h['change'][:, :k_rel].any()
    assert h['change'][:, k_rel:k_rel + 5000].any(axis=1).all()
    a, b = delta_model(DT, 1.0)  # what the forward-c.g. data leave after the change: < 1 %
    np.testing.assert_allclose(h['a21_hat'][:, -1], a[1, 0], rtol=1e-2)


def test_the_estimate_stays_in_the_envelope_under_an_unmodelled_delay():
    cfg = law_settings('composite')
    k = estimator_constants(DT, cfg.svf_bandwidth_rad_s, cfg.forget_time_s, cfg.change_time_s,
                            cfg.change_window_s, cfg.noise_window_s, cfg.estimate_margin)
    sc = Case('composite', *_own('composite'), 0.05, 'aft', 0.0, 100.0).scenario().replace(
        plant={'input_delay_s': 0.12})
    h = run_batch([sc], record=True, window_s=10.0).history
    for i, name in enumerate(('a21_hat', 'a22_hat', 'b2_hat')):
        assert np.all(h[name] >= k.lo[i] - 1e-12) and np.all(h[name] <= k.hi[i] + 1e-12)
    # the delay drags the fit out of the envelope (b2 low, a22 positive): the bound acted
    assert np.isclose(h['b2_hat'][0], k.lo[2]).any() or np.isclose(h['a22_hat'][0], k.hi[1]).any()
    assert np.max(np.abs(h['alpha'])) < 3 * 0.05
