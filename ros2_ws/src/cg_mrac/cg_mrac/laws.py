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

from dataclasses import dataclass
import math

from typing import Any

from cg_common.errors import ParameterError
from cg_common.settings import setting, validate_settings, with_changes
from cg_common.validation import as_finite_array, check_scalar
from cg_mrac.design import design_mrac, MracDesign
from cg_mrac.elementwise import SCALAR
from cg_mrac.law_core import LawCore
from cg_mrac.settings import MracSettings
import numpy as np

__all__ = [
    'LAWS', 'RECOMMENDED_LAW', 'AdaptiveLaw', 'AlphaOnlyMrac', 'CompositeMrac', 'IntegralMrac',
    'MracNodeSettings', 'MracOutput', 'MracState', 'NormalisedAlphaOnlyMrac',
    'NormalisedIntegralMrac', 'NormalisedMrac', 'NormalisedNominalMrac', 'PaperMrac',
    'law_settings', 'make_law',
]


@dataclass(frozen=True)
class MracState:
    """
    The law's gains and reference-model state, one scenario (a view of ``LawCore``'s state).

    K_z (2,), K_r, K_i, K_u are the adaptive gains (K_u: the composite law's gain on u_bl);
    z_m (2,) the reference model's z; x_i = int (alpha - r) dt (rad s, integral laws); e_I =
    int e_alpha dt (rad s, error_model integral); estimate (3,) the composite law's (a21, a22,
    b2) (zeros for the others). Setting ``law.state`` to a new MracState sets these and keeps
    everything else (filters, nominal loop, estimator memory).
    """

    K_z: np.ndarray
    K_r: float
    z_m: np.ndarray
    K_i: float = 0.0
    x_i: float = 0.0
    e_I: float = 0.0
    K_u: float = 0.0
    estimate: tuple = (0.0, 0.0, 0.0)

    @classmethod
    def zero(cls) -> 'MracState':
        """All gains, the reference model and the integrals at zero."""
        return cls(K_z=np.zeros(2), K_r=0.0, z_m=np.zeros(2))


