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

r"""
Elevator servo and input delay between the command and the airframe, discretised exactly.

Signal path: command u_k (after the position limits) -> pure delay tau = (D + f) dt -> first-order
servo with a rate limit -> deflection delta -> airframe. A fractional delay is the exact
zero-order-hold split of the delayed command over two samples:
xi_{k+1} = Phi xi_k + G_cur u_{k-D} + G_prev u_{k-D-1}; the servo is inside the same
discretisation and its rate limit acts per sample (an exact ramp response).
``chain_row`` packs the matrices of one (c.g. position, servo, f) into a row of floats and
``chain_step`` advances the state with it, element-wise: ``PitchPlant`` on floats, the study
kernel on arrays. The equations and references: docs/robustness-study.md, "The elevator path".
"""
from __future__ import annotations

import math

from cg_common.validation import check_scalar
import numpy as np
import scipy.linalg

__all__ = ['ROW_SIZE', 'chain_row', 'chain_step', 'delay_split', 'delayed_zoh', 'ramp_zoh',
           'servo_model']

#: Length of a ``chain_row``: Phi (3 x 3), G_cur (3), G_prev (3), Ad (2 x 2), Bd (2), B_ramp (2).
ROW_SIZE = 23
#: tau / dt within this of a whole number counts as whole (a FIFO, no split).
_WHOLE_TOL = 1e-9


def delay_split(delay_s: float, dt_s: float) -> tuple[int, float]:
    """Return (D, f) with delay_s = (D + f) dt_s, D >= 0 whole samples and 0 <= f < 1."""
    delay_s = check_scalar('delay_s', delay_s, lo=0.0)
    dt_s = check_scalar('dt_s', dt_s, lo=0.0, lo_open=True)
    ratio = delay_s / dt_s
    whole = round(ratio)
    if abs(ratio - whole) <= _WHOLE_TOL * max(1.0, ratio):
        return int(whole), 0.0
    D = math.floor(ratio)
    return int(D), float(ratio - D)


