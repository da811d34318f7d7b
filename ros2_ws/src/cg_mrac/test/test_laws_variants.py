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

"""The law variants: structure, normalisation, integral feedback, modifications, bounds, errors."""
from dataclasses import fields

from cg_baseline.controller import BaselineController
from cg_baseline.design import design_baseline
from cg_common.errors import ParameterError
from cg_common.settings import with_changes
from cg_mrac.design import design_mrac
from cg_mrac.laws import (AlphaOnlyMrac, IntegralMrac, law_settings, LAWS, make_law,
                          NormalisedAlphaOnlyMrac, NormalisedMrac, PaperMrac)
from cg_mrac.projection import euler_step
from cg_mrac.settings import MracSettings
from cg_plant.admire import A_AFT, B_AFT
from cg_plant.plant import zoh
from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

DESIGN = design_mrac()


def _original_paper_step(state, cfg, x, r, dt):
    """Step the paper law exactly as first committed (reference for the bit-for-bit check)."""
    K_z, K_r, z_m = state
    d = DESIGN
    z = d.T @ x
    e = z - z_m
    e_norm = float(np.sqrt(e @ e))
    u_ad = float(-(K_z @ z) + K_r * r)
    if e_norm > cfg.epsilon:
        s_e = float(e @ d.PB) * d.sgn_lambda
        K_z, _ = euler_step(K_z, cfg.gamma_z * s_e * z, dt, cfg.kz_max, cfg.eps_p)
        K_r_v, _ = euler_step(np.array([K_r]), np.array([-cfg.gamma_r * s_e * r]), dt,
                              cfg.kr_max, cfg.eps_p)
        K_r = float(K_r_v[0])
    Ad, Bd = _REF_ZOH
    return (K_z, K_r, Ad @ z_m + Bd[:, 0] * r), u_ad


_REF_ZOH = zoh(DESIGN.A_m, DESIGN.B_m, 0.001)