@dataclass(frozen=True)
class MracOutput:
    """
    One MRAC sample. u_ad (rad) and the gains are the ones applied at this step.

    e = z - z_m (rad, rad/s); e_norm = |e|; e_dz: the error norm the dead zone compares (|e|,
    or sqrt(e-bar^T P-bar e-bar) with error_model integral; of the low-passed error when
    adapt_filter_tau_s > 0); in_deadzone: e_dz <= dead_zone; projecting: a projection bound
    acted; K_i: integral feedback gain, K_u: the composite law's gain on u_bl (0 for laws
    without them); m: normalising signal (1 if none).

    The same for every law (what /mrac/output carries): gain_z, gain_r are the adaptation gains
    of this step's K_z and K_r updates (gamma_z, gamma_r; gamma_n for the normalised laws, whose
    rates are further divided by m^2; gain_r = 0 for laws without K_r). dead_zone is the level
    the dead-zone test compares e_dz with at this step: epsilon, or epsilon_n m + floor for the
    normalised laws. estimate: the composite law's (a21, a22, b2) (1/s^2, 1/s, 1/s^2, delta
    form; zeros for the other laws) and change: its estimator is relearning after a change.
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
    e_dz: float = 0.0
    K_u: float = 0.0
    estimate: tuple = (0.0, 0.0, 0.0)
    change: bool = False


class AdaptiveLaw:
    """
    Base of the adaptive laws: reference model, dead zone, projection, modifications.

    A subclass chooses its structure with class attributes: ``kz_mask`` (which entries of K_z
    adapt), ``uses_kr`` (reference feedforward), ``uses_ki`` (integral feedback) and
    ``normalised`` (divide by m^2, dead zone on |e| / m), ``uses_input`` (z2 includes the
    force term b1 u of the previous sample's elevator, so z2 is the plant's alpha_dot),
    ``nominal_reference`` (the reference model is the nominal closed loop, not A_m) and
    ``composite`` (the gains also follow the gains placed from an online estimate of the
    moment row, and the feedforward regressor is u_bl); ``tuning`` holds its own defaults
    (``law_settings``). The maths of one sample is ``cg_mrac.law_core.LawCore``, the same code
    the batched study kernel runs.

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
    composite = False
    #: The law's own tuning: MracSettings fields whose value differs from the shared default.
    tuning: dict[str, Any] = {}

    def __init__(self, settings: MracSettings | None = None,
                 design: MracDesign | None = None) -> None:
        settings = settings if settings is not None else MracSettings(**self.tuning)
        self.design = design if design is not None else design_mrac()
        try:
            self.core = LawCore(type(self), [settings], self.design, SCALAR)
        except ValueError as err:
            raise ParameterError(str(err)) from None

    @property
    def settings(self) -> MracSettings:
        """Return the active settings."""
        return self.core.settings[0]

    def reset(self) -> None:
        """Zero the gains, the reference-model state, the integrals and the estimator."""
        self.core.reset()

    @property
    def gain_names(self) -> tuple[str, ...]:
        """Return the names of this law's adaptive gains: K_z, then K_r, K_i or K_u."""
        return ('K_z',) + (('K_r',) if self.uses_kr else ()) + (
            ('K_i',) if self.uses_ki else ()) + (('K_u', 'estimate') if self.composite else ())

    def start_from(self, measurement, r: float, dt_s: float, u_prev: float = 0.0) -> None:
        """
        Start the reference model at the sensed [alpha, q] (rad, rad/s) for r, u_prev (rad).

        ``dt_s`` (s): the sample time that follows; the gains are kept (``LawCore.start_from``).
        """
        y0, y1 = (float(v) for v in as_finite_array('measurement', measurement, (2,)))
        self.core.start_from(y0, y1, check_scalar('r', r),
                             check_scalar('u_prev', u_prev) if self.uses_input else 0.0,
                             check_scalar('dt_s', dt_s, lo=0.0, lo_open=True))

    def hold_gains(self, held: bool) -> None:
        """Hold the gains (the augmentation disengaged), or let them adapt again (False)."""
        self.core.hold_gains(held)

    def reset_gains(self) -> tuple[str, ...]:
        """
        Zero the gains (and the composite law's estimate), keeping the reference model running.

        Returns ``gain_names``: what was zeroed (the other gains are zero by structure).
        """
        self.core.reset_gains()
        return self.gain_names

    def update_settings(self, **changes) -> MracSettings:
        """Validate and apply new settings from the next step on; raises on a bad value."""
        new = with_changes(self.settings, **changes)
        try:
            self.core.set_settings([new])
        except ValueError as err:
            raise ParameterError(str(err)) from None
        return new

    def gains(self) -> tuple[float, float, float, float]:
        """(gamma for K_z, gamma for K_r, gamma for K_i, dead zone) of this law's settings."""
        cfg = self.settings
        if self.normalised:
            return cfg.gamma_n, cfg.gamma_n, cfg.gamma_n, cfg.epsilon_n
        return cfg.gamma_z, cfg.gamma_r, cfg.gamma_i, cfg.epsilon

    @property
    def state(self) -> MracState:
        """Return the gains and the reference model now (a copy)."""
        c = self.core
        est = tuple(float(v) for v in c.estimator.theta) if c.estimator is not None else (
            0.0, 0.0, 0.0)
        return MracState(K_z=np.array([c.K_z0, c.K_z1]), K_r=float(c.K_r),
                         z_m=np.array([c.z_m0, c.z_m1]), K_i=float(c.K_i), x_i=float(c.x_i),
                         e_I=float(c.e_I), K_u=float(c.K_u), estimate=est)

    @state.setter
    def state(self, st: MracState) -> None:
        c = self.core
        c.K_z0, c.K_z1 = float(st.K_z[0]), float(st.K_z[1])
        c.K_r, c.K_i, c.K_u = float(st.K_r), float(st.K_i), float(st.K_u)
        c.z_m0, c.z_m1 = float(st.z_m[0]), float(st.z_m[1])
        c.x_i, c.e_I = float(st.x_i), float(st.e_I)

    def step(self, measurement, r: float, dt_s: float, u_prev: float = 0.0) -> MracOutput:
        """
        Compute u_ad for the sensed [alpha, q] and reference ``r`` (rad); adapt by ``dt_s``.

        ``u_prev`` (rad) is the elevator applied over the previous sample (/plant/applied u, or
        the surface deflection behind a servo; 0 at the first sample). Only the input-aware laws
        (``uses_input``) read it.
        """
        try:
            y0, y1 = (float(v) for v in measurement)
            ok = math.isfinite(y0) and math.isfinite(y1)
        except (TypeError, ValueError):
            ok = False
        if not ok:  # the full check, for its error message
            y0, y1 = (float(v) for v in as_finite_array('measurement', measurement, (2,)))
        r = check_scalar('r', r)
        dt_s = check_scalar('dt_s', dt_s, lo=0.0, lo_open=True)
        u_prev = check_scalar('u_prev', u_prev) if self.uses_input else 0.0
        o = self.core.step(y0, y1, r, u_prev, dt_s)
        return MracOutput(u_ad=float(o.u_ad), e=np.array([o.e0, o.e1]), e_norm=float(o.e_norm),
                          K_z=np.array([o.K_z0, o.K_z1]), K_r=float(o.K_r),
                          z_m=np.array([o.z_m0, o.z_m1]), in_deadzone=bool(o.in_deadzone),
                          projecting=bool(o.projecting), K_i=float(o.K_i), m=float(o.m),
                          gain_z=float(o.gain_z), gain_r=float(o.gain_r),
                          dead_zone=float(o.dead_zone), e_dz=float(o.e_dz), K_u=float(o.K_u),
                          estimate=tuple(float(v) for v in o.estimate), change=bool(o.change))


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


