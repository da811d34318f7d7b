"""Adaptive laws as stateful objects with one ``step(measurement, r, dt_s)`` call per sample.

The paper's robust MRAC (eq. (9)): with z = T x, e = z - z_m and s_e = e^T P B_z,
    K_z_dot = Proj(K_z,  gamma_z sgn(lambda) s_e z^T)      if |e| > epsilon, else 0
    K_r_dot = Proj(K_r, -gamma_r sgn(lambda) s_e r)        if |e| > epsilon, else 0
    u_ad = -K_z z + K_r r.
Discretisation at step k: u_ad uses the gains K_k; the gains advance by forward Euler with the
projection (then radial clipping, see projection.euler_step); z_m advances by the exact ZOH of
(A_m, B_m). Variants (normalised, alpha-only, integral feedback, sigma/e-modification) subclass
``AdaptiveLaw`` and override ``_rates``.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from cg_mrac.design import MracDesign, design_mrac
from cg_mrac.projection import euler_step
from cg_mrac.settings import MracSettings
from cg_plant.plant import zoh
from cg_plant.settings import with_changes
from cg_plant.validation import as_finite_array, check_scalar

__all__ = ['LAWS', 'AdaptiveLaw', 'MracOutput', 'MracState', 'PaperMrac', 'make_law']


@dataclass(frozen=True)
class MracState:
    """The law's whole state: gains and the reference-model state z_m."""

    K_z: np.ndarray
    K_r: float
    z_m: np.ndarray

    @classmethod
    def zero(cls) -> 'MracState':
        return cls(K_z=np.zeros(2), K_r=0.0, z_m=np.zeros(2))


@dataclass(frozen=True)
class MracOutput:
    """One MRAC sample. u_ad (rad) and the gains are the ones applied at this step.

    e = z - z_m (rad, rad/s); in_deadzone: |e| <= epsilon; projecting: a projection bound acted.
    """

    u_ad: float
    e: np.ndarray
    e_norm: float
    K_z: np.ndarray
    K_r: float
    z_m: np.ndarray
    in_deadzone: bool
    projecting: bool


class AdaptiveLaw:
    """Base of the adaptive laws: reference model, dead zone, projection and the output.

    Parameters
    ----------
    settings : MracSettings, optional
    design : MracDesign, optional
        Default ``design_mrac()`` (forward-c.g. design, Q_lyap = I).
    """

    name = 'base'

    def __init__(self, settings: MracSettings | None = None,
                 design: MracDesign | None = None) -> None:
        self.settings = settings if settings is not None else MracSettings()
        self.design = design if design is not None else design_mrac()
        self._disc: dict[float, tuple[np.ndarray, np.ndarray]] = {}
        self.state = MracState.zero()

    def reset(self) -> None:
        """Zero the gains and the reference-model state."""
        self.state = MracState.zero()

    def reset_gains(self) -> None:
        """Zero the gains, keeping the reference model running."""
        self.state = replace(self.state, K_z=np.zeros(2), K_r=0.0)

    def update_settings(self, **changes) -> MracSettings:
        """Validate and apply new settings from the next step on; raises on a bad value."""
        self.settings = with_changes(self.settings, **changes)
        return self.settings

    def _ref_model(self, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
        if dt_s not in self._disc:
            Ad, Bd = zoh(self.design.A_m, self.design.B_m, dt_s)
            self._disc[dt_s] = (Ad, Bd[:, 0])
        return self._disc[dt_s]

    def _rates(self, e: np.ndarray, z: np.ndarray, r: float) -> tuple[np.ndarray, float]:
        """Unprojected (K_z_dot, K_r_dot) outside the dead zone."""
        raise NotImplementedError

    def _control(self, z: np.ndarray, r: float) -> float:
        return float(-(self.state.K_z @ z) + self.state.K_r * r)

    def step(self, measurement, r: float, dt_s: float) -> MracOutput:
        """Compute u_ad for the sensed [alpha, q] and reference ``r`` (rad), then adapt by ``dt_s``."""
        x = as_finite_array('measurement', measurement, (2,))
        r = check_scalar('r', r)
        dt_s = check_scalar('dt_s', dt_s, lo=0.0, lo_open=True)
        st, cfg = self.state, self.settings
        z = self.design.T @ x
        e = z - st.z_m
        e_norm = float(np.sqrt(e @ e))
        u_ad = self._control(z, r)
        in_dz = e_norm <= cfg.epsilon
        K_z, K_r, projecting = st.K_z, st.K_r, False
        if cfg.adaptation_enabled and not in_dz:
            kz_dot, kr_dot = self._rates(e, z, r)
            K_z, p_z = euler_step(st.K_z, kz_dot, dt_s, cfg.kz_max, cfg.eps_p)
            K_r_v, p_r = euler_step(np.array([st.K_r]), np.array([kr_dot]), dt_s, cfg.kr_max,
                                    cfg.eps_p)
            K_r = float(K_r_v[0])
            projecting = p_z or p_r
        Ad, Bd = self._ref_model(dt_s)
        out = MracOutput(u_ad=u_ad, e=e, e_norm=e_norm, K_z=st.K_z, K_r=st.K_r, z_m=st.z_m,
                         in_deadzone=in_dz, projecting=projecting)
        self.state = MracState(K_z=K_z, K_r=K_r, z_m=Ad @ st.z_m + Bd * r)
        return out


class PaperMrac(AdaptiveLaw):
    """The paper's robust MRAC: Lyapunov update laws with projection and dead zone (eq. (9))."""

    name = 'paper'

    def _rates(self, e: np.ndarray, z: np.ndarray, r: float) -> tuple[np.ndarray, float]:
        cfg, d = self.settings, self.design
        s_e = float(e @ d.PB) * d.sgn_lambda
        return cfg.gamma_z * s_e * z, -cfg.gamma_r * s_e * r


#: Law name (the MRAC node's ``law`` parameter) -> class.
LAWS: dict[str, type[AdaptiveLaw]] = {PaperMrac.name: PaperMrac}


def make_law(name: str = 'paper', settings: MracSettings | None = None,
             design: MracDesign | None = None) -> AdaptiveLaw:
    """Instantiate the adaptive law called ``name`` (see ``LAWS``)."""
    if name not in LAWS:
        raise ValueError(f'unknown adaptive law {name!r}; expected one of {sorted(LAWS)}')
    return LAWS[name](settings, design)
