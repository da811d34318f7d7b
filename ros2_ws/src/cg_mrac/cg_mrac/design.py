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
MRAC design quantities in z = T x = [alpha, alpha_dot] coordinates (the paper, section 2).

With the design model (A, B0) (force row of B zeroed), alpha_dot = a11 alpha + a12 q, so
T = [[1, 0], [a11, a12]]. The reference model is the nominal closed loop in z coordinates,
A_m = T (A - B0 K) T^-1, B_m = T B0 F, and B_z = T B0 = [0, b2_z]^T is the input direction.
P solves the Lyapunov equation A_m^T P + P A_m = -Q_lyap.
``b_force`` is the force coefficient b1 the design model leaves out (B_fwd[0]): the true
alpha_dot is a11 alpha + a12 q + b1 u, which the input-aware laws use (cg_mrac.laws).

The baseline integrates alpha - y_ref, so the model-following error of the loop that flies has a
third state, e_I = int e_alpha dt (``error_model``): ``ErrorModel`` holds its matrices
(A-bar, B-bar) and the Lyapunov P-bar each law with ``error_model = integral`` adapts on
(docs/adaptive-laws.md, "The error model"). ``delta_model`` and ``Placement`` give the composite
law its certainty-equivalent gains: the gains that put the poles of the loop with an estimated
moment row where the nominal loop has them.
"""
from __future__ import annotations

from dataclasses import dataclass

from cg_baseline.design import BaselineDesign, DEFAULT_K_I, design_baseline
from cg_common.validation import as_finite_array
from cg_plant.admire import A_FWD, B_FWD, pitch_model
from cg_plant.plant import zoh
import numpy as np
import scipy.linalg

__all__ = ['ErrorModel', 'MracDesign', 'NominalLoop', 'Placement', 'delta_model', 'design_mrac',
           'error_model', 'nominal_loop', 'placement']


@dataclass(frozen=True)
class MracDesign:
    """
    Matrices of the MRAC design (all in z coordinates except T).

    Attributes
    ----------
    T : (2, 2) z = T x.
    A_m, B_m : (2, 2), (2, 1) reference model z_m_dot = A_m z_m + B_m r.
    B_z : (2, 1) nominal input direction T B0 (B~0 in the paper).
    P : (2, 2) Lyapunov solution, symmetric positive definite.
    Q_lyap : (2, 2) the Q used for P.
    sgn_lambda : sign of the unknown input effectiveness (+1: the elevator keeps its sign).
    b_force : force coefficient b1 of the forward-c.g. B (1/s), the entry B0 zeroes.

    """

    T: np.ndarray
    A_m: np.ndarray
    B_m: np.ndarray
    B_z: np.ndarray
    P: np.ndarray
    Q_lyap: np.ndarray
    sgn_lambda: float = 1.0
    b_force: float = 0.0

    @property
    def PB(self) -> np.ndarray:
        """P B_z as a flat (2,) vector: e^T P B_z is the scalar that drives every update."""
        return (self.P @ self.B_z)[:, 0]


def design_mrac(baseline: BaselineDesign | None = None, q_lyap=None) -> MracDesign:
    """Build T, the reference model and P from a baseline design; ``q_lyap`` defaults to I."""
    bl = baseline if baseline is not None else design_baseline()
    Q = np.eye(2) if q_lyap is None else as_finite_array('q_lyap', q_lyap, (2, 2))
    if not scipy.linalg.issymmetric(Q, rtol=1e-12) or np.min(np.linalg.eigvalsh(Q)) <= 0:
        raise ValueError(f'q_lyap must be symmetric positive definite; found {Q.tolist()}')
    T = np.array([[1.0, 0.0], [bl.A[0, 0], bl.A[0, 1]]])
    T_inv = np.linalg.inv(T)
    A_m = T @ bl.A_cl @ T_inv
    B_m = T @ bl.B_cl
    B_z = T @ bl.B0
    P = scipy.linalg.solve_continuous_lyapunov(A_m.T, -Q)
    P = 0.5 * (P + P.T)
    return MracDesign(T=T, A_m=A_m, B_m=B_m, B_z=B_z, P=P, Q_lyap=Q, sgn_lambda=1.0,
                      b_force=float(B_FWD[0, 0]))


@dataclass(frozen=True)
class NominalLoop:
    """
    The nominal closed loop as one discrete linear system (the reference of some laws).

    Forward-c.g. plant with its force term, baseline with its integral (cg_mrac.laws).

    State s (6,) = [alpha, q, integral, x_ref (2,), u of the previous sample]; per sample
    s <- M s + b r, and z_m = G s = [alpha, a11 alpha + a12 q + b1 u_prev] in z coordinates.
    It is the sequence of ``BaselineController.step`` and ``PitchPlant.step`` at forward c.g.
    without noise, so a healthy aircraft follows it exactly.
    """

    M: np.ndarray
    b: np.ndarray
    G: np.ndarray


def nominal_loop(dt_s: float, baseline: BaselineDesign | None = None,
                 k_i: float = DEFAULT_K_I) -> NominalLoop:
    """Build the nominal closed loop sampled at ``dt_s`` (s) with integral gain ``k_i``."""
    bl = baseline if baseline is not None else design_baseline()
    Ad, Bd = zoh(np.array(A_FWD, dtype=float), np.array(B_FWD, dtype=float), dt_s)
    Ar, Br = zoh(bl.A_cl, bl.B_cl, dt_s)
    K0, K1 = float(bl.K[0, 0]), float(bl.K[0, 1])
    c = np.array([-K0, -K1, -k_i, 0.0, 0.0, 0.0])  # u = c s + F r
    M = np.zeros((6, 6))
    b = np.zeros(6)
    M[0:2, 0:2] = Ad
    M[0:2, :] += np.outer(Bd[:, 0], c)
    b[0:2] = Bd[:, 0] * bl.F
    M[2, 2] = 1.0
    M[2, 0] += dt_s
    M[2, 3] -= dt_s * float(bl.C[0, 0])
    M[2, 4] -= dt_s * float(bl.C[0, 1])
    M[3:5, 3:5] = Ar
    b[3:5] = Br[:, 0]
    M[5, :] = c
    b[5] = bl.F
    a11, a12, b1 = float(A_FWD[0, 0]), float(A_FWD[0, 1]), float(B_FWD[0, 0])
    G = np.array([[1.0, 0.0, 0.0, 0.0, 0.0, 0.0], [a11, a12, 0.0, 0.0, 0.0, b1]])
    return NominalLoop(M=M, b=b, G=G)


@dataclass(frozen=True)
class ErrorModel:
    """
    The model-following error with the baseline's integral: e-bar = [e_1, e_2, e_I].

    ``coords`` 'z': e_1, e_2 = z - z_m with the paper's reference model (A_m, B0); 'x':
    e_1, e_2 = [alpha, q] - the nominal loop's (forward-c.g. plant with its force term b1).
    e_I = int e_1 dt is the baseline integral minus the nominal loop's (in 'z' the reference
    model has none, so e_I is the baseline integral itself). With u_ad as input and the
    uncertainty matched, e-bar_dot = A_bar e-bar + B_bar lambda (u_ad - u_ad*).

    Attributes
    ----------
    coords : 'z' or 'x'.
    A_bar : (3, 3), Hurwitz (the nominal loop with its integral).
    B_bar : (3,) input direction of u_ad.
    P_bar : (3, 3) solves A_bar^T P_bar + P_bar A_bar = -Q_bar, symmetric positive definite.
    Q_bar : (3, 3) identity in z coordinates (the 2-state design's Q_lyap = I, extended by 1
        for e_I); in 'x' the same quadratic form through z = T x.
    PB : (3,) P_bar B_bar: s = e-bar^T P_bar B_bar is the adaptation signal.

    """

    coords: str
    A_bar: np.ndarray
    B_bar: np.ndarray
    P_bar: np.ndarray
    Q_bar: np.ndarray

    @property
    def PB(self) -> np.ndarray:
        """P_bar B_bar, shape (3,)."""
        return self.P_bar @ self.B_bar


def error_model(coords: str = 'x', baseline: BaselineDesign | None = None,
                k_i: float = DEFAULT_K_I) -> ErrorModel:
    """
    Build the integrator-aware error model in ``coords`` ('z' or 'x').

    The baseline (default ``design_baseline()``) with integral gain ``k_i`` (rad / (rad s)).
    """
    if coords not in ('z', 'x'):
        raise ValueError(f"coords must be 'z' or 'x'; found {coords!r}")
    bl = baseline if baseline is not None else design_baseline()
    d = design_mrac(bl)
    A = np.zeros((3, 3))
    if coords == 'z':
        b = d.B_z[:, 0]
        A[:2, :2] = d.A_m
        Q = np.eye(3)
    else:
        b = np.array(B_FWD, dtype=float)[:, 0]
        A[:2, :2] = np.array(A_FWD, dtype=float) - np.outer(b, bl.K[0])
        Tb = np.eye(3)
        Tb[:2, :2] = d.T
        Q = Tb.T @ Tb
    A[:2, 2] = -b * k_i
    A[2, 0] = 1.0  # e_I_dot = e_1 = alpha - (y_ref or the nominal loop's alpha)
    B = np.concatenate([b, [0.0]])
    P = scipy.linalg.solve_continuous_lyapunov(A.T, -Q)
    return ErrorModel(coords=coords, A_bar=A, B_bar=B, P_bar=0.5 * (P + P.T), Q_bar=Q)


def delta_model(dt_s: float, s: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """
    Return the plant at c.g. ``s`` sampled at ``dt_s`` in delta form.

    x_{k+1} = x_k + dt (A_d x_k + B_d u_k).

    Returns (A_d (2, 2) = (Ad - I) / dt, B_d (2,) = Bd / dt): the exact ZOH, with entries of the
    size of the continuous A and B (A_d -> A as dt -> 0).
    """
    Ad, Bd = zoh(*pitch_model(s), dt_s)
    return (Ad - np.eye(2)) / dt_s, Bd[:, 0] / dt_s


@dataclass(frozen=True)
class Placement:
    """
    Certainty-equivalent gains of the composite law, sampled at one dt (see ``placement``).

    row1 : (a11, a12, b1) of the delta-form model (the force row, the same at every c.g.).
    target : (p2, p1, p0), the characteristic polynomial delta^3 + p2 delta^2 + p1 delta + p0 of
        the nominal loop (forward c.g., baseline only) in the delta operator.
    K0, K1, k_i : the baseline's gains.

    """

    row1: tuple[float, float, float]
    target: tuple[float, float, float]
    K0: float
    K1: float
    k_i: float

    def gains(self, a21, a22, b2):
        """
        Return (theta_alpha, theta_q, theta_u) for the moment row (a21, a22, b2) (delta form).

        u = u_bl + theta_alpha alpha + theta_q q + theta_u u_bl then gives the loop the nominal
        poles. The arguments are floats or arrays over a batch (elementwise arithmetic only).
        The loop's characteristic polynomial is affine in the effective feedback
        g = (1 + theta_u) K - theta_x and integral gain h = (1 + theta_u) k_i:
        delta [delta^2 - tr delta + det + delta (g0 b1 + g1 b2) + g0 beta0 + g1 beta1]
        + h (b1 delta + beta0), beta0 = a12 b2 - a22 b1, beta1 = a21 b1 - a11 b2,
        so matching (p2, p1, p0) is one division and a 2 x 2 solve.
        """
        a11, a12, b1 = self.row1
        p2, p1, p0 = self.target
        tr = a11 + a22
        det = a11 * a22 - a12 * a21
        be0 = a12 * b2 - a22 * b1
        be1 = a21 * b1 - a11 * b2
        h = p0 / be0
        r1 = p2 + tr
        r2 = p1 - det - b1 * h
        dd = b1 * be1 - b2 * be0
        g0 = (r1 * be1 - b2 * r2) / dd
        g1 = (b1 * r2 - be0 * r1) / dd
        scale = h / self.k_i  # 1 + theta_u
        return scale * self.K0 - g0, scale * self.K1 - g1, scale - 1.0


def _char_coeffs(a, b, g0, g1, h):
    """(p2, p1, p0) of the delta-form loop (a: 2 x 2, b: 2) with gains g, h (Placement.gains)."""
    a11, a12, a21, a22 = a[0, 0], a[0, 1], a[1, 0], a[1, 1]
    b1, b2 = b
    tr = a11 + a22
    det = a11 * a22 - a12 * a21
    be0 = a12 * b2 - a22 * b1
    be1 = a21 * b1 - a11 * b2
    return (g0 * b1 + g1 * b2 - tr, det + g0 * be0 + g1 * be1 + h * b1, h * be0)


def placement(dt_s: float, baseline: BaselineDesign | None = None,
              k_i: float = DEFAULT_K_I) -> Placement:
    """Build the ``Placement`` of the nominal loop sampled at ``dt_s`` (s), integral k_i > 0."""
    if not k_i > 0.0:
        raise ValueError(f'placement needs the baseline integral (k_i > 0); found {k_i}')
    bl = baseline if baseline is not None else design_baseline()
    a, b = delta_model(dt_s, 0.0)
    K0, K1 = float(bl.K[0, 0]), float(bl.K[0, 1])
    target = tuple(float(v) for v in _char_coeffs(a, b, K0, K1, k_i))
    return Placement(row1=(float(a[0, 0]), float(a[0, 1]), float(b[0])), target=target,
                     K0=K0, K1=K1, k_i=float(k_i))
