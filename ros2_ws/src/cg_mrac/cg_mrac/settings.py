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

"""Tunables of the adaptive laws, with ranges and units (declared once, used by code and node)."""
from __future__ import annotations

from dataclasses import dataclass

from cg_common.settings import setting, validate_settings

__all__ = ['ERROR_MODELS', 'MODIFICATIONS', 'MracSettings']

#: Robust modification of the update law: none, sigma (leakage) or e (error-scaled leakage).
MODIFICATIONS = ('none', 'sigma', 'e')
#: Error the laws adapt on: the paper's e = z - z_m (P from the 2-state A_m), or e-bar with the
#: baseline integral's error e_I (P-bar from the 3-state loop; cg_mrac.design.error_model).
ERROR_MODELS = ('paper', 'integral')


@dataclass(frozen=True)
class MracSettings:
    """
    Adaptation gains, dead zones, projection bounds and modifications of the adaptive laws.

    The default tuning meets the paper's Figure 3 at aft c.g. (square wave +/-0.05 rad, 20 s) and
    keeps the MRAC out of the loop at forward c.g. (see cg_analysis/test/test_paper.py).
    The un-normalised laws (paper, alpha_only, integral) use gamma_z, gamma_r, gamma_i and
    epsilon; the normalised laws (normalised, normalised_alpha, normalised_integral) use gamma_n,
    epsilon_n and m0 instead (docs/adaptive-laws.md). The defaults of these three are the tuning
    with which the normalised law serves 0.002 to 0.2 rad commands (docs/robustness-study.md).
    """

    gamma_z: float = setting(100.0, 'Adaptation gain of the state feedback gains K_z '
                             '(un-normalised laws)', unit='1/(rad^2 s)', lo=0.0, hi=1.0e6)
    gamma_r: float = setting(100.0, 'Adaptation gain of the reference feedforward gain K_r '
                             '(un-normalised laws)', unit='1/(rad^2 s)', lo=0.0, hi=1.0e6)
    epsilon: float = setting(0.02, 'Dead zone: no adaptation while |e| <= epsilon '
                             '(un-normalised laws)', unit='rad, rad/s', lo=0.0, hi=10.0)
    kz_max: float = setting(1.0, 'Projection bound on |K_z| (2-norm)', lo=0.0, lo_open=True,
                            hi=100.0)
    kr_max: float = setting(1.0, 'Projection bound on |K_r|', lo=0.0, lo_open=True, hi=100.0)
    eps_p: float = setting(0.1, 'Projection tolerance: the boundary layer starts at '
                           'theta_max/sqrt(1+eps_p)', lo=0.0, lo_open=True, hi=1.0)
    adaptation_enabled: bool = setting(True, 'Update the gains (false: hold them)')
    gamma_i: float = setting(100.0, 'Adaptation gain of the integral feedback gain K_i '
                             '(integral law)', unit='1/(rad^2 s^3)', lo=0.0, hi=1.0e6)
    ki_max: float = setting(1.0, 'Projection bound on |K_i| (integral laws)', unit='1/s',
                            lo=0.0, lo_open=True, hi=100.0)
    gamma_n: float = setting(2.0, 'Adaptation gain of the normalised laws (update divided by '
                             'm^2 = m0^2 + z^T z + r^2)', unit='1/s', lo=0.0, hi=1.0e6)
    epsilon_n: float = setting(0.2, 'Normalised dead zone: no adaptation while |e| / m <= '
                               'epsilon_n (normalised laws)', lo=0.0, hi=10.0)
    epsilon_a: float = setting(0.0, 'Absolute floor of the normalised dead zone: no adaptation '
                               'while |e| <= epsilon_n m + epsilon_a (normalised laws; set it '
                               'above the sensor noise in e)', unit='rad, rad/s', lo=0.0,
                               hi=10.0)
    noise_floor_k: float = setting(0.0, 'Noise-aware dead-zone floor: add k times the estimated '
                                   'noise in the filtered e (sqrt of a running mean of '
                                   '|e - e_filtered|^2, scaled to the filter) to the dead zone '
                                   '(normalised laws, adapt_filter_tau_s > 0; 0: off)',
                                   lo=0.0, hi=100.0)
    noise_window_s: float = setting(2.0, 'Time constant of the noise estimate of noise_floor_k',
                                    unit='s', lo=0.0, lo_open=True, hi=1000.0)
    m0: float = setting(0.002, 'Normalisation floor m0 of m^2 = m0^2 + z^T z + r^2 '
                        '(normalised laws)', unit='rad', lo=0.0, lo_open=True, hi=10.0)
    modification: str = setting('none', 'Robust modification: none, sigma (leakage -sigma K) or '
                                'e (leakage -sigma |e^T P B| K)', choices=MODIFICATIONS)
    sigma: float = setting(0.0, 'Leakage gain: each gain rate gets -gamma sigma K (sigma) or '
                           '-gamma sigma |s_e| K / m (e), s_e = e^T P B_z', lo=0.0, hi=1.0e3)

    adapt_filter_tau_s: float = setting(0.0, 'Adaptation signal filter: the dead zone, m and '
                                        'the update use e, z and r low-passed (first order, '
                                        'this time constant); 0: unfiltered', unit='s', lo=0.0,
                                        hi=10.0)
    error_model: str = setting('paper', 'Error the law adapts on: paper (e = z - z_m, P of '
                               'the 2-state reference model) or integral (e-bar = [e, e_I] '
                               'with the baseline integral, P-bar of the 3-state loop: the '
                               'Lyapunov design of the loop that flies)', choices=ERROR_MODELS)
    gamma_c: float = setting(1.0, 'Composite law: rate at which the gains follow the gains '
                             'placed from the estimate (pull time constant 1/gamma_c)',
                             unit='1/s', lo=0.0, hi=1.0e3)
    ku_max: float = setting(1.0, 'Projection bound on |K_u| (composite law: the gain on u_bl)',
                            lo=0.0, lo_open=True, hi=100.0)
    svf_bandwidth_rad_s: float = setting(10.0, 'Composite law: bandwidth of the state-variable '
                                         'filter of the estimator', unit='rad/s', lo=0.01,
                                         hi=1000.0)
    forget_time_s: float = setting(60.0, 'Composite law: memory of the estimator (exponential '
                                   'forgetting time constant)', unit='s', lo=0.01, hi=1.0e6)
    change_time_s: float = setting(1.0, 'Composite law: memory of the estimator while a change '
                                   'of the aircraft is detected', unit='s', lo=0.01, hi=1.0e6)
    change_window_s: float = setting(3.0, 'Composite law: window of the change test (mean and '
                                     'mean square of the a-priori residual)', unit='s',
                                     lo=0.01, hi=1.0e4)
    change_threshold: float = setting(0.08, 'Composite law: a change is detected while '
                                      'mean(residual)^2 > this * mean(residual^2) + '
                                      '(model_tolerance * signal)^2', lo=0.0, hi=1.0)
    model_tolerance: float = setting(0.02, 'Composite law: residual the change test tolerates, '
                                     'relative to the filtered signal (model error that is no '
                                     'change)', lo=0.0, hi=10.0)
    prior_weight: float = setting(30.0, 'Composite law: weight of the nominal (forward-c.g.) '
                                  'moment row as prior, times the regression noise variance '
                                  '(0: none)', lo=0.0, hi=1.0e9)
    estimate_margin: float = setting(0.5, 'Composite law: the estimate is kept within the '
                                     'forward-aft envelope of (a21, a22, b2) widened by this '
                                     'fraction of its span on each side', lo=0.0, hi=100.0)
    engage_time_s: float = setting(5.0, 'Engaging the augmentation: u_ad fades in from 0 over '
                                   'this time (0: at once); the reference model starts from '
                                   'the sensed state', unit='s', lo=0.0, hi=60.0)
    disengage_time_s: float = setting(5.0, 'Disengaging the augmentation: u_ad fades out to '
                                      'exactly 0 over this time (0: at once); the gains are '
                                      'held from the start of the fade', unit='s', lo=0.0,
                                      hi=60.0)
    engage_keep_gains: bool = setting(True, 'Engaging again: keep the gains of the last '
                                      'engagement (false: start them from zero)')

    def __post_init__(self) -> None:
        validate_settings(self)
