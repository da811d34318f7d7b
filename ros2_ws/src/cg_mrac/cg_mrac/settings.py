"""Tunables of the adaptive laws, with ranges and units (declared once, used by code and node)."""
from __future__ import annotations

from dataclasses import dataclass

from cg_plant.settings import setting, validate_settings

__all__ = ['MracSettings']


@dataclass(frozen=True)
class MracSettings:
    """Adaptation gains, dead zone and projection bounds of the robust MRAC.

    The default tuning meets the paper's Figure 3 at aft c.g. (square wave +/-0.05 rad, 20 s) and
    keeps the MRAC out of the loop at forward c.g. (see tests/test_paper_reproduction.py).
    """

    gamma_z: float = setting(100.0, 'Adaptation gain of the state feedback gains K_z',
                             unit='1/(rad^2 s)', lo=0.0, hi=1.0e6)
    gamma_r: float = setting(100.0, 'Adaptation gain of the reference feedforward gain K_r',
                             unit='1/(rad^2 s)', lo=0.0, hi=1.0e6)
    epsilon: float = setting(0.02, 'Dead zone: no adaptation while |e| <= epsilon',
                             unit='rad, rad/s', lo=0.0, hi=10.0)
    kz_max: float = setting(1.0, 'Projection bound on |K_z| (2-norm)', lo=0.0, lo_open=True,
                            hi=100.0)
    kr_max: float = setting(1.0, 'Projection bound on |K_r|', lo=0.0, lo_open=True, hi=100.0)
    eps_p: float = setting(0.1, 'Projection tolerance: the boundary layer starts at '
                           'theta_max/sqrt(1+eps_p)', lo=0.0, lo_open=True, hi=1.0)
    adaptation_enabled: bool = setting(True, 'Update the gains (false: hold them)')

    def __post_init__(self) -> None:
        validate_settings(self)