def _zoh(M: np.ndarray, N: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
    """(e^{M t}, int_0^t e^{M s} ds N) from one block matrix exponential; t = 0 gives (I, 0)."""
    n, m = N.shape
    E = np.zeros((n + m, n + m))
    E[:n, :n] = M
    E[:n, n:] = N
    X = scipy.linalg.expm(E * t)
    return X[:n, :n], X[:n, n:]


def delayed_zoh(M, N, dt_s: float, frac: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Return (Phi, G_cur, G_prev) of (M, N) for an input delayed by ``frac`` of a sample.

    Parameters
    ----------
    M, N : array_like, shapes (n, n) and (n, m)
        Continuous dynamics xi_dot = M xi + N v.
    dt_s : float
        Sample time (s), > 0.
    frac : float
        Fraction f in [0, 1) of the delay beyond its whole samples: v = v_prev over the first
        f dt_s of the sample, v_cur over the rest.

    Returns
    -------
    Phi (n, n), G_cur (n, m), G_prev (n, m) with xi_{k+1} = Phi xi_k + G_cur v_cur + G_prev
    v_prev (see the module docstring).

    """
    M = np.asarray(M, dtype=float)
    N = np.asarray(N, dtype=float)
    dt_s = check_scalar('dt_s', dt_s, lo=0.0, lo_open=True)
    frac = check_scalar('frac', frac, lo=0.0, hi=1.0, hi_open=True)
    if M.shape != (N.shape[0],) * 2:
        raise ValueError(f'Incompatible dimensions of M matrix; expected {(N.shape[0],) * 2} '
                         f'but found {M.shape}')
    Phi = scipy.linalg.expm(M * dt_s)
    Phi_late, G_cur = _zoh(M, N, (1.0 - frac) * dt_s)
    if frac == 0.0:
        return Phi, G_cur, np.zeros_like(G_cur)
    return Phi, G_cur, Phi_late @ _zoh(M, N, frac * dt_s)[1]


def ramp_zoh(A, B, dt_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Return (Ad, Bd, B_ramp): the exact response to an input ramping over one sample.

    For v(t) = v_k + step t / dt_s on [0, dt_s]: x_{k+1} = Ad x_k + Bd v_k + B_ramp step, with
    Ad = e^{A dt}, Bd = int_0^dt e^{A s} ds B, B_ramp = int_0^dt e^{A (dt - t)} B t / dt dt (from
    the exponential of [[A, B, 0], [0, 0, 1 / dt], [0, 0, 0]] dt).
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    dt_s = check_scalar('dt_s', dt_s, lo=0.0, lo_open=True)
    n, m = B.shape
    E = np.zeros((n + 2 * m, n + 2 * m))
    E[:n, :n] = A
    E[:n, n:n + m] = B
    E[n:n + m, n + m:] = np.eye(m) / dt_s
    X = scipy.linalg.expm(E * dt_s)
    return X[:n, :n], X[:n, n:n + m], X[:n, n + m:]


def servo_model(A, B, bandwidth_rad_s: float) -> tuple[np.ndarray, np.ndarray]:
    """(M, N) of airframe plus first-order servo, state [x, delta], input the servo's command."""
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    w = check_scalar('bandwidth_rad_s', bandwidth_rad_s, lo=0.0, lo_open=True)
    n = A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = A
    M[:n, n:] = B
    M[n, n] = -w
    N = np.zeros((n + 1, 1))
    N[n, 0] = w
    return M, N


def chain_row(A, B, dt_s: float, bandwidth_rad_s: float | None, frac: float) -> np.ndarray:
    """
    Pack the matrices of one plant configuration into a row of ``ROW_SIZE`` floats.

    ``bandwidth_rad_s`` None: no servo (the delta entries of Phi, G_cur, G_prev are 0, delta
    stays 0 and the ramp entries are unused zeros).
    """
    row = np.zeros(ROW_SIZE)
    if bandwidth_rad_s is None:
        Phi2, G_cur, G_prev = delayed_zoh(A, B, dt_s, frac)
        Phi = np.zeros((3, 3))
        Phi[:2, :2] = Phi2
        G_cur = np.vstack([G_cur, [[0.0]]])
        G_prev = np.vstack([G_prev, [[0.0]]])
        ramp = (np.zeros((2, 2)), np.zeros((2, 1)), np.zeros((2, 1)))
    else:
        M, N = servo_model(A, B, bandwidth_rad_s)
        Phi, G_cur, G_prev = delayed_zoh(M, N, dt_s, frac)
        ramp = ramp_zoh(A, B, dt_s)
    row[0:9] = Phi.ravel()
    row[9:12] = G_cur[:, 0]
    row[12:15] = G_prev[:, 0]
    row[15:19] = ramp[0].ravel()
    row[19:21] = ramp[1][:, 0]
    row[21:23] = ramp[2][:, 0]
    return row


def chain_step(p, x0, x1, d, u_cur, u_prev, rate_step):
    """
    Advance (alpha, q, delta) by one sample with the row ``p`` (floats or arrays alike).

    Parameters
    ----------
    p : sequence of ``ROW_SIZE`` floats or arrays
        A ``chain_row`` (``p[i]`` indexable; arrays of shape (B,) for B scenarios).
    x0, x1, d : float or array
        alpha (rad), q (rad/s) and the deflection delta (rad) at t_k.
    u_cur, u_prev : float or array
        The delayed commands u_{k-D} and u_{k-D-1} (rad).
    rate_step : float or array
        Rate limit times dt (rad per sample); inf for none.

    Returns
    -------
    (alpha, q, delta) at t_{k+1} and the mask of samples the rate limit acted in.

    """
    n0 = p[0] * x0 + p[1] * x1 + p[2] * d + p[9] * u_cur + p[12] * u_prev
    n1 = p[3] * x0 + p[4] * x1 + p[5] * d + p[10] * u_cur + p[13] * u_prev
    nd = p[8] * d + p[11] * u_cur + p[14] * u_prev
    step = nd - d
    limited = np.abs(step) > rate_step
    if np.any(limited):
        ramp = np.where(step > 0.0, rate_step, -rate_step)
        r0 = p[15] * x0 + p[16] * x1 + p[19] * d + p[21] * ramp
        r1 = p[17] * x0 + p[18] * x1 + p[20] * d + p[22] * ramp
        n0 = np.where(limited, r0, n0)
        n1 = np.where(limited, r1, n1)
        nd = np.where(limited, d + ramp, nd)
    return n0, n1, nd, limited
