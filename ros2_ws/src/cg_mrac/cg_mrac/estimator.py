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
Online estimate of the pitch moment row and of the sensor noise (the composite law's data side).

**Moment row.** The plant sampled with a zero-order hold obeys exactly, in delta form
(``cg_mrac.design.delta_model``),
(q_k - q_{k-1}) / dt = a21 alpha_{k-1} + a22 q_{k-1} + b2 u_{k-1}.
The c.g. moves only this row (the force row stays). The estimate of theta = (a21, a22, b2) is
instrumental variables (Soderstrom & Stoica, *System Identification*, 1989, ch. 8) on signals
through a first-order state-variable filter (``svf_bandwidth_rad_s``; the same linear filter on
both sides keeps the relation exact), with the noise-free nominal loop driven by the same r as
instruments: sensor noise in the regressors biases least squares, never these. Each sample is
divided by m^2 = m0^2 + |instruments|^2, so the estimate does not depend on the command's size.
Memory: exponential forgetting over ``forget_time_s``; over ``change_time_s`` while a change is
detected (the mean a-priori residual over ``change_window_s`` is large against its mean square:
``change_threshold``, beyond ``model_tolerance`` of the signal), so a store release is
relearnt within a few edges. The solve adds the noise-scaled ridge rho D (theta - theta_0) toward
the nominal row (a maximum a-posteriori estimate with the nominal as prior, D = 1 / span^2 of the
c.g. envelope, rho = ``prior_weight`` times the regression noise variance), so a few noisy
samples cannot move the estimate far; and the estimate is clipped to the c.g. envelope widened
by ``estimate_margin`` of its span (the parameter projection of robust adaptive control, Ioannou
& Sun 2012, section 4.11): an unmodelled delay cannot drag it to a model no c.g. has.

**Noise.** Per sensor, the one-step prediction residual of the nominal (forward-c.g.) model is
differenced twice more (a model error, smooth along the trajectory, cancels; white noise becomes
its third difference), the median of five consecutive squares removes the short burst a command
edge leaves (the model error steps with the elevator), and a running mean over
``noise_window_s`` gives the variance (calibrated: 20 sigma^2 times MED5_GAIN for white noise).
Without noise what remains is the second difference of a smooth model error.

Everything is elementwise (``cg_mrac.elementwise``): floats for one scenario, arrays for a batch.
"""
from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any

from cg_mrac.design import delta_model
from cg_mrac.elementwise import Ops
from cg_plant.admire import pitch_model
from cg_plant.plant import zoh
import numpy as np

__all__ = [
    'EstimatorConstants', 'MED5_GAIN', 'PRIOR_FLOOR', 'PRIOR_TIME_S', 'PitchEstimator',
    'estimator_constants',
]

#: The initial prior's weight (about one sample's worth of normalised information) and the time
#: it fades over (s): the first samples after a start cannot move the estimate before the data
#: determine it, data that fit the nominal row leave it exactly there, and without noise the
#: estimate is soon the data's alone.
PRIOR_FLOOR = 1.0
PRIOR_TIME_S = 1.0
#: E[median of 5 consecutive squared third differences of white noise] / (20 sigma^2): 0.767
#: (4 million samples; test_estimator.py checks the estimate on white noise).
MED5_GAIN = 0.767


@dataclass(frozen=True)
class EstimatorConstants:
    """Constants of one sample time and one set of estimator settings (floats or batch arrays)."""

    theta0: tuple[Any, Any, Any]   # nominal (forward c.g.) moment row, delta form
    lo: tuple[Any, Any, Any]       # box: the c.g. envelope widened by estimate_margin
    hi: tuple[Any, Any, Any]
    inv_span2: tuple[float, float, float]  # D = 1 / span^2 of the envelope
    row1: tuple[float, float, float]       # force row, ZOH: alpha_k = d11 a + d12 q + e1 u
    a_svf: Any
    lam: Any
    lam_change: Any
    b_det: Any
    b_noise: Any
    b_prior: float  # exp(-dt / PRIOR_TIME_S)
    g_t: Any   # noise gain of the filtered difference quotient of q (per sigma_q^2)
    g_p: Any   # noise gain of the filter (per sigma^2)


def estimator_constants(dt_s: float, svf_bandwidth_rad_s, forget_time_s, change_time_s,
                        change_window_s, noise_window_s, estimate_margin,
                        exp=math.exp) -> EstimatorConstants:
    """Build the constants at ``dt_s`` (s) for the settings (floats, or arrays with ops.exp)."""
    a_f, b_f = delta_model(dt_s, 0.0)
    a_a, b_a = delta_model(dt_s, 1.0)
    fwd = (float(a_f[1, 0]), float(a_f[1, 1]), float(b_f[1]))
    aft = (float(a_a[1, 0]), float(a_a[1, 1]), float(b_a[1]))
    span = tuple(abs(p - q) for p, q in zip(fwd, aft))
    lo = tuple(min(p, q) - estimate_margin * s for p, q, s in zip(fwd, aft, span))
    hi = tuple(max(p, q) + estimate_margin * s for p, q, s in zip(fwd, aft, span))
    Ad, Bd = zoh(*pitch_model(0.0), dt_s)
    a = exp(-dt_s * svf_bandwidth_rad_s)
    return EstimatorConstants(
        theta0=fwd, lo=lo, hi=hi, inv_span2=tuple(1.0 / (s * s) for s in span),
        row1=(float(Ad[0, 0]), float(Ad[0, 1]), float(Bd[0, 0])), a_svf=a,
        lam=exp(-dt_s / forget_time_s), lam_change=exp(-dt_s / change_time_s),
        b_det=exp(-dt_s / change_window_s), b_noise=exp(-dt_s / noise_window_s),
        b_prior=math.exp(-dt_s / PRIOR_TIME_S),
        g_t=(1.0 - a) * (1.0 - a) * 2.0 / (1.0 + a) / (dt_s * dt_s), g_p=(1.0 - a) / (1.0 + a))


class PitchEstimator:
    """
    The estimate of (a21, a22, b2) and of the sensor noise for one scenario or a batch.

    Attributes (floats, or arrays of the batch): ``theta`` the estimate (a21 1/s^2, a22 1/s,
    b2 1/s^2, delta form); ``change`` whether a change is being relearnt; ``sigma2`` the noise
    variance estimates (alpha rad^2, q rad^2/s^2). ``update`` is called once per sample.
    """

    def __init__(self, ops: Ops, zeros) -> None:
        self.ops = ops
        self._zeros = zeros
        self.reset()

    def reset(self, mask=None) -> None:
        """Forget everything (all scenarios, or those where ``mask`` holds): back to the prior."""
        z = self._zeros
        if mask is None:
            self.started = False
            self.R = [z() for _ in range(9)]
            self.c = [z() for _ in range(3)]
            self.f = [z() for _ in range(7)]  # filtered t, psi (3), zeta (3)
            self.y_prev = [z(), z()]
            self.theta = [z(), z(), z()]  # the nominal row once the sample time is known
            self.nu_mean, self.nu_ms, self.t_ms, self.m2_mean = z(), z(), z(), z()
            self.prior = z()
            self.change = z() > 0.0 if self.ops.batched else False
            self.d_prev, self.d1_prev = [z(), z()], [z(), z()]
            self.sq = [(z(), z(), z(), z()), (z(), z(), z(), z())]
            self.noise_var = [z(), z()]
            self.noise_weight = z()
            self.sigma2 = [z(), z()]
            self._k = None
            self._restart = None
            return
        # a batch restarts the scenarios where mask holds at their next sample (update)
        self._restart = mask if self._restart is None else self._restart | mask
        w = self.ops.where
        for name in ('R', 'c', 'f', 'd_prev', 'd1_prev', 'noise_var', 'sigma2'):
            setattr(self, name, [w(mask, 0.0, v) for v in getattr(self, name)])
        self.sq = [tuple(w(mask, 0.0, v) for v in four) for four in self.sq]
        if self._k is not None:
            self.theta = [w(mask, t0, v) for t0, v in zip(self._k.theta0, self.theta)]
        for name in ('nu_mean', 'nu_ms', 't_ms', 'm2_mean', 'noise_weight', 'prior'):
            setattr(self, name, w(mask, 0.0, getattr(self, name)))
        self.change = w(mask, False, self.change)

    def update(self, y0, y1, u_prev, zeta, dt_s: float, k: EstimatorConstants, m0,
               prior_weight, change_threshold, model_tolerance) -> None:
        """
        Take the transition from the previous sample to y = (y0, y1) under u_prev.

        ``zeta`` = (alpha, q, u) of the nominal loop over the same transition (the instruments).
        """
        ops = self.ops
        if not self.started:
            self.started = True
            self._k = k
            self.theta = [z + t0 for z, t0 in zip(self.theta, k.theta0)]
            self.prior = self.prior + PRIOR_FLOOR
            self.y_prev = [y0, y1]
            return
        restart, self._restart = self._restart, None
        kept = None if restart is None else {
            name: list(getattr(self, name)) if isinstance(getattr(self, name), list)
            else getattr(self, name) for name in _STATE}
        self._advance(y0, y1, u_prev, zeta, dt_s, k, m0, prior_weight, change_threshold,
                      model_tolerance)
        if kept is not None:  # what a whole reset's first sample does (above), where restarted
            w = ops.where
            for name, old in kept.items():
                new = getattr(self, name)
                setattr(self, name, [_where_each(restart, a, b, w) for a, b in zip(old, new)]
                        if isinstance(old, list) else w(restart, old, new))
            self.prior = w(restart, kept['prior'] + PRIOR_FLOOR, self.prior)

    def _advance(self, y0, y1, u_prev, zeta, dt_s: float, k: EstimatorConstants, m0,
                 prior_weight, change_threshold, model_tolerance) -> None:
        """``update`` once started: the noise estimate, the IV sums and the estimate."""
        ops = self.ops
        self._k = k
        yp0, yp1 = self.y_prev
        th0, th1, th2 = self.theta
        # noise: one-step residuals of the nominal model, differenced twice (what a model error
        # leaves is smooth), the median of five squares (an edge's burst is at most two samples)
        d11, d12, e1 = k.row1
        n0, n1, n2 = k.theta0
        d_a = y0 - (d11 * yp0 + d12 * yp1 + e1 * u_prev)
        d_q = y1 - (yp1 + dt_s * (n0 * yp0 + n1 * yp1 + n2 * u_prev))
        bn = k.b_noise
        self.noise_weight = bn * self.noise_weight + (1.0 - bn)
        for i, d in enumerate((d_a, d_q)):
            d1 = d - self.d_prev[i]
            dd = d1 - self.d1_prev[i]
            self.d_prev[i], self.d1_prev[i] = d, d1
            s1, s2, s3, s4 = self.sq[i]
            sq = dd * dd
            self.sq[i] = (sq, s1, s2, s3)
            med = _median5(sq, s1, s2, s3, s4, ops)
            self.noise_var[i] = bn * self.noise_var[i] + (1.0 - bn) * med
            self.sigma2[i] = self.noise_var[i] / self.noise_weight / (20.0 * MED5_GAIN)
        # regression through the state-variable filter
        a = k.a_svf
        raw = ((y1 - yp1) / dt_s, yp0, yp1, u_prev, zeta[0], zeta[1], zeta[2])
        f = [a * fv + (1.0 - a) * v for fv, v in zip(self.f, raw)]
        self.f = f
        ft, p0, p1, p2, z0, z1, z2 = f
        m2 = m0 * m0 + z0 * z0 + z1 * z1 + z2 * z2
        m = ops.sqrt(m2)
        lam = k.lam
        nu = (ft - (p0 * th0 + p1 * th1 + p2 * th2)) / m
        bd = k.b_det
        self.nu_mean = bd * self.nu_mean + (1.0 - bd) * nu
        self.nu_ms = bd * self.nu_ms + (1.0 - bd) * nu * nu
        tn = ft / m
        self.t_ms = lam * self.t_ms + (1.0 - lam) * tn * tn
        self.m2_mean = lam * self.m2_mean + (1.0 - lam) * m2
        change = (self.nu_mean * self.nu_mean
                  > change_threshold * self.nu_ms + model_tolerance * model_tolerance * self.t_ms)
        self.change = change
        lk = ops.where(change, k.lam_change, lam)
        R = self.R
        zs = (z0, z1, z2)
        ps = (p0, p1, p2)
        for i in range(3):
            zi = zs[i] / m2
            for j in range(3):
                R[3 * i + j] = lk * R[3 * i + j] + zi * ps[j]
            self.c[i] = lk * self.c[i] + zi * ft
        # ridge toward the nominal row, scaled by the regression noise (normalised)
        noise = (k.g_t * self.sigma2[1] + k.g_p * k.theta0[0] * k.theta0[0] * self.sigma2[0])
        self.prior = self.prior * k.b_prior
        rho = self.prior + prior_weight * noise / ops.maximum(self.m2_mean, m0 * m0)
        D = k.inv_span2
        A = [R[0] + rho * D[0], R[1], R[2], R[3], R[4] + rho * D[1], R[5], R[6], R[7],
             R[8] + rho * D[2]]
        b = [self.c[i] + rho * D[i] * k.theta0[i] for i in range(3)]
        new = _solve3(A, b, ops)
        self.theta = [ops.where(ops.isfinite(v), ops.minimum(ops.maximum(v, lo), hi), t0)
                      for v, lo, hi, t0 in zip(new, k.lo, k.hi, k.theta0)]
        self.y_prev = [y0, y1]


#: The estimator's state that a sample changes, but the first after a reset does not.
_STATE = ('R', 'c', 'f', 'd_prev', 'd1_prev', 'sq', 'noise_var', 'sigma2', 'theta', 'nu_mean',
          'nu_ms', 't_ms', 'm2_mean', 'noise_weight', 'prior', 'change')


def _where_each(mask, old, new, where):
    """``where(mask, old, new)``, entry by entry for the tuples of ``sq``."""
    if isinstance(old, tuple):
        return tuple(where(mask, a, b) for a, b in zip(old, new))
    return where(mask, old, new)


def _solve3(A, b, ops: Ops):
    """Solve the 3 x 3 system A x = b (A row-major, 9 entries) by Cramer's rule, elementwise."""
    a, b_, c, d, e, f, g, h, i = A
    c0 = e * i - f * h
    c1 = f * g - d * i
    c2 = d * h - e * g
    det = a * c0 + b_ * c1 + c * c2
    y0, y1, y2 = b
    x0 = y0 * c0 + b_ * (f * y2 - y1 * i) + c * (y1 * h - e * y2)
    x1 = a * (y1 * i - f * y2) + y0 * c1 + c * (d * y2 - y1 * g)
    x2 = a * (e * y2 - y1 * h) - b_ * (d * y2 - y1 * g) + y0 * c2
    if ops.batched:
        with np.errstate(divide='ignore', invalid='ignore'):
            return x0 / det, x1 / det, x2 / det
    if det == 0.0:
        return math.nan, math.nan, math.nan
    return x0 / det, x1 / det, x2 / det


def _median5(a, b, c, d, e, ops: Ops):
    """Return the median of five, elementwise (a min / max network)."""
    lo, hi = ops.minimum, ops.maximum
    # order (a, b) and (d, e), drop the extremes of the pairs' winners / losers, then of three
    a, b = lo(a, b), hi(a, b)
    d, e = lo(d, e), hi(d, e)
    # the smallest of a, d and the largest of b, e cannot be the median
    a, d = lo(a, d), hi(a, d)  # a: min of all four -> drop
    b, e = lo(b, e), hi(b, e)  # e: max of all four -> drop
    # median of c, d, b (three left)
    return hi(lo(c, d), lo(hi(c, d), b))
