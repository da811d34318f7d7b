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
Time-delay margin of a law and tuning: the largest input delay at which the loop stays stable.

``delay_verdict`` classifies one run (square wave of amplitude a, ``study_kernel``) as stable
(bounded, and in every half period of the last quarter the oscillation of alpha - r and of u dies
out: P4 <= ``floor`` a or P4 <= ``decay`` P3) and settled (P4 <= ``floor`` a throughout).
``search_margins`` brackets both margins per configuration by bisection generalised to ``points``
delays per round, in one ``run_batch`` a round. ``linear_delay_margin`` is the classical
DM = min over crossovers of phase margin / crossover of a fixed-gain sampled loop.
Why these tests, and the figures: docs/robustness-study.md, "The margin test".
"""
from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Any, Callable, Sequence

from cg_analysis.study_kernel import BatchResult, run_batch
from cg_mrac.design import design_mrac
from cg_plant.actuator import servo_model
from cg_plant.admire import pitch_model
from cg_plant.plant import zoh
from cg_sim.scenario import Scenario
import numpy as np
from scipy.optimize import brentq

__all__ = ['MarginResult', 'MarginTest', 'delay_verdict', 'linear_delay_margin',
           'scenario_delay_margin', 'search_margins', 'write_margin_figure']


@dataclass(frozen=True)
class MarginTest:
    """Thresholds of the stability test (module docstring); levels relative to |a|."""

    bound_rel: float = 10.0
    floor: float = 0.05
    decay: float = 0.95


@dataclass
class MarginResult:
    """
    Outcome of one configuration's search.

    margin_s : the largest delay found stable (s); 0 if the run is unstable without delay.
    unstable_s : the smallest delay found unstable (s); inf if none up to the search's maximum.
    settled_s, unsettled_s : the same for settled (non-oscillatory).
    evaluations : (delay_s, stable, settled, reason) of every run, in delay order.
    note : '' or what broke the search's assumption (stable again above ``unstable_s``).
    gains_at_zero : (K_z alpha, K_z alpha_dot, K_i) at the end of the run without delay.
    """

    label: str
    margin_s: float
    unstable_s: float
    settled_s: float
    unsettled_s: float
    rounds: int
    evaluations: list[tuple[float, bool, bool, str]] = field(default_factory=list)
    note: str = ''
    gains_at_zero: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def as_row(self) -> dict[str, Any]:
        """Plain-data form (JSON)."""
        return {'label': self.label, 'margin_s': self.margin_s, 'unstable_s': self.unstable_s,
                'settled_s': self.settled_s, 'unsettled_s': self.unsettled_s,
                'rounds': self.rounds, 'note': self.note,
                'gains_at_zero': list(self.gains_at_zero),
                'evaluations': [[float(d), bool(ok), bool(calm), why]
                                for d, ok, calm, why in self.evaluations]}


def delay_verdict(res: BatchResult, i: int, amplitude_rad: float,
                  test: MarginTest = MarginTest()) -> tuple[bool, bool, str]:
    """Return (stable, settled, reason) of scenario ``i`` of ``res`` (module docstring)."""
    amp = abs(amplitude_rad)
    if not math.isnan(res.t_frozen_s[i]):
        return False, False, f'unbounded (frozen at {res.t_frozen_s[i]:g} s)'
    if res.max_alpha[i] > test.bound_rel * amp:
        return False, False, (f'max |alpha| {res.max_alpha[i] / amp:.3g} a > '
                              f'{test.bound_rel:g} a')
    late = []
    for which, name in (('alpha', 'alpha - r'), ('u', 'u')):
        rng = res.quarter_range(which)[i]
        W = rng.shape[0]
        q = max(1, W // 4)
        p3, p4 = rng[-q:, 2], rng[-q:, 3]
        live = (p4 > test.floor * amp) & (p4 > test.decay * p3)
        if live.any():
            j = int(np.flatnonzero(live)[0])
            return False, False, (f'{name} oscillation not dying out: P4 {p4[j] / amp:.3g} a, '
                                  f'P4/P3 {p4[j] / p3[j]:.3f} > {test.decay:g} in half period '
                                  f'{W - q + j + 1}')
        late.append(float(np.max(p4)) / amp)
    settled = max(late) <= test.floor
    return True, settled, (f'{"settled" if settled else "stable, ringing"} (late P4 of alpha - '
                           f'r <= {late[0]:.3g} a, of u <= {late[1]:.3g} a; max |u| '
                           f'{res.max_u[i] / amp:.3g} a)')


def _with_delay(sc: Scenario, delay_s: float) -> Scenario:
    return sc.replace(name=f'{sc.name}@{delay_s:.6g}s', plant={'input_delay_s': float(delay_s)})


def _bracket(evals: dict[float, tuple[bool, bool, str]], k: int = 0) -> tuple[float, float]:
    """(largest delay passing below the smallest failing, smallest failing); k 0: stable."""
    bad = [d for d, v in evals.items() if not v[k]]
    hi = min(bad) if bad else math.inf
    good = [d for d, v in evals.items() if v[k] and d < hi]
    return (max(good) if good else 0.0), hi


def _interior(lo: float, hi: float, tol_s: float, points: int) -> list[float]:
    if math.isinf(hi) or hi - lo <= tol_s or hi == 0.0:
        return []
    return [float(d) for d in np.linspace(lo, hi, points + 2)[1:-1]]


def search_margins(scenarios: Sequence[Scenario], labels: Sequence[str], *, max_delay_s: float,
                   tol_s: float, points: int = 1, test: MarginTest = MarginTest(),
                   max_rounds: int = 40,
                   log: Callable[[str], None] | None = None) -> list[MarginResult]:
    """
    Search the delay margin of every scenario (its ``input_delay_s`` is replaced).

    Parameters
    ----------
    scenarios : sequence of Scenario
        One run per configuration (same dt_s and duration: one kernel batch per round); the
        command must be a square wave (its half period is the statistics window).
    labels : sequence of str
        A name per scenario, for the results and the log.
    max_delay_s : float
        Largest delay tried (s); a configuration still stable there has margin >= it.
    tol_s : float
        Stop once the bracket of each configuration is at most this wide (s).
    points : int
        Delays per configuration and round (1: bisection).
    test : MarginTest
        Thresholds of ``delay_verdict``.
    max_rounds : int
        Safety stop.
    log : callable, optional
        Gets one line per round.

    """
    if len(labels) != len(scenarios) or not scenarios:
        raise ValueError(f'search_margins needs one label per scenario, at least one; found '
                         f'{len(scenarios)} scenarios, {len(labels)} labels')
    for sc in scenarios:
        if sc.reference.profile != 'square':
            raise ValueError(f'scenario {sc.name}: the margin test reads half periods of a square '
                             f'wave; found profile {sc.reference.profile!r}')
    if not (max_delay_s > 0.0 and tol_s > 0.0 and points >= 1):
        raise ValueError(f'need max_delay_s > 0, tol_s > 0, points >= 1; found {max_delay_s}, '
                         f'{tol_s}, {points}')
    periods = {sc.reference.period_s for sc in scenarios}
    if len(periods) > 1:
        raise ValueError(f'search_margins needs one command period; found {sorted(periods)}')
    evals: list[dict[float, tuple[bool, bool, str]]] = [{} for _ in scenarios]
    gains = [(0.0, 0.0, 0.0)] * len(scenarios)
    todo = [[float(d) for d in np.linspace(0.0, max_delay_s, points + 2)] for _ in scenarios]
    rounds = 0
    while any(todo) and rounds < max_rounds:
        rounds += 1
        batch = [(i, d) for i, ds in enumerate(todo) for d in ds]
        res = run_batch([_with_delay(scenarios[i], d) for i, d in batch],
                        window_s=scenarios[0].reference.period_s / 2)
        for j, (i, d) in enumerate(batch):
            evals[i][d] = delay_verdict(res, j, scenarios[i].reference.amplitude_rad, test)
            if d == 0.0:
                gains[i] = (float(res.K_z[j, -1, 0]), float(res.K_z[j, -1, 1]),
                            float(res.K_i[j, -1]))
        todo = [sorted(set(_interior(*_bracket(ev, 0), tol_s, points))
                       | set(_interior(*_bracket(ev, 1), tol_s, points))) for ev in evals]
        if log is not None:
            log(f'margin: round {rounds}, {len(batch)} runs: ' + '; '.join(
                f'{labels[i]} stable [{_bracket(ev)[0] * 1e3:.2f}, '
                f'{_bracket(ev)[1] * 1e3:.2f}], settled [{_bracket(ev, 1)[0] * 1e3:.2f}, '
                f'{_bracket(ev, 1)[1] * 1e3:.2f}] ms' for i, ev in enumerate(evals)))
    out = []
    for i, ev in enumerate(evals):
        notes = []
        for k, word in ((0, 'stable'), (1, 'settled')):
            hi = _bracket(ev, k)[1]
            above = sorted(d for d, v in ev.items() if v[k] and d > hi)
            if above:
                at = (f'{above[0] * 1e3:.2f} ms' if len(above) == 1 else
                      f'{len(above)} delays from {above[0] * 1e3:.2f} to {above[-1] * 1e3:.2f} ms')
                notes.append(f'{word} again at {at}, above the first delay found not {word}')
        out.append(MarginResult(labels[i], *_bracket(ev, 0), *_bracket(ev, 1), rounds,
                                [(d, *v) for d, v in sorted(ev.items())], '; '.join(notes),
                                gains[i]))
    return out


def linear_delay_margin(Kx, k_i: float, A, B, dt_s: float,
                        servo_bandwidth_rad_s: float | None = None) -> tuple[float, float, float]:
    """
    Return (delay margin (s), crossover (rad/s), phase margin (rad)) of a fixed-gain loop.

    The sampled loop u_k = -Kx x_k - k_i I_k, I_{k+1} = I_k + dt alpha_k, around the ZOH plant
    (A, B) (behind a first-order servo if a bandwidth is given), broken at the plant input:
    L(z) = Kx G(z) + k_i dt / (z - 1) G_alpha(z), z = e^{j w dt}. Every crossover |L| = 1 gives
    phase margin PM = pi + arg L and DM = PM / w; the smallest DM is returned (inf if |L| never
    crosses 1 below the Nyquist frequency).
    """
    Kx = np.asarray(Kx, dtype=float).ravel()
    if servo_bandwidth_rad_s is None:
        Ad, Bd = zoh(A, B, dt_s)
    else:
        Ad, Bd = zoh(*servo_model(A, B, servo_bandwidth_rad_s), dt_s)
    n = Ad.shape[0]
    eye = np.eye(n)

    def loop(w: float) -> complex:
        z = np.exp(1j * w * dt_s)
        G = np.linalg.solve(z * eye - Ad, Bd[:, 0])
        return complex(Kx @ G[:2] + k_i * dt_s / (z - 1.0) * G[0])

    w = np.geomspace(1e-3, 0.999 * math.pi / dt_s, 20000)
    mag = np.array([abs(loop(v)) for v in w]) - 1.0
    best = (math.inf, math.nan, math.nan)
    for i in np.flatnonzero(mag[:-1] * mag[1:] < 0.0):
        wc = brentq(lambda v: abs(loop(v)) - 1.0, w[i], w[i + 1], xtol=1e-12)
        pm = (math.pi + np.angle(loop(wc))) % (2.0 * math.pi)
        if pm / wc < best[0]:
            best = (pm / wc, wc, pm)
    return best


def scenario_delay_margin(sc: Scenario, gains: tuple[float, float, float] = (0.0, 0.0, 0.0)
                          ) -> tuple[float, float, float]:
    """``linear_delay_margin`` of a scenario's baseline (+ MRAC gains K_z, K_i frozen), its c.g."""
    ctrl = sc.baseline.make_controller()
    A, B = pitch_model(sc.plant.cg_s_start)
    Kx = ctrl.design.K[0] + np.array(gains[:2]) @ design_mrac().T
    bw = sc.plant.servo_bandwidth_rad_s if sc.plant.servo_enabled else None
    return linear_delay_margin(Kx, sc.baseline.k_i + gains[2], A, B, sc.plant.dt_s, bw)


