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

"""The normalised_nominal law: nominal-loop reference, the input term in z2, scale invariance."""
from cg_baseline.controller import BaselineController
from cg_baseline.design import DEFAULT_K_I
from cg_mrac.design import design_mrac, nominal_loop
from cg_mrac.laws import law_settings, LAWS, make_law, NormalisedNominalMrac
from cg_mrac.settings import MracSettings
from cg_plant.admire import A_FWD, B_FWD
from cg_plant.plant import PitchPlant
from cg_plant.schedule import ConstantCg
from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

DESIGN = design_mrac()
DT = 0.001


def _square(k: int, amp: float = 0.05, period_steps: int = 2000) -> float:
    return amp if (k % period_steps) < period_steps // 2 else -amp


def _closed_loop(law, cg_s: float, n: int, noise: float = 0.0, seed: int = 0):
    """Plant, baseline and ``law`` in the simulator's order; yields (output, u applied)."""
    plant = PitchPlant(DT, ConstantCg(cg_s))
    baseline = BaselineController(k_i=DEFAULT_K_I)
    rng = np.random.default_rng(seed)
    u_prev = 0.0
    for k in range(n):
        y = plant.x + noise * rng.normal(0.0, 1.0, 2) * np.array([5e-4, 2e-3])
        r = _square(k)
        bl = baseline.step(y, r, DT)
        out = law.step(y, r, DT, u_prev)
        u_prev = plant.step(bl.u_bl + out.u_ad).u_applied
        yield out, plant, u_prev


def test_the_nominal_loop_is_the_healthy_closed_loop():
    """The NominalLoop advances exactly as PitchPlant + BaselineController at forward c.g."""
    loop = nominal_loop(DT)
    plant = PitchPlant(DT, ConstantCg(0.0))
    baseline = BaselineController(k_i=DEFAULT_K_I)
    s = np.zeros(6)
    u_prev = 0.0
    a11, a12, b1 = A_FWD[0, 0], A_FWD[0, 1], B_FWD[0, 0]
    worst = 0.0
    for k in range(6000):
        x = plant.x.copy()
        z_m = loop.G @ s
        worst = max(worst, abs(z_m[0] - x[0]),
                    abs(z_m[1] - (a11 * x[0] + a12 * x[1] + b1 * u_prev)))
        r = _square(k)
        u_prev = plant.step(baseline.step(x, r, DT).u_bl).u_applied
        s = loop.M @ s + loop.b * r
    assert worst <= 1e-12
    assert np.max(np.abs(s[:2])) > 0.01  # it moved


def test_a_healthy_aircraft_never_leaves_the_dead_zone():
    """Forward c.g., no noise: e = 0 to rounding, so the gains stay exactly zero."""
    law = make_law('normalised_nominal', law_settings('normalised_nominal', epsilon_n=0.0,
                                                      epsilon_a=1e-9))
    worst = 0.0
    for out, _, _ in _closed_loop(law, 0.0, 6000):
        worst = max(worst, out.e_norm)
        assert out.in_deadzone and out.u_ad == 0.0
    assert worst <= 1e-12
    assert np.array_equal(law.state.K_z, np.zeros(2)) and law.state.K_r == 0.0


def test_z2_carries_the_force_term_of_the_previous_input():
    law = NormalisedNominalMrac(MracSettings(), DESIGN)
    x, u_prev = np.array([0.02, -0.01]), 0.03
    out = law.step(x, 0.0, DT, u_prev)  # the nominal loop starts at rest: z_m = 0
    z = DESIGN.T @ x + np.array([0.0, DESIGN.b_force * u_prev])
    np.testing.assert_allclose(out.e, z, rtol=1e-15)
    assert DESIGN.b_force == B_FWD[0, 0] != 0.0
    plain = make_law('normalised', MracSettings(), DESIGN).step(x, 0.0, DT, u_prev)
    np.testing.assert_allclose(plain.e, DESIGN.T @ x, rtol=1e-15)  # other laws ignore it


def test_aft_cg_adapts_and_reduces_the_error():
    law = make_law('normalised_nominal')
    errs = [out.e_norm for out, _, _ in _closed_loop(law, 1.0, 40000)]
    assert np.linalg.norm(law.state.K_z) > 0.1
    first = np.sqrt(np.mean(np.square(errs[:4000])))
    last = np.sqrt(np.mean(np.square(errs[-4000:])))
    assert last < first / 3


def test_its_own_tuning_is_where_it_starts():
    cfg = law_settings('normalised_nominal')
    assert (cfg.gamma_n, cfg.epsilon_n, cfg.adapt_filter_tau_s, cfg.noise_floor_k,
            cfg.modification, cfg.sigma) == (3.0, 0.05, 0.03, 5.0, 'e', 0.5)
    assert make_law('normalised_nominal').settings == cfg
    assert law_settings('normalised_nominal', gamma_n=7.0).gamma_n == 7.0
    assert law_settings('paper') == MracSettings()
    assert all(set(cls.tuning) <= set(MracSettings.__dataclass_fields__) for cls in LAWS.values())


@settings(max_examples=15, deadline=None)
@given(scale=st.floats(1e-2, 1e2), noise=st.sampled_from([0.0, 1.0]))
def test_normalised_nominal_is_scale_invariant(scale, noise):
    """Inputs, u_prev, m0 and the absolute dead zone scaled by c: same gains, u_ad times c."""
    base = law_settings('normalised_nominal')
    a = make_law('normalised_nominal', base, DESIGN)
    b = make_law('normalised_nominal', law_settings(
        'normalised_nominal', m0=base.m0 * scale, epsilon_a=base.epsilon_a * scale), DESIGN)
    rng = np.random.default_rng(4)
    for k in range(3000):
        x = rng.normal(0, 0.01, 2) + noise * rng.normal(0, 1e-3, 2)
        r = _square(k, 0.01, 1000)
        u_prev = rng.normal(0, 0.01)
        oa, ob = a.step(x, r, DT, u_prev), b.step(scale * x, scale * r, DT, scale * u_prev)
        assert oa.in_deadzone == ob.in_deadzone
        assert ob.u_ad == pytest.approx(scale * oa.u_ad, rel=1e-8, abs=1e-13 * scale)
    assert not oa.in_deadzone or np.linalg.norm(a.state.K_z) > 0  # it adapted
    np.testing.assert_allclose(b.state.K_z, a.state.K_z, rtol=1e-8, atol=1e-13)
    assert b.state.K_r == pytest.approx(a.state.K_r, rel=1e-8, abs=1e-13)
