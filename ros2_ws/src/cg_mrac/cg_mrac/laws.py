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
Adaptive laws as stateful objects with one ``step(measurement, r, dt_s)`` call per sample.

The paper's robust MRAC (eq. (9)): with z = T x, e = z - z_m and s_e = sgn(lambda) e^T P B_z,
    K_z_dot = Proj(K_z,  gamma_z s_e z)      if |e| > epsilon, else 0
    K_r_dot = Proj(K_r, -gamma_r s_e r)      if |e| > epsilon, else 0
    u_ad = -K_z z + K_r r.
Every law here is this update with a different regressor and scaling (docs/adaptive-laws.md):

- ``alpha_only``: K_z = [k_alpha, 0], K_r = 0 (the paper's closing suggestion).
- ``integral``: the feedforward K_r r is replaced by integral feedback -K_i x_i with
  x_i = int (alpha - r) dt (Lavretsky & Wise 2013, section 10), K_i_dot = Proj(gamma_i s_e x_i).
- ``normalised`` (and ``normalised_alpha``, ``normalised_integral``): every rate is divided by
  m^2 = m0^2 + z^T z + r^2 and the dead zone is taken on |e| / m (Ioannou & Sun 2012, ch. 4/9,
  carried to the state-space setting), with one gain gamma_n and dead zone epsilon_n.
- ``modification`` sigma / e (any law): the rate of every gain vector K gets
  -gamma sigma K (sigma) or -gamma sigma |s_e| K / m (e; m = 1 un-normalised).
- ``adapt_filter_tau_s`` = tau > 0 (any law): the dead zone, m and the update use e, z and r
  low-passed alike, f[k] = a f[k-1] + (1 - a) v[k], a = exp(-dt / tau) (u_ad uses z itself).

Discretisation at step k: u_ad uses the gains K_k; the gains advance by forward Euler with the
projection (then radial clipping, see projection.euler_step); z_m advances by the exact ZOH of
(A_m, B_m); x_i by forward Euler. The arithmetic of ``PaperMrac`` is bit-for-bit the one of the
original paper law (m = 1, masks of ones).
"""
from __future__ import annotations

from dataclasses import dataclass, replace
import math

from cg_common.settings import setting, validate_settings, with_changes
from cg_common.validation import as_finite_array, check_scalar
from cg_mrac.design import design_mrac, MracDesign, nominal_loop, NominalLoop
from cg_mrac.projection import euler_step
from cg_mrac.settings import MracSettings
from cg_plant.plant import zoh
import numpy as np

__all__ = ['LAWS', 'AdaptiveLaw', 'AlphaOnlyMrac', 'IntegralMrac', 'MracNodeSettings',
           'MracOutput', 'MracState', 'NormalisedAlphaOnlyMrac', 'NormalisedIntegralMrac',
           'NormalisedMrac', 'NormalisedNominalMrac', 'PaperMrac', 'law_settings', 'make_law']


@dataclass(frozen=True)
class MracState:
    """
    The law's whole state: gains, the reference-model state z_m and the integral x_i.

    K_z (2,), K_r, K_i are the adaptive gains; x_i = int (alpha - r) dt (rad s, integral laws);
    filt (5,) the low-passed [e, z, r] the adaptation uses (adapt_filter_tau_s > 0);
    nominal (6,) the state of the nominal-loop reference model (``cg_mrac.design.NominalLoop``;
    laws with ``nominal_reference``), z_m = G nominal; noise_var the running mean of
    |e - e_filtered|^2 (rad^2, noise_floor_k > 0) and noise_weight the same mean of 1, so that
    noise_var / noise_weight is unbiased from the first sample on (no start from zero).
    """

    K_z: np.ndarray
    K_r: float
    z_m: np.ndarray
    K_i: float = 0.0
    x_i: float = 0.0
    filt: np.ndarray | None = None
    nominal: np.ndarray | None = None
    noise_var: float = 0.0
    noise_weight: float = 0.0

    @classmethod
    def zero(cls) -> 'MracState':
        """All gains, the reference model, the integral and the filter at zero."""
        return cls(K_z=np.zeros(2), K_r=0.0, z_m=np.zeros(2), filt=np.zeros(5),
                   nominal=np.zeros(6))


@dataclass(frozen=True)
class MracOutput:
    """
    One MRAC sample. u_ad (rad) and the gains are the ones applied at this step.

    e = z - z_m (rad, rad/s); in_deadzone: the dead-zone test held (|e| <= epsilon, or
    |e| / m <= epsilon_n for the normalised laws; on the filtered signals when
    adapt_filter_tau_s > 0); projecting: a projection bound acted;
    K_i: integral feedback gain (0 for laws without it); m: normalising signal (1 if none).

    The same for every law (what /mrac/output carries): gain_z, gain_r are the adaptation gains
    of this step's K_z and K_r updates (gamma_z, gamma_r; gamma_n for the normalised laws, whose
    rates are further divided by m^2; gain_r = 0 for laws without K_r). dead_zone is the level
    the dead-zone test compares |e| with at this step (rad, rad/s, the units of e_norm): epsilon,
    or epsilon_n m for the normalised laws (m of this step), so in_deadzone is |e| <= dead_zone
    (to the rounding of |e| / m <= epsilon_n; |e| of the filtered e when adapt_filter_tau_s > 0).
    """

    u_ad: float
    e: np.ndarray
    e_norm: float
    K_z: np.ndarray
    K_r: float
    z_m: np.ndarray
    in_deadzone: bool
    projecting: bool
    K_i: float = 0.0
    m: float = 1.0
    gain_z: float = 0.0
    gain_r: float = 0.0
    dead_zone: float = 0.0


class AdaptiveLaw:
    """
    Base of the adaptive laws: reference model, dead zone, projection, modifications.

    A subclass chooses its structure with class attributes: ``kz_mask`` (which entries of K_z
    adapt), ``uses_kr`` (reference feedforward), ``uses_ki`` (integral feedback) and
    ``normalised`` (divide by m^2, dead zone on |e| / m), ``uses_input`` (z2 includes the
    force term b1 u of the previous sample's elevator, so z2 is the plant's alpha_dot) and
    ``nominal_reference`` (the reference model is the nominal closed loop, not A_m); ``tuning``
    holds its own defaults (``law_settings``).

    Parameters
    ----------
    settings : MracSettings, optional
    design : MracDesign, optional
        Default ``design_mrac()`` (forward-c.g. design, Q_lyap = I).

    """

    name = 'base'
    kz_mask: tuple[float, float] = (1.0, 1.0)
    uses_kr = True
    uses_ki = False
    normalised = False
    uses_input = False
    nominal_reference = False
    #: The law's own tuning: MracSettings fields whose value differs from the shared default.
    tuning: dict[str, float] = {}

    def __init__(self, settings: MracSettings | None = None,
                 design: MracDesign | None = None) -> None:
        self.settings = settings if settings is not None else MracSettings(**self.tuning)
        self.design = design if design is not None else design_mrac()
        self._disc: dict[float, tuple[np.ndarray, np.ndarray]] = {}
        self._loops: dict[float, NominalLoop] = {}
        self._filt: dict[tuple[float, float], float] = {}
        self._noise: dict[tuple[float, float, float], tuple[float, float]] = {}
        self._mask = np.array(self.kz_mask, dtype=float)
        self.state = MracState.zero()

    def reset(self) -> None:
        """Zero the gains, the reference-model state and the integral."""
        self.state = MracState.zero()

    @property
    def gain_names(self) -> tuple[str, ...]:
        """Return the names of this law's adaptive gains: K_z, then K_r or K_i (or neither)."""
        return ('K_z',) + (('K_r',) if self.uses_kr else ()) + (('K_i',) if self.uses_ki else ())

    def reset_gains(self) -> tuple[str, ...]:
        """
        Zero the gains, keeping the reference model (and the integral) running.

        Returns ``gain_names``: the gains that were zeroed (the others are zero by structure).
        """
        self.state = replace(self.state, K_z=np.zeros(2), K_r=0.0, K_i=0.0)
        return self.gain_names

    def update_settings(self, **changes) -> MracSettings:
        """Validate and apply new settings from the next step on; raises on a bad value."""
        self.settings = with_changes(self.settings, **changes)
        return self.settings

    def gains(self) -> tuple[float, float, float, float]:
        """(gamma for K_z, gamma for K_r, gamma for K_i, dead zone) of this law's settings."""
        cfg = self.settings
        if self.normalised:
            return cfg.gamma_n, cfg.gamma_n, cfg.gamma_n, cfg.epsilon_n
        return cfg.gamma_z, cfg.gamma_r, cfg.gamma_i, cfg.epsilon

    def _ref_model(self, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
        if dt_s not in self._disc:
            Ad, Bd = zoh(self.design.A_m, self.design.B_m, dt_s)
            self._disc[dt_s] = (Ad, Bd[:, 0])
        return self._disc[dt_s]

    def _nominal_loop(self, dt_s: float) -> NominalLoop:
        if dt_s not in self._loops:
            self._loops[dt_s] = nominal_loop(dt_s)
        return self._loops[dt_s]

    def _noise_pole(self, dt_s: float) -> tuple[float, float]:
        """(exp(-dt / noise_window_s), (1 - a) / (1 + a) of the filter pole a), cached."""
        cfg = self.settings
        key = (dt_s, cfg.noise_window_s, cfg.adapt_filter_tau_s)
        if key not in self._noise:
            a = self._filter_pole(dt_s)
            self._noise[key] = (math.exp(-dt_s / cfg.noise_window_s), (1.0 - a) / (1.0 + a))
        return self._noise[key]

    def _filter_pole(self, dt_s: float) -> float:
        """exp(-dt / tau) of the adaptation signal filter (cached per dt and tau)."""
        key = (dt_s, self.settings.adapt_filter_tau_s)
        if key not in self._filt:
            self._filt[key] = math.exp(-dt_s / key[1])
        return self._filt[key]

    def _control(self, z: np.ndarray, r: float) -> float:
        st = self.state
        if self.uses_ki:
            return float(-(st.K_z @ z) - st.K_i * st.x_i)
        return float(-(st.K_z @ z) + st.K_r * r)

    def _leak(self, gamma: float, s_e: float, m: float) -> float:
        """Leakage factor of the modification: rate -= factor * K."""
        cfg = self.settings
        if cfg.modification == 'sigma':
            return gamma * cfg.sigma
        if cfg.modification == 'e':
            return gamma * cfg.sigma * abs(s_e) / m
        return 0.0

    def step(self, measurement, r: float, dt_s: float, u_prev: float = 0.0) -> MracOutput:
        """
        Compute u_ad for the sensed [alpha, q] and reference ``r`` (rad); adapt by ``dt_s``.

        ``u_prev`` (rad) is the elevator applied over the previous sample (/plant/applied u;
        0 at the first sample). Only the input-aware laws (``uses_input``) read it.
        """
        x = as_finite_array('measurement', measurement, (2,))
        r = check_scalar('r', r)
        dt_s = check_scalar('dt_s', dt_s, lo=0.0, lo_open=True)
        st, cfg, d = self.state, self.settings, self.design
        g_z, g_r, g_i, eps = self.gains()
        z = d.T @ x
        if self.uses_input:
            # z2 = a11 alpha + a12 q + b1 u = alpha_dot of the plant, not of the design model
            z = np.array([z[0], z[1] + d.b_force * check_scalar('u_prev', u_prev)])
        z_m = st.z_m  # with nominal_reference: G nominal, kept by the previous step
        e = z - z_m
        e_norm = float(np.sqrt(e @ e))
        u_ad = self._control(z, r)
        e_a, z_a, r_a, e_a_norm, filt = e, z, r, e_norm, st.filt
        if cfg.adapt_filter_tau_s > 0.0:
            # the adaptation sees e, z and r low-passed alike (sensor noise averaged out)
            a = self._filter_pole(dt_s)
            prev = st.filt if st.filt is not None else np.zeros(5)
            filt = a * prev + (1.0 - a) * np.array([e[0], e[1], z[0], z[1], r])
            e_a, z_a, r_a = filt[0:2], filt[2:4], float(filt[4])
            e_a_norm = float(np.sqrt(e_a @ e_a))
        floor, noise_var, noise_weight = cfg.epsilon_a, st.noise_var, st.noise_weight
        if cfg.noise_floor_k > 0.0 and cfg.adapt_filter_tau_s > 0.0:
            # what the filter removed is the noise (and the fast part of the transients): its
            # running mean square, scaled to what passes the filter, sets the floor
            b, gain = self._noise_pole(dt_s)
            dev = e - e_a
            noise_var = b * st.noise_var + (1.0 - b) * float(dev @ dev)
            noise_weight = b * st.noise_weight + (1.0 - b)
            floor = floor + cfg.noise_floor_k * math.sqrt(noise_var / noise_weight * gain)
        if self.normalised:
            m2 = cfg.m0 * cfg.m0 + float(z_a @ z_a) + r_a * r_a
            m = math.sqrt(m2)
            in_dz = e_a_norm / m <= eps + floor / m
        else:
            m2 = m = 1.0
            in_dz = e_a_norm <= eps
        K_z, K_r, K_i, projecting = st.K_z, st.K_r, st.K_i, False
        if cfg.adaptation_enabled and not in_dz:
            s_e = float(e_a @ d.PB) * d.sgn_lambda
            kz_dot = g_z * s_e * (z_a * self._mask) / m2
            if cfg.modification != 'none':
                kz_dot = kz_dot - self._leak(g_z, s_e, m) * st.K_z
            K_z, projecting = euler_step(st.K_z, kz_dot, dt_s, cfg.kz_max, cfg.eps_p)
            if self.uses_kr:
                kr_dot = -g_r * s_e * r_a / m2
                if cfg.modification != 'none':
                    kr_dot = kr_dot - self._leak(g_r, s_e, m) * st.K_r
                K_r_v, p_r = euler_step(np.array([st.K_r]), np.array([kr_dot]), dt_s, cfg.kr_max,
                                        cfg.eps_p)
                K_r = float(K_r_v[0])
                projecting = projecting or p_r
            if self.uses_ki:
                ki_dot = g_i * s_e * st.x_i / m2
                if cfg.modification != 'none':
                    ki_dot = ki_dot - self._leak(g_i, s_e, m) * st.K_i
                K_i_v, p_i = euler_step(np.array([st.K_i]), np.array([ki_dot]), dt_s, cfg.ki_max,
                                        cfg.eps_p)
                K_i = float(K_i_v[0])
                projecting = projecting or p_i
        out = MracOutput(u_ad=u_ad, e=e, e_norm=e_norm, K_z=st.K_z, K_r=st.K_r, z_m=z_m,
                         in_deadzone=in_dz, projecting=projecting, K_i=st.K_i, m=m, gain_z=g_z,
                         gain_r=g_r if self.uses_kr else 0.0,
                         dead_zone=eps * m + floor if self.normalised else eps)
        x_i = st.x_i + dt_s * (float(x[0]) - r) if self.uses_ki else 0.0
        if self.nominal_reference:
            loop = self._nominal_loop(dt_s)
            nominal = st.nominal if st.nominal is not None else np.zeros(6)
            nominal = loop.M @ nominal + loop.b * r
            z_next = loop.G @ nominal
        else:
            Ad, Bd = self._ref_model(dt_s)
            nominal, z_next = st.nominal, Ad @ st.z_m + Bd * r
        self.state = MracState(K_z=K_z, K_r=K_r, z_m=z_next, K_i=K_i, x_i=x_i, filt=filt,
                               nominal=nominal, noise_var=noise_var,
                               noise_weight=noise_weight)
        return out


class PaperMrac(AdaptiveLaw):
    """The paper's robust MRAC: Lyapunov update laws with projection and dead zone (eq. (9))."""

    name = 'paper'


class AlphaOnlyMrac(AdaptiveLaw):
    """Alpha feedback only: K_z = [k_alpha, 0], K_r = 0; u_ad = -k_alpha alpha."""

    name = 'alpha_only'
    kz_mask = (1.0, 0.0)
    uses_kr = False


class IntegralMrac(AdaptiveLaw):
    """Integral feedback instead of reference feedforward: u_ad = -K_z z - K_i int(alpha - r)."""

    name = 'integral'
    uses_kr = False
    uses_ki = True


class NormalisedMrac(AdaptiveLaw):
    """The paper's structure with rates divided by m^2 and the dead zone on |e| / m."""

    name = 'normalised'
    normalised = True


class NormalisedAlphaOnlyMrac(AlphaOnlyMrac):
    """Alpha-only structure, normalised."""

    name = 'normalised_alpha'
    normalised = True


class NormalisedIntegralMrac(IntegralMrac):
    """Integral-feedback structure, normalised."""

    name = 'normalised_integral'
    normalised = True


class NormalisedNominalMrac(NormalisedMrac):
    """
    The normalised law made for noisy sensors (docs/adaptive-laws.md, "normalised_nominal").

    Differences from ``normalised``: z2 = a11 alpha + a12 q + b1 u_prev is the plant's alpha_dot
    (``uses_input``); the reference model is the nominal closed loop itself, forward-c.g. plant
    with its force term and the baseline with its integral (``nominal_reference``,
    ``cg_mrac.design.NominalLoop``), so e = 0 on the plateaus and for a healthy aircraft. Its
    own tuning (``tuning``): the adaptation uses e, z, r low-passed, and the dead zone has an
    absolute floor above the filtered sensor noise (docs/robustness-study.md).
    """

    name = 'normalised_nominal'
    uses_input = True
    nominal_reference = True
    tuning = {'gamma_n': 3.0, 'epsilon_n': 0.05, 'adapt_filter_tau_s': 0.03,
              'noise_floor_k': 5.0, 'modification': 'e', 'sigma': 0.5}


#: Law name (the MRAC node's ``law`` parameter) -> class.
LAWS: dict[str, type[AdaptiveLaw]] = {cls.name: cls for cls in (
    PaperMrac, AlphaOnlyMrac, IntegralMrac, NormalisedMrac, NormalisedAlphaOnlyMrac,
    NormalisedIntegralMrac, NormalisedNominalMrac)}


@dataclass(frozen=True)
class MracNodeSettings:
    """Which adaptive law of ``LAWS`` the MRAC node runs (its read-only ROS parameter ``law``)."""

    law: str = setting('paper', 'Adaptive law (cg_mrac.laws.LAWS)', choices=tuple(sorted(LAWS)),
                       read_only=True)

    def __post_init__(self) -> None:
        validate_settings(self)


def _law_class(name: str) -> type[AdaptiveLaw]:
    if name not in LAWS:
        raise ValueError(f'unknown adaptive law {name!r}; expected one of {sorted(LAWS)}')
    return LAWS[name]


def law_settings(name: str = 'paper', **changes) -> MracSettings:
    """Return the settings law ``name`` starts from (its ``tuning`` over the shared defaults)."""
    return MracSettings(**{**_law_class(name).tuning, **changes})


def make_law(name: str = 'paper', settings: MracSettings | None = None,
             design: MracDesign | None = None) -> AdaptiveLaw:
    """Instantiate the adaptive law called ``name`` (see ``LAWS``); settings default to its own."""
    return _law_class(name)(settings, design)
