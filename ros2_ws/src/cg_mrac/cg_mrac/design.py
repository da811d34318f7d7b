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
"""
from __future__ import annotations

from dataclasses import dataclass

from cg_baseline.design import BaselineDesign, DEFAULT_K_I, design_baseline
from cg_common.validation import as_finite_array
from cg_plant.admire import A_FWD, B_FWD
from cg_plant.plant import zoh
import numpy as np
import scipy.linalg

__all__ = ['MracDesign', 'NominalLoop', 'design_mrac', 'nominal_loop']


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
