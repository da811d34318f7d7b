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
The one implementation of every adaptive law's sample: one scenario or a batch of them.

``LawCore(cls, settings, design, ops)`` steps the law structure of ``cls`` (a class of
``cg_mrac.laws``: its class attributes say which gains adapt, normalisation, reference model,
input term, composite estimator) for the scenarios whose ``MracSettings`` are given. With
``ops = SCALAR`` every quantity is a float (the MRAC node, ``simulate()``); with ``ARRAY`` an
array over the scenarios (the study kernel). The maths is written once, with ``+ - * /`` and
the few functions of ``cg_mrac.elementwise``, so both give the same bits.

Order of one sample k (docs/adaptive-laws.md): the composite law's estimator takes the
transition k-1 -> k; the output u_ad uses the gains K_k; the adaptation (dead zone, projection)
computes K_{k+1} by forward Euler; then the error integral, the integral-feedback state and the
reference model advance (z_m by the exact ZOH of (A_m, B_m) or the nominal loop's matrices).

Over 400 lines: one sample step shared by every law, scalar and batched.
"""
from __future__ import annotations

from dataclasses import dataclass, fields
import functools
import math
from typing import Any, Sequence

from cg_baseline.design import DEFAULT_K_I, design_baseline
from cg_mrac.design import error_model, MracDesign, nominal_loop, NominalLoop, placement
from cg_mrac.elementwise import Ops
from cg_mrac.estimator import estimator_constants, PitchEstimator
from cg_mrac.projection import step_components
from cg_mrac.settings import MracSettings
from cg_plant.plant import zoh
import numpy as np

__all__ = ['LawCore', 'StepResult']

#: MracSettings fields the composite law's estimator constants depend on.
_ESTIMATOR_FIELDS = ('svf_bandwidth_rad_s', 'forget_time_s', 'change_time_s',
                     'change_window_s', 'noise_window_s', 'estimate_margin')


@functools.lru_cache(maxsize=1)
def _default_baseline():
    return design_baseline()


@functools.lru_cache(maxsize=4)
def _error_model(coords: str):
    return error_model(coords)


@dataclass
class StepResult:
    """
    What one sample of the law gives (floats, or arrays over the batch).

    u_ad (rad) and the gains are those applied at this sample; e0, e1 = z - z_m (rad, rad/s);
    e_norm = |e|; e_dz: the error norm the dead zone compares (|e| or sqrt(e-bar^T P-bar
    e-bar), of the low-passed error when adapt_filter_tau_s > 0); dead_zone its level; m the
    normalising signal (1 if none); estimate (a21, a22, b2) and change: the composite law's
    estimator (zeros and False otherwise).
    """

    u_ad: Any
    e0: Any
    e1: Any
    e_norm: Any
    e_dz: Any
    in_deadzone: Any
    projecting: Any
    K_z0: Any
    K_z1: Any
    K_r: Any
    K_i: Any
    K_u: Any
    z_m0: Any
    z_m1: Any
    m: Any
    dead_zone: Any
    gain_z: Any
    gain_r: Any
    estimate: tuple
    change: Any


class LawCore:
    """
    The state and one sample of a law for one scenario (``SCALAR``) or a batch (``ARRAY``).

    Parameters
    ----------
    cls : a law class of ``cg_mrac.laws`` (its structure attributes).
    settings : one ``MracSettings`` per scenario (one for ``SCALAR``).
    design : MracDesign of the paper's reference model.
    ops : ``cg_mrac.elementwise.SCALAR`` or ``ARRAY``.
    enabled : per scenario, whether the MRAC is on (off: u_ad = 0, nothing adapts); batch only.

    """

    def __init__(self, cls, settings: Sequence[MracSettings], design: MracDesign, ops: Ops,
                 enabled=None) -> None:
        self.cls = cls
        self.ops = ops
        self.design = design
        self.B = len(settings)
        self._mask = tuple(float(v) for v in cls.kz_mask)
        self._disc: dict[float, tuple] = {}
        self._loops: dict[float, tuple] = {}
        self._places: dict[float, Any] = {}
        self._enabled = (np.ones(self.B, dtype=bool) if enabled is None
                         else np.asarray(enabled, dtype=bool)) if ops.batched else True
        d = design
        self.T10, self.T11 = float(d.T[1, 0]), float(d.T[1, 1])
        self.PB0, self.PB1 = float(d.PB[0]), float(d.PB[1])
        self.sgn = float(d.sgn_lambda)
        self.b_force = float(d.b_force)
        bl = _default_baseline()
        self.K0, self.K1, self.F = float(bl.K[0, 0]), float(bl.K[0, 1]), float(bl.F)
        # the baseline's nominal reference x_ref at rest for r = 1 (start_from)
        x_ref_ss = -np.linalg.solve(bl.A_cl, bl.B_cl[:, 0])
        self.x_ref_ss = (float(x_ref_ss[0]), float(x_ref_ss[1]))
        self.k_i = DEFAULT_K_I
        #: The gains are held (``hold_gains``: the augmentation disengaged); per scenario.
        self.held = np.zeros(self.B, dtype=bool) if ops.batched else False
        self.set_settings(settings)
        self.reset()
        #: How often a non-finite gain made the law start over (per scenario in a batch).
        self.nonfinite_resets = np.zeros(self.B, dtype=np.int64) if ops.batched else 0

    # settings ---------------------------------------------------------------------------------

    def _param(self, values: list) -> Any:
        if self.ops.batched:
            return np.array(values, dtype=float)
        return float(values[0])

    def set_settings(self, settings: Sequence[MracSettings]) -> None:
        """Take new settings (one per scenario) from the next sample on."""
        cls = self.cls
        self.settings = list(settings)
        models = {s.error_model for s in self.settings}
        if len(models) != 1:
            raise ValueError(f'one LawCore steps one error_model; found {sorted(models)}')
        self.integral = models.pop() == 'integral'
        if cls.composite and not self.integral:
            raise ValueError(f'law {cls.name!r} adapts on the integrator-aware error only '
                             "(error_model 'integral'); found 'paper'")
        em = _error_model('x' if cls.nominal_reference else 'z') if self.integral else None
        self.Pbar = None if em is None else tuple(float(v) for v in em.P_bar.ravel())
        self.PBbar = None if em is None else tuple(float(v) for v in em.PB)
        col = {f.name: [getattr(s, f.name) for s in self.settings] for f in fields(MracSettings)
               if f.name not in ('modification', 'error_model')}
        p = {k: self._param(v) for k, v in col.items()}
        if cls.normalised:
            g_z = g_r = g_i = p['gamma_n']
            eps = p['epsilon_n']
        else:
            g_z, g_r, g_i, eps = p['gamma_z'], p['gamma_r'], p['gamma_i'], p['epsilon']
        self.g_z, self.g_r, self.g_i, self.eps = g_z, g_r, g_i, eps
        self.p = p
        mods = [s.modification for s in self.settings]
        self.c_sigma = self._param([m == 'sigma' for m in mods])
        self.c_e = self._param([m == 'e' for m in mods])
        self.any_leak = any(m != 'none' and s.sigma != 0.0 for m, s in zip(mods, self.settings))
        self._update_adapt()
        self.any_filter = any(s.adapt_filter_tau_s > 0.0 for s in self.settings)
        self.any_floor = any(s.epsilon_a != 0.0 or (s.noise_floor_k > 0.0 and (
            cls.composite or s.adapt_filter_tau_s > 0.0)) for s in self.settings)
        self.any_noise = any(s.noise_floor_k > 0.0 and s.adapt_filter_tau_s > 0.0
                             for s in self.settings) and not cls.composite
        self._filt = {}
        self._noise_poles = {}
        self._consts = {}

    def _update_adapt(self) -> None:
        """Which scenarios adapt: adaptation enabled, the MRAC on and its gains not held."""
        adapt = [s.adaptation_enabled for s in self.settings]
        if self.ops.batched:
            self.adapt = np.array(adapt) & self._enabled & ~self.held
        else:
            self.adapt = adapt[0] and not self.held
        self.any_adapt = bool(np.any(self.adapt))

    def hold_gains(self, held) -> None:
        """
        Hold the gains (True) or let them adapt again as the settings say (False).

        The augmentation disengaged (``cg_mrac.engagement``): apart from ``adaptation_enabled``,
        which the user sets. A batch takes one flag per scenario.
        """
        self.held = (np.broadcast_to(np.asarray(held, dtype=bool), (self.B,)).copy()
                     if self.ops.batched else bool(held))
        self._update_adapt()

    # state ------------------------------------------------------------------------------------

    def _zero(self) -> Any:
        return np.zeros(self.B) if self.ops.batched else 0.0

    def reset(self) -> None:
        """Zero the gains, the reference model, the integrals, filters and estimator."""
        z = self._zero
        self.K_z0, self.K_z1, self.K_r, self.K_i, self.K_u = z(), z(), z(), z(), z()
        self.z_m0, self.z_m1, self.x_i, self.e_I = z(), z(), z(), z()
        self.filt = [z() for _ in range(6)]  # [e0, e1, e2, z0, z1, r or u_bl] low-passed
        self.nominal = [z() for _ in range(6)]
        self.noise_var, self.noise_weight = z(), z()
        self.zeta_prev = [z(), z()]
        self.estimator = PitchEstimator(self.ops, z) if self.cls.composite else None

    def start_from(self, y0, y1, r, u_prev, dt_s: float, mask=None) -> None:
        """
        Start the reference model from the sensed state, so that the error is zero now.

        For a law that joins a run under way (a respawned MRAC) or is engaged again: a reference
        model at rest while the aircraft holds alpha = r would make the error as large as the
        command, and the first samples' adaptation a kick. The nominal loop
        (``nominal_reference`` laws) starts at the sensed [alpha, q] and ``u_prev``, its
        baseline reference at rest for ``r`` and its integral at zero, the nominal loop's
        equilibrium; the error integral and the filters start from the signals of now. The gains
        and the estimate are kept. ``dt_s``: the sample time the law is stepped at. A batch
        starts the scenarios where ``mask`` holds (None: all) and keeps the others.
        """
        if not self.cls.uses_input:
            u_prev = 0.0
        z1d = self.T10 * y0 + self.T11 * y1
        z1 = z1d + self.b_force * u_prev if self.cls.uses_input else z1d
        new: dict[str, Any] = {}
        if self.cls.nominal_reference:
            _, _, g1 = self._nominal_loop(dt_s)
            new['nominal'] = [y0, y1, 0.0, self.x_ref_ss[0] * r, self.x_ref_ss[1] * r, u_prev]
            new['zeta_prev'] = [y0, y1]
            new['z_m0'] = y0
            new['z_m1'] = g1[0] * y0 + g1[1] * y1 + g1[5] * u_prev
        else:
            new['z_m0'], new['z_m1'] = y0, z1
        new['e_I'] = 0.0
        # u_bl with a zero integral (composite), else r: the last regressor entry
        last = -(self.K0 * y0 + self.K1 * y1) + self.F * r if self.cls.composite else r
        new['filt'] = [0.0, 0.0, 0.0, y0, z1d if self.cls.composite else z1, last]
        for name, value in new.items():
            setattr(self, name, self._masked(mask, value, getattr(self, name)))

    def reset_gains(self, mask=None) -> None:
        """
        Zero the gains (and what the estimator learnt), keeping the reference model running.

        A batch zeroes those of the scenarios where ``mask`` holds (None: all).
        """
        for name in ('K_z0', 'K_z1', 'K_r', 'K_i', 'K_u'):
            setattr(self, name, self._masked(mask, self._zero(), getattr(self, name)))
        if self.estimator is not None:
            self.estimator.reset(mask)

    @staticmethod
    def _masked(mask, new: Any, old: Any) -> Any:
        """Return ``new`` where ``mask`` holds, else ``old`` (lists entry by entry; None: new)."""
        if mask is None:
            return new
        if isinstance(new, list):
            return [np.where(mask, a, b) for a, b in zip(new, old)]
        return np.where(mask, new, old)

    def zero(self, mask) -> None:
        """Batch only: put the scenarios where ``mask`` holds back to the initial state."""
        self.reset_gains(mask)  # the gains and the estimator
        for name in ('z_m0', 'z_m1', 'x_i', 'e_I', 'noise_var', 'noise_weight'):
            setattr(self, name, self._masked(mask, 0.0, getattr(self, name)))
        for name in ('filt', 'nominal', 'zeta_prev'):
            old = getattr(self, name)
            setattr(self, name, self._masked(mask, [0.0] * len(old), old))
        self.adapt = self.adapt & ~mask
        self.any_adapt = bool(np.any(self.adapt))

    def _guard_gains(self) -> None:
        """Start the learning over where a gain is no longer finite (counted)."""
        ok = self.ops.isfinite
        good = (ok(self.K_z0) & ok(self.K_z1) & ok(self.K_r) & ok(self.K_i) & ok(self.K_u)
                if self.ops.batched else
                ok(self.K_z0) and ok(self.K_z1) and ok(self.K_r) and ok(self.K_i) and ok(self.K_u))
        if self.ops.batched:
            if good.all():
                return
            bad = ~good
            for name in ('K_z0', 'K_z1', 'K_r', 'K_i', 'K_u'):
                setattr(self, name, np.where(bad, 0.0, getattr(self, name)))
            if self.estimator is not None:
                self.estimator.reset(bad)
            self.nonfinite_resets = self.nonfinite_resets + bad
        elif not good:
            self.reset_gains()
            self.nonfinite_resets += 1

    # cached per sample time -------------------------------------------------------------------

    def _ref_model(self, dt_s: float):
        if dt_s not in self._disc:
            Ad, Bd = zoh(self.design.A_m, self.design.B_m, dt_s)
            self._disc[dt_s] = (tuple(float(v) for v in Ad.ravel()),
                                tuple(float(v) for v in Bd[:, 0]))
        return self._disc[dt_s]

    def _nominal_loop(self, dt_s: float):
        """Nonzero entries of the nominal loop's matrices (NominalLoop), row by row, and G."""
        if dt_s not in self._loops:
            loop: NominalLoop = nominal_loop(dt_s)
            rows = [[(j, float(loop.M[i, j])) for j in range(6) if loop.M[i, j] != 0.0]
                    for i in range(6)]
            self._loops[dt_s] = (rows, tuple(float(v) for v in loop.b),
                                 tuple(float(v) for v in loop.G[1]))
        return self._loops[dt_s]

    def _filter_pole(self, dt_s: float):
        if dt_s not in self._filt:
            tau = self.p['adapt_filter_tau_s']
            if self.ops.batched:
                pos = tau > 0.0
                self._filt[dt_s] = np.where(pos, self.ops.exp(-dt_s / np.where(pos, tau, 1.0)),
                                            0.0)
            else:
                self._filt[dt_s] = math.exp(-dt_s / tau) if tau > 0.0 else 0.0
        return self._filt[dt_s]

    def _noise_pole(self, dt_s: float):
        """(exp(-dt / noise_window_s), (1 - a) / (1 + a) of the filter pole a), cached."""
        if dt_s not in self._noise_poles:
            a = self._filter_pole(dt_s)
            self._noise_poles[dt_s] = (self.ops.exp(-dt_s / self.p['noise_window_s']),
                                       (1.0 - a) / (1.0 + a))
        return self._noise_poles[dt_s]

    def _constants(self, dt_s: float):
        if dt_s not in self._consts:  # emptied by set_settings
            self._consts[dt_s] = estimator_constants(
                dt_s, *(self.p[n] for n in _ESTIMATOR_FIELDS), exp=self.ops.exp)
        return self._consts[dt_s]

    def _placement(self, dt_s: float):
        if dt_s not in self._places:
            self._places[dt_s] = placement(dt_s)
        return self._places[dt_s]

    # one sample -------------------------------------------------------------------------------

    def step(self, y0, y1, r, u_prev, dt_s: float) -> StepResult:
        """
        One sample: sensed alpha ``y0`` (rad), q ``y1`` (rad/s), command ``r`` (rad).

        ``u_prev`` (rad) is the elevator applied over the previous sample (input-aware laws).
        """
        cls, ops, p = self.cls, self.ops, self.p
        sqrt, where = ops.sqrt, ops.where
        composite = cls.composite
        est = self.estimator
        nom = self.nominal
        if composite:
            k = self._constants(dt_s)
            est.update(y0, y1, u_prev, (self.zeta_prev[0], self.zeta_prev[1], nom[5]), dt_s, k,
                       p['m0'], p['prior_weight'], p['change_threshold'], p['model_tolerance'])
        z0 = y0
        z1d = self.T10 * y0 + self.T11 * y1  # alpha_dot of the design model (b1 = 0)
        z1 = z1d + self.b_force * u_prev if cls.uses_input else z1d
        zm0, zm1 = self.z_m0, self.z_m1
        e0 = z0 - zm0
        e1 = z1 - zm1
        e_norm = sqrt(e0 * e0 + e1 * e1)
        # the error the law adapts on: e (2) or e-bar (3, in x coordinates for the nominal loop)
        if self.integral:
            ev = (e0, y1 - nom[1] if cls.nominal_reference else e1, self.e_I)
        else:
            ev = (e0, e1)
        K_z0, K_z1, K_r, K_i, K_u = self.K_z0, self.K_z1, self.K_r, self.K_i, self.K_u
        if composite:
            u_bl = (-(self.K0 * y0 + self.K1 * y1) + self.F * r
                    - self.k_i * (nom[2] + self.e_I))
            u_ad = -(K_z0 * z0 + K_z1 * z1d) + K_u * u_bl
            reg = (z0, z1d, u_bl)
        else:
            u_ad = -(K_z0 * z0 + K_z1 * z1)
            if cls.uses_ki:
                u_ad = u_ad - K_i * self.x_i
            elif cls.uses_kr:
                u_ad = u_ad + K_r * r
            reg = (z0, z1, r)
        # adaptation signals, low-passed alike when adapt_filter_tau_s > 0
        if self.any_filter:
            a = self._filter_pole(dt_s)
            b = 1.0 - a
            vals = ev + ((0.0,) if len(ev) == 2 else ()) + reg
            self.filt = [a * f + b * v for f, v in zip(self.filt, vals)]
            fe = tuple(self.filt[:len(ev)])
            fz0, fz1, fr = self.filt[3:]
        else:
            fe, (fz0, fz1, fr) = ev, reg
        if self.integral:
            P = self.Pbar
            q0, q1, q2 = fe
            e_dz = sqrt(q0 * (P[0] * q0 + 2.0 * (P[1] * q1 + P[2] * q2))
                        + q1 * (P[4] * q1 + 2.0 * P[5] * q2) + P[8] * q2 * q2)
        else:
            e_dz = sqrt(fe[0] * fe[0] + fe[1] * fe[1]) if self.any_filter else e_norm
        floor = 0.0
        if self.any_floor:
            floor = p['epsilon_a']
            if composite:
                a = self._filter_pole(dt_s)
                g = (1.0 - a) / (1.0 + a)
                P = self.Pbar
                s2a, s2q = est.sigma2
                floor = floor + p['noise_floor_k'] * sqrt(g * (P[0] * s2a + P[4] * s2q))
            elif self.any_noise:
                # what the filter removed is the noise (and the fast part of the transients)
                bn, gain = self._noise_pole(dt_s)
                d0, d1 = e0 - fe[0], e1 - fe[1]
                self.noise_var = bn * self.noise_var + (1.0 - bn) * (d0 * d0 + d1 * d1)
                self.noise_weight = bn * self.noise_weight + (1.0 - bn)
                nw = self.noise_weight
                if ops.batched:
                    with np.errstate(divide='ignore', invalid='ignore'):
                        est_var = np.where(nw > 0.0, self.noise_var / nw, 0.0)
                else:
                    est_var = self.noise_var / nw if nw > 0.0 else 0.0
                floor = floor + p['noise_floor_k'] * sqrt(est_var * gain)
        eps = self.eps
        if cls.normalised:
            m2 = p['m0'] * p['m0'] + (fz0 * fz0 + fz1 * fz1) + fr * fr
            m = sqrt(m2)
            in_dz = e_dz / m <= (eps + floor / m if self.any_floor else eps)
            dead_zone = eps * m + floor
        else:
            m2 = m = 1.0
            in_dz = e_dz <= eps
            dead_zone = eps if not ops.batched else eps + 0.0 * e_dz
        projecting = False if not ops.batched else np.zeros(self.B, dtype=bool)
        target = None
        if composite:
            pl = self._placement(dt_s)
            th_a, th_q, th_u = pl.gains(*est.theta)
            tz1 = -th_q / self.T11  # the placed gains in the paper's z coordinates
            target = (-th_a - tz1 * self.T10, tz1, th_u)
        if self.any_adapt:
            go = self.adapt & ~in_dz if ops.batched else (self.adapt and not in_dz)
            if ops.anywhere(go) or composite:
                if self.integral:
                    PB = self.PBbar
                    s_e = (fe[0] * PB[0] + fe[1] * PB[1] + fe[2] * PB[2]) * self.sgn
                else:
                    s_e = (fe[0] * self.PB0 + fe[1] * self.PB1) * self.sgn
                g_z = self.g_z
                gs = g_z * s_e
                kd0 = gs * fz0 * self._mask[0] / m2 if cls.normalised else gs * fz0 * self._mask[0]
                kd1 = gs * fz1 * self._mask[1] / m2 if cls.normalised else gs * fz1 * self._mask[1]
                if self.any_leak:
                    lk = p['sigma'] * (self.c_sigma + self.c_e * ops.fabs(s_e) / m)
                    kd0 = kd0 - g_z * lk * K_z0
                    kd1 = kd1 - g_z * lk * K_z1
                if composite:
                    kd0 = where(go, kd0, 0.0) + p['gamma_c'] * (target[0] - K_z0)
                    kd1 = where(go, kd1, 0.0) + p['gamma_c'] * (target[1] - K_z1)
                if self._mask[1] == 0.0:
                    (n0,), pz = step_components((K_z0,), (kd0,), dt_s, p['kz_max'], p['eps_p'],
                                                ops)
                    n1 = K_z1
                else:
                    (n0, n1), pz = step_components((K_z0, K_z1), (kd0, kd1), dt_s, p['kz_max'],
                                                   p['eps_p'], ops)
                sel = self.adapt if composite else go
                self.K_z0 = where(sel, n0, K_z0)
                self.K_z1 = where(sel, n1, K_z1)
                proj = pz
                if cls.uses_kr or composite:
                    g_r = self.g_r
                    krd = -g_r * s_e * fr / m2 if cls.normalised else -g_r * s_e * fr
                    gain_old = K_u if composite else K_r
                    if self.any_leak:
                        krd = krd - g_r * lk * gain_old
                    if composite:
                        krd = where(go, krd, 0.0) + p['gamma_c'] * (target[2] - gain_old)
                    (nr,), pr = step_components((gain_old,), (krd,), dt_s,
                                                p['ku_max'] if composite else p['kr_max'],
                                                p['eps_p'], ops)
                    if composite:
                        self.K_u = where(sel, nr, K_u)
                    else:
                        self.K_r = where(sel, nr, K_r)
                    proj = proj | pr if ops.batched else (proj or pr)
                if cls.uses_ki:
                    g_i = self.g_i
                    kid = g_i * s_e * self.x_i / m2 if cls.normalised else g_i * s_e * self.x_i
                    if self.any_leak:
                        kid = kid - g_i * lk * K_i
                    (ni,), pi = step_components((K_i,), (kid,), dt_s, p['ki_max'], p['eps_p'],
                                                ops)
                    self.K_i = where(sel, ni, K_i)
                    proj = proj | pi if ops.batched else (proj or pi)
                projecting = proj & sel if ops.batched else bool(proj and sel)
                self._guard_gains()
        if composite:
            est_out, change = tuple(est.theta), est.change
        else:
            est_out, change = (0.0, 0.0, 0.0), False
        out = StepResult(u_ad=u_ad, e0=e0, e1=e1, e_norm=e_norm, e_dz=e_dz, in_deadzone=in_dz,
                         projecting=projecting, K_z0=K_z0, K_z1=K_z1, K_r=K_r, K_i=K_i, K_u=K_u,
                         z_m0=zm0, z_m1=zm1, m=m, dead_zone=dead_zone, gain_z=self.g_z,
                         gain_r=self.g_r if cls.uses_kr else 0.0, estimate=est_out,
                         change=change)
        # advance the integrals and the reference model
        if cls.uses_ki:
            self.x_i = self.x_i + dt_s * (y0 - r)
        if self.integral:
            self.e_I = self.e_I + dt_s * e0
        if cls.nominal_reference:
            rows, bvec, g1 = self._nominal_loop(dt_s)
            if composite:
                self.zeta_prev = [nom[0], nom[1]]
            new = []
            for i in range(6):
                acc = bvec[i] * r
                for j, mij in rows[i]:
                    acc = acc + mij * nom[j]
                new.append(acc)
            self.nominal = new
            self.z_m0 = new[0]
            self.z_m1 = g1[0] * new[0] + g1[1] * new[1] + g1[5] * new[5]
        else:
            Ad, Bd = self._ref_model(dt_s)
            self.z_m0 = Ad[0] * zm0 + Ad[1] * zm1 + Bd[0] * r
            self.z_m1 = Ad[2] * zm0 + Ad[3] * zm1 + Bd[1] * r
        return out