def write_margin_figure(path, results: Sequence[MarginResult],
                        scenarios: Sequence[Scenario]) -> None:
    """
    Draw the margins (bars) and, per configuration, alpha - r and u at the margins and above.

    The runs of each configuration are at its settled margin, its margin and its first unstable
    delay (as the search classified them), rerun with histories.
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    n = len(results)
    fig = plt.figure(figsize=(10.0, 2.0 + 1.9 * n))
    grid = fig.add_gridspec(n + 1, 2, height_ratios=[0.5 + 0.25 * n] + [1.0] * n)
    ax0 = fig.add_subplot(grid[0, :])
    ys = np.arange(n)
    ax0.barh(ys - 0.2, [r.margin_s * 1e3 for r in results], height=0.4, color='tab:green',
             label='delay margin (stable)')
    ax0.barh(ys + 0.2, [r.settled_s * 1e3 for r in results], height=0.4, color='tab:blue',
             label='settled margin (non-oscillatory)')
    for y, r in zip(ys, results):
        ax0.text(r.margin_s * 1e3, y - 0.2, f' {r.margin_s * 1e3:.1f} ms', va='center',
                 fontsize=7)
        ax0.text(r.settled_s * 1e3, y + 0.2, f' {r.settled_s * 1e3:.1f} ms', va='center',
                 fontsize=7)
    ax0.legend(fontsize=7, loc='lower right')
    ax0.set_yticks(ys, [r.label for r in results], fontsize=8)
    ax0.invert_yaxis()
    ax0.set_xlabel('time-delay margin (ms)')
    ax0.set_xlim(0, 1.25 * max(r.margin_s for r in results) * 1e3)
    for k, (r, sc) in enumerate(zip(results, scenarios)):
        delays = [d for d in (r.settled_s, r.margin_s, r.unstable_s) if math.isfinite(d)]
        res = run_batch([_with_delay(sc, d) for d in delays],
                        window_s=sc.reference.period_s / 2, record=True)
        t = np.arange(res.n_steps)[::10] * res.dt_s
        ax_e, ax_u = fig.add_subplot(grid[k + 1, 0]), fig.add_subplot(grid[k + 1, 1])
        for j in reversed(range(len(delays))):  # the calmer runs drawn over the others
            d, colour = delays[j], ('tab:blue', 'tab:green', 'tab:red')[j]
            h = res.history
            label = f'{d * 1e3:.2f} ms ' + ('(settled)', '(margin)', '(first unstable)')[j]
            ax_e.plot(t, (h['alpha'][j] - h['r'][j])[::10], lw=0.5, color=colour, label=label)
            ax_u.plot(t, h['u'][j][::10], lw=0.5, color=colour)
        amp = abs(sc.reference.amplitude_rad)
        ax_e.set_ylim(-4 * amp, 4 * amp)
        ax_u.set_ylim(-10 * amp, 10 * amp)
        ax_e.set_ylabel('alpha - r (rad)', fontsize=7)
        ax_u.set_ylabel('u (rad)', fontsize=7)
        ax_e.set_title(r.label, fontsize=8, loc='left')
        ax_e.legend(fontsize=6, loc='upper right')
        if k == n - 1:
            ax_e.set_xlabel('t (s)')
            ax_u.set_xlabel('t (s)')
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