def test_paper_law_is_the_original_to_rounding():
    """The paper law against its first committed arithmetic (matrix products, so BLAS rounding)."""
    cfg = MracSettings(gamma_z=300.0, gamma_r=200.0, epsilon=0.004, kz_max=0.3, kr_max=0.1)
    law = PaperMrac(cfg, DESIGN)
    rng = np.random.default_rng(1)
    ref = (np.zeros(2), 0.0, np.zeros(2))
    for k in range(2000):
        x = rng.normal(0, 0.05, 2)
        r = 0.05 if (k // 500) % 2 == 0 else -0.05
        out = law.step(x, r, 0.001)
        ref, u_ref = _original_paper_step(ref, cfg, x, r, 0.001)
        assert out.u_ad == pytest.approx(u_ref, rel=1e-12, abs=1e-15)
        np.testing.assert_allclose(law.state.K_z, ref[0], rtol=1e-12, atol=1e-15)
        assert law.state.K_r == pytest.approx(ref[1], rel=1e-12, abs=1e-15)
        np.testing.assert_allclose(law.state.z_m, ref[2], rtol=1e-12, atol=1e-15)
    assert np.linalg.norm(law.state.K_z) > 0.01  # it did adapt


def test_registry_names_classes_and_structures():
    assert set(LAWS) == {'paper', 'alpha_only', 'integral', 'normalised', 'normalised_alpha',
                         'normalised_integral', 'normalised_nominal', 'composite'}
    for name, cls in LAWS.items():
        law = make_law(name)
        assert isinstance(law, cls) and law.name == name
        assert cls.normalised == (name.startswith('normalised') or name == 'composite')


def _drive(law, n=4000, amp=0.05, seed=0, dt=0.001):
    """Step ``law`` on a synthetic signal; yields (output, measurement, r) after each step."""
    rng = np.random.default_rng(seed)
    for k in range(n):
        x = amp * np.array([np.sin(0.01 * k), 2.0 * np.cos(0.013 * k)]) + rng.normal(0, amp / 5, 2)
        r = amp if (k // 700) % 2 == 0 else -amp
        yield law.step(x, r, dt), x, r


@pytest.mark.parametrize('cls', [AlphaOnlyMrac, NormalisedAlphaOnlyMrac])
def test_alpha_only_adapts_k_alpha_only(cls):
    law = cls(MracSettings(epsilon=0.0, epsilon_n=0.0, gamma_z=500.0, gamma_n=20.0), DESIGN)
    for out, x, r in _drive(law):
        assert out.K_z[1] == 0.0 and out.K_r == 0.0 and out.K_i == 0.0
        assert out.u_ad == pytest.approx(-out.K_z[0] * x[0], abs=1e-15)
    assert abs(law.state.K_z[0]) > 1e-3


def test_integral_law_replaces_feedforward_by_integral_feedback():
    law = IntegralMrac(MracSettings(epsilon=0.0, gamma_z=200.0, gamma_i=5000.0), DESIGN)
    x_i = 0.0
    for out, x, r in _drive(law, n=2000):
        assert out.K_r == 0.0
        z = DESIGN.T @ x
        assert out.u_ad == pytest.approx(-(out.K_z @ z) - out.K_i * x_i, rel=1e-12, abs=1e-15)
        x_i += 0.001 * (x[0] - r)
        assert law.state.x_i == pytest.approx(x_i, rel=1e-12, abs=1e-15)
    assert abs(law.state.K_i) > 1e-4
    law.reset_gains()
    assert law.state.K_i == 0.0 and law.state.x_i == pytest.approx(x_i)


def test_normalised_update_is_the_lyapunov_rate_divided_by_m_squared():
    cfg = MracSettings(gamma_n=3.0, epsilon_n=0.0, m0=0.01, kz_max=10, kr_max=10)
    law = NormalisedMrac(cfg, DESIGN)
    x, r, dt = np.array([0.03, 0.01]), 0.05, 1e-3
    z = DESIGN.T @ x
    s_e = float(z @ DESIGN.PB)  # z_m = 0 at the first step
    m2 = 0.01 ** 2 + z @ z + r ** 2
    out = law.step(x, r, dt)
    assert out.m == pytest.approx(np.sqrt(m2), rel=1e-14)
    np.testing.assert_allclose(law.state.K_z, dt * 3.0 * s_e * z / m2, rtol=1e-12)
    assert law.state.K_r == pytest.approx(-dt * 3.0 * s_e * r / m2, rel=1e-12)


@settings(max_examples=15, deadline=None)
@given(scale=st.floats(1e-2, 1e2),
       law_name=st.sampled_from(['normalised', 'normalised_alpha', 'normalised_integral']))
def test_normalised_laws_are_scale_invariant(scale, law_name):
    """Inputs and m0 scaled by c: the same gains and dead-zone decisions, u_ad scaled by c."""
    cfg = MracSettings(gamma_n=5.0, epsilon_n=0.3, m0=0.002)
    a = make_law(law_name, cfg, DESIGN)
    b = make_law(law_name, MracSettings(gamma_n=5.0, epsilon_n=0.3, m0=0.002 * scale), DESIGN)
    rng = np.random.default_rng(3)
    for k in range(300):
        x = rng.normal(0, 0.01, 2)
        r = 0.01 if (k // 100) % 2 == 0 else -0.01
        oa, ob = a.step(x, r, 0.002), b.step(scale * x, scale * r, 0.002)
        assert oa.in_deadzone == ob.in_deadzone
        assert ob.u_ad == pytest.approx(scale * oa.u_ad, rel=1e-9, abs=1e-14 * scale)
    np.testing.assert_allclose(b.state.K_z, a.state.K_z, rtol=1e-9, atol=1e-14)
    assert b.state.K_r == pytest.approx(a.state.K_r, rel=1e-9, abs=1e-14)


@pytest.mark.parametrize('name', sorted(LAWS))
def test_no_adaptation_inside_any_dead_zone(name):
    # the composite law's gains follow its estimate everywhere: gamma_c 0 leaves the dead zone
    law = make_law(name, law_settings(name, epsilon=10.0, epsilon_n=10.0, modification='sigma',
                                      sigma=1.0, gamma_c=0.0), DESIGN)
    for out, _, _ in _drive(law, n=500):
        assert out.in_deadzone
    st_ = law.state
    assert np.array_equal(st_.K_z, np.zeros(2)) and st_.K_r == 0.0 and st_.K_i == 0.0


def test_normalised_dead_zone_is_on_the_relative_error():
    law = NormalisedMrac(MracSettings(epsilon_n=0.5, m0=1e-6), DESIGN)
    out = law.step([0.0, 0.0], 1.0, 0.001)  # e = 0 (z = z_m = 0): inside
    assert out.in_deadzone
    law.reset()
    out = law.step([0.001, 0.0], 0.0, 0.001)  # |e| = |z| = m: |e|/m ~ 1 > 0.5
    assert not out.in_deadzone and out.e_norm / out.m == pytest.approx(1.0, rel=1e-6)


@pytest.mark.parametrize('kind', ['sigma', 'e'])
def test_modifications_add_leakage_towards_zero(kind):
    cfg = MracSettings(epsilon=0.0, gamma_z=10.0, gamma_r=10.0, modification=kind, sigma=2.0,
                       kz_max=10, kr_max=10)
    law = PaperMrac(cfg, DESIGN)
    law.state = law.state.__class__(K_z=np.array([0.4, -0.2]), K_r=0.3, z_m=np.zeros(2))
    x, r, dt = np.array([0.02, -0.01]), 0.03, 1e-3
    z = DESIGN.T @ x
    s_e = float(z @ DESIGN.PB)
    leak = 10.0 * 2.0 * (1.0 if kind == 'sigma' else abs(s_e))
    law.step(x, r, dt)
    K0 = np.array([0.4, -0.2])
    np.testing.assert_allclose(law.state.K_z, K0 + dt * (10.0 * s_e * z - leak * K0), rtol=1e-12)
    assert law.state.K_r == pytest.approx(0.3 + dt * (-10.0 * s_e * r - leak * 0.3), rel=1e-12)


def test_sigma_modification_bounds_the_drift_of_a_persistent_bias():
    """A constant error outside the dead zone drives the plain law to its bound, not sigma-mod."""
    plain = PaperMrac(MracSettings(epsilon=0.0, gamma_z=300.0, gamma_r=300.0), DESIGN)
    leaky = PaperMrac(MracSettings(epsilon=0.0, gamma_z=300.0, gamma_r=300.0,
                                   modification='sigma', sigma=0.05), DESIGN)
    for law in (plain, leaky):
        for _ in range(5000):
            law.state = law.state.__class__(K_z=law.state.K_z, K_r=law.state.K_r,
                                            z_m=np.zeros(2))
            law.step([0.05, 0.05], 0.05, 0.001)  # e = z: the same biased error every sample
    assert np.linalg.norm(plain.state.K_z) == pytest.approx(1.0, rel=1e-6)
    assert np.linalg.norm(leaky.state.K_z) < 0.2


@pytest.mark.parametrize('name', ['normalised'])
def test_gains_reach_model_matching_values_in_the_matched_case(name):
    """
    Aft c.g. with B's force row zeroed satisfies the matching conditions.

    The residual A_z - B_z K_z - A_m at the adapted gains falls to a tenth of its initial value.
    """
    bl = design_baseline()
    cfg = MracSettings(gamma_z=400.0, gamma_r=400.0, gamma_n=30.0, epsilon=0.0, epsilon_n=0.0,
                       kz_max=5, kr_max=5, m0=0.001)
    law = make_law(name, cfg, DESIGN)
    ctrl = BaselineController(bl, k_i=0.0)
    B = B_AFT.copy()
    B[0, 0] = 0.0
    dt = 0.004
    Ad, Bd = zoh(A_AFT, B, dt)
    x = np.zeros(2)
    d = law.design
    A_z, B_z = d.T @ (A_AFT - B @ bl.K) @ np.linalg.inv(d.T), d.T @ B
    before = np.max(np.abs(A_z[1] - d.A_m[1]))  # residual at K_z = 0
    for k in range(int(100 / dt)):
        t = k * dt
        r = 0.05 * (1 if (t % 20) < 10 else -1) + 0.03 * np.sin(1.3 * t)
        u = ctrl.step(x, r, dt).u_bl + law.step(x, r, dt).u_ad
        x = Ad @ x + Bd[:, 0] * u
    residual = A_z[1] - B_z[1, 0] * law.state.K_z - d.A_m[1]
    assert np.max(np.abs(residual)) < 0.1 * before


@settings(max_examples=40, deadline=None)
@given(name=st.sampled_from(sorted(LAWS)), gamma=st.floats(1.0, 1e5),
       bound=st.floats(1e-3, 2.0), mod=st.sampled_from(['none', 'sigma', 'e']),
       seed=st.integers(0, 1000))
def test_projection_bounds_never_exceeded(name, gamma, bound, mod, seed):
    cfg = MracSettings(gamma_z=gamma, gamma_r=gamma, gamma_i=gamma, gamma_n=gamma / 100,
                       epsilon=0.0, epsilon_n=0.0, kz_max=bound, kr_max=bound, ki_max=bound,
                       modification=mod, sigma=0.1)
    law = make_law(name, with_changes(law_settings(name), **{
        f.name: getattr(cfg, f.name) for f in fields(cfg) if f.name != 'error_model'}), DESIGN)
    rng = np.random.default_rng(seed)
    for _ in range(200):
        law.step(rng.normal(0, 0.3, 2), float(rng.normal(0, 0.3)), 0.01)
        s = law.state
        assert np.linalg.norm(s.K_z) <= bound * (1 + 1e-12)
        assert abs(s.K_r) <= bound * (1 + 1e-12) and abs(s.K_i) <= bound * (1 + 1e-12)
        assert abs(s.K_u) <= law.settings.ku_max * (1 + 1e-12)


@pytest.mark.parametrize('change, match', [
    ({'modification': 'leaky'}, "modification must be one of \\['none', 'sigma', 'e'\\]"),
    ({'sigma': -0.1}, 'sigma must be >= 0.0'),
    ({'m0': 0.0}, 'm0 must be > 0.0'),
    ({'epsilon_n': -1.0}, 'epsilon_n must be >= 0.0'),
    ({'gamma_n': float('inf')}, 'gamma_n must be finite'),
    ({'ki_max': 0.0}, 'ki_max must be > 0.0'),
    ({'gamma_i': 'fast'}, 'gamma_i must be a real number'),
])
def test_bad_variant_settings_are_rejected(change, match):
    law = make_law('normalised_integral')
    before = law.settings
    with pytest.raises(ParameterError, match=match):
        law.update_settings(**change)
    assert law.settings is before


@pytest.mark.parametrize('name,tau', [(n, 0.0) for n in sorted(LAWS) if not LAWS[n].composite]
                         + [('normalised', 0.02)])
def test_the_output_carries_the_gains_and_dead_zone_the_law_applies(name, tau):
    """gain_z, gain_r, dead_zone: the law's own gains, and the level its dead-zone test uses."""
    cfg = MracSettings(gamma_z=300.0, gamma_r=200.0, gamma_i=400.0, epsilon=0.05, gamma_n=5.0,
                       epsilon_n=0.5, m0=0.002, adapt_filter_tau_s=tau)
    law = make_law(name, cfg, DESIGN)
    gain = 5.0 if law.normalised else 300.0
    gain_r = (5.0 if law.normalised else 200.0) if law.uses_kr else 0.0
    inside = []
    for out, _, _ in _drive(law, n=3000):
        assert (out.gain_z, out.gain_r) == (gain, gain_r)
        assert out.dead_zone == (0.5 * out.m if law.normalised else 0.05)
        # |e| against the level the figures draw (unfiltered e only; rounding at the edge aside)
        if tau == 0.0 and abs(out.e_norm - out.dead_zone) > 1e-12 * out.dead_zone:
            assert out.in_deadzone == (out.e_norm <= out.dead_zone)
        inside.append(out.in_deadzone)
    assert 0.0 < np.mean(inside) < 1.0  # both sides of the dead zone were visited


@pytest.mark.parametrize('name,zeroed', [('paper', ('K_z', 'K_r')), ('alpha_only', ('K_z',)),
                                         ('integral', ('K_z', 'K_i')),
                                         ('normalised_integral', ('K_z', 'K_i'))])
def test_reset_gains_names_what_it_zeroed(name, zeroed):
    law = make_law(name, MracSettings(epsilon=0.0, epsilon_n=0.0), DESIGN)
    for _ in _drive(law, n=500):
        pass
    assert law.gain_names == zeroed
    assert law.reset_gains() == zeroed
    st_ = law.state
    assert np.array_equal(st_.K_z, np.zeros(2)) and st_.K_r == 0.0 and st_.K_i == 0.0
