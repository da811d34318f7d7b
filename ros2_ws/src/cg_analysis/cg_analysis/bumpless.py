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
How bumpless engaging and disengaging the augmentation is, in-process (issue 23, item 4).

Aft c.g., 0.05 rad square wave (period 20 s), the recommended law with converged gains: the
augmentation is disengaged mid-plateau at ``T_OFF_S`` and engaged again mid-plateau at
``T_ON_S`` (``Scenario.mrac_schedule``, ``cg_mrac.engagement``). Figures, per transition: the
largest elevator step max |u(k) - u(k-1)| in the 2 s from it against the largest in the 2 s
before it (the target: at most 1.5x); disengaged: max |alpha| against the baseline-only run's
over the same plateaus, and whether u_ad is exactly 0 after the fade; engaged again: how long
until the tracking error (half-period RMS of alpha - the nominal response) is back within the
bound of the study
(baseline-only RMS / ``Thresholds.target``), target within one period. With
sensor noise (``--noise``, the study's ``NOISE_STD`` multiple) the 2 s before a transition hold
the noise's steps; without it, a converged plateau holds almost none (about 1e-7 rad), so the
figures also give the step in rad and the square wave's own edge step as the scale, and the
ratio to the largest step of the run that stays engaged over the same 2 s (the same noise): what
the transition itself adds; and the transient in alpha, max |alpha - alpha of the run that stays
engaged| over the 5 s from the transition: the baseline's integral takes over (or gives back)
the share u_ad carried, so a longer fade makes it smaller.

    ./run.sh exec python -m cg_analysis.bumpless [--fades 0 1 5 10] [--noise 1 --seeds 5]
        [--figure PATH]
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
from typing import Any, Sequence

from cg_analysis.nominal import nominal_response
from cg_analysis.study_cases import NOISE_STD
from cg_analysis.study_metrics import Thresholds
from cg_mrac.laws import RECOMMENDED_LAW
from cg_sim.scenario import Scenario, SCENARIOS
from cg_sim.simulator import SimResult, simulate
import numpy as np

__all__ = ['PERIOD_S', 'STEP_RATIO', 'STEP_WINDOW_S', 'T_OFF_S', 'T_ON_S', 'measure', 'scenario']

#: The square wave's period (s) and the times of the two transitions (mid-plateau, s).
PERIOD_S = 20.0
T_OFF_S = 105.0
T_ON_S = 145.0
DT_S = 0.01
#: The largest elevator step in a transition, at most this times the largest in the 2 s before.
STEP_RATIO = 1.5
#: The length of the windows before and from a transition whose largest steps are compared (s).
STEP_WINDOW_S = 2.0
#: The tracking bound of the study's recoveries: the baseline-only error RMS / this.
TARGET = Thresholds().target


def scenario(fade_s: float, keep_gains: bool, *, law: str = RECOMMENDED_LAW,
             schedule: bool = True, noise: float = 0.0, seed: int = 0) -> Scenario:
    """
    Return the aft-c.g. square-wave run with the two transitions (``schedule``) and fades.

    ``noise``: the sensor noise, a multiple of the study's ``NOISE_STD``; ``seed`` its seed.
    """
    plant = {'dt_s': DT_S, 'noise_alpha_rad': noise * NOISE_STD[0],
             'noise_q_rad_s': noise * NOISE_STD[1], 'seed': seed}
    base = SCENARIOS['fig3_aft'].replace(duration_s=T_ON_S + 2 * PERIOD_S, plant=plant, law=law)
    mrac = dataclasses.replace(base.mrac, engage_time_s=fade_s, disengage_time_s=fade_s,
                               engage_keep_gains=keep_gains)
    return base.replace(mrac=mrac, mrac_schedule=((T_OFF_S, False), (T_ON_S, True))
                        if schedule else ())


def _steps(res: SimResult) -> np.ndarray:
    return np.abs(np.diff(res.u, prepend=res.u[0]))


def _window(res: SimResult, t0: float, t1: float) -> np.ndarray:
    return (res.t >= t0 - 1e-9) & (res.t < t1 - 1e-9)


def _error(res: SimResult) -> np.ndarray:
    """Return the tracking error: alpha - the nominal response (``cg_analysis.nominal``)."""
    return res.alpha - nominal_response(res.r, DT_S).alpha


def _half_period_rms(res: SimResult, t0: float) -> float:
    w = _window(res, t0, t0 + PERIOD_S / 2.0)
    return float(np.sqrt(np.mean(_error(res)[w] ** 2)))


def _recovery_s(res: SimResult, bound: float, t_on: float) -> float:
    """Time from ``t_on`` to the end of the last half period whose RMS error is over ``bound``."""
    half = PERIOD_S / 2.0
    err = _error(res)
    starts = np.arange(math.floor(t_on / half) * half, res.t[-1] + DT_S - half + 1e-9, half)
    over = 0.0
    for t0 in starts:
        w = _window(res, t0, t0 + half)
        if np.sqrt(np.mean(err[w] ** 2)) > bound:
            over = float(t0 + half - t_on)
    return over


def measure(fade_s: float, keep_gains: bool, *, law: str = RECOMMENDED_LAW, noise: float = 0.0,
            seed: int = 0) -> dict[str, Any]:
    """Fly the transitions with this fade time (s) and gain choice; return the figures."""
    sc = scenario(fade_s, keep_gains, law=law, noise=noise, seed=seed)
    res = simulate(sc)
    bl = simulate(sc.replace(mrac_enabled=False))
    engaged = simulate(sc.replace(mrac_schedule=()))  # no transition, the same noise
    steady = _steps(engaged)
    steps = _steps(res)
    out: dict[str, Any] = {'law': law, 'fade_s': fade_s, 'keep_gains': keep_gains,
                           'noise': noise, 'seed': seed}
    for name, t in (('off', T_OFF_S), ('on', T_ON_S)):
        # windows of one length (2 s): with noise, a longer one holds larger noise steps
        before = float(steps[_window(res, t - STEP_WINDOW_S, t)].max())
        during = float(steps[_window(res, t, t + STEP_WINDOW_S)].max())
        out[f'{name}_step_ratio'] = during / before
        out[f'{name}_step_rad'] = during
        # against the run that stays engaged, over the same 2 s: what the transition adds
        out[f'{name}_step_vs_engaged'] = during / float(
            steady[_window(res, t, t + STEP_WINDOW_S)].max())
        # the transient in alpha: off the run that stays engaged, over the 5 s from it
        w = _window(res, t, t + PERIOD_S / 4.0)
        out[f'{name}_alpha_dev'] = float(np.abs(res.alpha[w] - engaged.alpha[w]).max())
    # the scale of the loop's own steps: the square wave's edge in the period before
    out['edge_step_rad'] = float(steps[_window(res, T_OFF_S - PERIOD_S, T_OFF_S)].max())
    off = _window(res, T_OFF_S, T_ON_S)
    plateaus = _window(bl, 100.0, T_ON_S)
    out['off_max_alpha'] = float(np.abs(res.alpha[off]).max())
    out['baseline_max_alpha'] = float(np.abs(bl.alpha[plateaus]).max())
    faded = _window(res, T_OFF_S + fade_s + DT_S, T_ON_S)
    out['off_u_ad_exactly_0'] = bool(np.all(res.u_ad[faded] == 0.0))
    bound = _half_period_rms(bl, T_OFF_S - 5.0) / TARGET
    out['bound_rad'] = bound
    out['on_recovery_s'] = _recovery_s(res, bound, T_ON_S)
    return out


def _figure(path: str, fades: Sequence[float]) -> None:
    from cg_analysis.figures import plt
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    for keep, style in ((True, '-'), (False, '--')):
        for fade in fades:
            res = simulate(scenario(fade, keep))
            w = _window(res, T_OFF_S - 5.0, T_ON_S + 15.0)
            label = f'fade {fade:g} s, {"kept" if keep else "zero"} gains'
            axes[0].plot(res.t[w], res.alpha[w], style, lw=0.8, label=label)
            axes[1].plot(res.t[w], res.u_ad[w], style, lw=0.8)
            axes[2].plot(res.t[w], res.u[w], style, lw=0.8)
    bl = simulate(scenario(0.0, True).replace(mrac_enabled=False))
    w = _window(bl, T_OFF_S - 5.0, T_ON_S + 15.0)
    axes[0].plot(bl.t[w], bl.alpha[w], 'k:', lw=0.8, label='baseline only')
    for ax, name in zip(axes, ('alpha (rad)', 'u_ad (rad)', 'u (rad)')):
        ax.set_ylabel(name)
        for t in (T_OFF_S, T_ON_S):
            ax.axvline(t, color='0.6', lw=0.6)
        ax.grid(True, lw=0.3)
    axes[0].legend(fontsize=7, ncol=2)
    axes[2].set_xlabel('t (s)')
    axes[0].set_title(f'{RECOMMENDED_LAW}, aft c.g.: disengaged at {T_OFF_S:g} s, engaged at '
                      f'{T_ON_S:g} s')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: Sequence[str] | None = None) -> int:
    """Print the figures of each fade time and gain choice as JSON lines; optionally plot."""
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[1].split('\n')[0])
    p.add_argument('--fades', type=float, nargs='+', default=[0.0, 1.0, 5.0, 10.0],
                   help='fade times to fly (s)')
    p.add_argument('--law', default=RECOMMENDED_LAW)
    p.add_argument('--noise', type=float, default=0.0,
                   help="sensor noise, a multiple of the study's NOISE_STD (default 0)")
    p.add_argument('--seeds', type=int, default=1, help='noise seeds 0..N-1 (default 1)')
    p.add_argument('--figure', help='write the alpha / u_ad / u figure here (PNG)')
    a = p.parse_args(argv)
    for keep in (True, False):
        for fade in a.fades:
            for seed in range(a.seeds):
                print(json.dumps(measure(fade, keep, law=a.law, noise=a.noise, seed=seed)),
                      flush=True)
    if a.figure:
        _figure(a.figure, [f for f in a.fades if f in (0.0, 5.0)] or a.fades[:1])
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
