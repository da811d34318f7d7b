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
Check the Lyapunov design against the loop that flies: is u_ad -> s SPR.

A Lyapunov law adapting on s = e^T P B has V_dot = -1/2 e^T Q e in the matched case only if the
transfer H(s) from u_ad to s in the real error system is strictly positive real (the
Kalman-Yakubovich-Popov lemma; Lavretsky & Wise 2013, ch. 9-10). The real error system here is
the forward-c.g. plant (force term b1 included) with the baseline's LQ gains and integral,
built below from cg_plant and cg_baseline alone; s is what each law computes, with the weights
read from the law object itself (its P, or P-bar for error_model integral). The 2-state design
ignores the baseline integral and is not SPR (the 'paper' rows); the integrator-aware one is.
"""
from cg_baseline.design import DEFAULT_K_I, design_baseline
from cg_mrac.laws import law_settings, LAWS, make_law
from cg_plant.admire import A_FWD, B_FWD
import numpy as np
import pytest

W = np.geomspace(1e-3, 1e3, 6001)  # rad/s


def _true_loop(force_row: bool = True):
    """
    Return (A, B, K) of [alpha, q, I] around the nominal, input u_ad (plant + baseline).

    ``force_row=False`` zeroes B's force row, as the design model does.
    """
    bl = design_baseline()
    A0 = np.array(A_FWD, dtype=float)
    b = np.array(B_FWD, dtype=float)[:, 0]
    if not force_row:
        b = np.array([0.0, b[1]])
    K = bl.K[0]
    A = np.zeros((3, 3))
    A[:2, :2] = A0 - np.outer(b, K)
    A[:2, 2] = -b * DEFAULT_K_I  # u_bl = -K x - k_i I (+ F r, y_ref: not a function of u_ad)
    A[2, 0] = 1.0  # I_dot = alpha - y_ref
    return A, np.concatenate([b, [0.0]]), K


def _signal(name: str, error_model: str):
    """(C, D): s = C [d alpha, d q, d I] + D u_ad, as law ``name`` computes s."""
    law = make_law(name, law_settings(name, error_model=error_model))
    core = law.core
    T10, T11 = core.T10, core.T11
    _, _, K = _true_loop()
    # the law's first two error entries, as linear functions of the deviations and u_ad
    e1 = np.array([1.0, 0.0, 0.0])
    if core.integral and law.nominal_reference:  # x coordinates: e_q = q - q_nominal
        e2, d2 = np.array([0.0, 1.0, 0.0]), 0.0
    else:  # z2 of the design model, plus b1 u_prev for the input-aware laws
        e2, d2 = np.array([T10, T11, 0.0]), 0.0
        if law.uses_input:  # u - u_nominal = -K dx - k_i dI + u_ad
            b1 = core.b_force
            e2 = e2 + b1 * np.array([-K[0], -K[1], -DEFAULT_K_I])
            d2 = b1
    if core.integral:
        w = np.array(core.PBbar)
        C = w[0] * e1 + w[1] * e2 + w[2] * np.array([0.0, 0.0, 1.0])
    else:
        w = np.array([core.PB0, core.PB1])
        C = w[0] * e1 + w[1] * e2
    return C * core.sgn, w[1] * d2 * core.sgn


def min_real_part(name: str, error_model: str,
                  force_row: bool = True) -> tuple[float, float, float]:
    """Return (min over W of Re H(jw), where, lim w^2 Re H of the strictly proper part)."""
    A, B, _ = _true_loop(force_row)
    C, D = _signal(name, error_model)
    re = np.array([(C @ np.linalg.solve(1j * w * np.eye(3) - A, B)).real + D for w in W])
    i = int(np.argmin(re))
    return float(re[i]), float(W[i]), float(-(C @ A @ B))


@pytest.mark.parametrize('name', sorted(LAWS))
def test_every_law_is_spr_with_the_integrator_aware_error(name):
    lo, w, tail = min_real_part(name, 'integral')
    assert lo > 0.0, f'{name}: Re H = {lo:.3g} at {w:.3g} rad/s'
    assert tail > 0.0, f'{name}: lim w^2 Re H = {tail:.3g} (not strictly positive real)'


@pytest.mark.parametrize('name', sorted(n for n in LAWS if not LAWS[n].composite))
def test_the_2_state_design_is_not_spr_in_the_loop_with_the_integral(name):
    """The gap the issue found (issue 19): the paper's error ignores the baseline integral."""
    lo, w, _ = min_real_part(name, 'paper')
    assert lo < -0.1 and 0.3 < w < 1.0, (lo, w)


def test_the_numbers_the_docs_quote():
    # docs/adaptive-laws.md, SPR table: the design model's loop, then the loop that flies
    lo, w, _ = min_real_part('paper', 'paper', force_row=False)
    assert lo == pytest.approx(-0.194, abs=5e-4) and w == pytest.approx(0.56, abs=0.01)
    lo, w, _ = min_real_part('paper', 'paper')
    assert lo == pytest.approx(-0.127, abs=5e-4) and w == pytest.approx(0.50, abs=0.01)
    lo, w, _ = min_real_part('normalised_nominal', 'paper')
    assert lo == pytest.approx(-0.191, abs=5e-4) and w == pytest.approx(0.56, abs=0.01)
    lo, w, _ = min_real_part('composite', 'integral')
    assert lo > 0.0