class CompositeMrac(NormalisedMrac):
    """
    Composite (direct + indirect) MRAC on the integrator-aware error (docs/adaptive-laws.md).

    u_ad = -K_z z + K_u u_bl, z the paper's z, u_bl the baseline's command (the law computes it
    from the nominal loop and e_I). An instrumental-variable estimate of the moment row
    (``cg_mrac.estimator``) gives the gains that place the loop's poles where the nominal loop
    has them (``cg_mrac.design.Placement``); the gains follow them at ``gamma_c`` and, outside
    the dead zone, also take the normalised gradient of s = e-bar^T P-bar B-bar (the Lyapunov
    design of the loop with the baseline integral, error_model integral). Reference model: the
    nominal closed loop; the dead zone's noise floor comes from the estimator's noise estimate
    (zero without noise).
    """

    name = 'composite'
    uses_kr = False
    uses_input = True
    nominal_reference = True
    composite = True
    tuning = {'error_model': 'integral', 'gamma_n': 0.05, 'epsilon_n': 0.2,
              'adapt_filter_tau_s': 0.03, 'noise_floor_k': 5.0, 'gamma_c': 1.0,
              'forget_time_s': 200.0}


#: The law docs/robustness-study.md recommends (``study headline``'s default; the demo flies it).
RECOMMENDED_LAW = 'composite'

#: Law name (the MRAC node's ``law`` parameter) -> class.
LAWS: dict[str, type[AdaptiveLaw]] = {cls.name: cls for cls in (
    PaperMrac, AlphaOnlyMrac, IntegralMrac, NormalisedMrac, NormalisedAlphaOnlyMrac,
    NormalisedIntegralMrac, NormalisedNominalMrac, CompositeMrac)}


@dataclass(frozen=True)
class MracNodeSettings:
    """The MRAC node's read-only parameters: which law of ``LAWS`` it runs, and its start."""

    law: str = setting('paper', 'Adaptive law (cg_mrac.laws.LAWS)', choices=tuple(sorted(LAWS)),
                       read_only=True)
    autostart: bool = setting(True, 'Lifecycle at start: configure and activate (engaged); '
                              'false: configure only (inactive: answering u_ad = 0, '
                              'disengaged, until ros2 lifecycle set /mrac activate)',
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
