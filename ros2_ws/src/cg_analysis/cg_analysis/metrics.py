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
Metrics of closed-loop runs (bags or in-process simulations: both are ``SimResult``), one module.

Per run: per-step overshoot / rise time / settling time of alpha (python-control ``step_info``, via
``step_metrics``, on each constant segment of the command r), RMS model-following error |e|, RMS
difference from the nominal response (``cg_analysis.nominal``: forward c.g., baseline only, no
noise, the run's own r samples and the baseline tuning the run used) over the run and over its last
command period, control ripple (total variation of u_ad), gain extremes, time inside the dead zone,
the gain drift over the last command period and the MRAC fallback intervals (bags: the samples the
plant applied without u_ad, /plant/applied ``mrac_ok`` = 0). ``metrics_table`` renders them as
Markdown, ``as_json`` as plain data.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field
import math
from typing import Any, Mapping

from cg_analysis.nominal import nominal_response, sample_time
from cg_baseline.settings import BaselineSettings
from cg_sim.simulator import SimResult
import numpy as np

__all__ = ['RunMetrics', 'StepMetrics', 'as_json', 'command_steps', 'compute_metrics',
           'fallback_intervals', 'metrics_table', 'rms', 'rms_difference_last_period',
           'step_metrics']


def rms(x: np.ndarray) -> float:
    """Root mean square of ``x``."""
    x = np.asarray(x, dtype=float)
    return float(np.sqrt(np.mean(x * x))) if x.size else float('nan')


def step_metrics(t: np.ndarray, y: np.ndarray, y_final: float | None = None) -> dict[str, float]:
    """
    Overshoot (%), rise time (s, 10-90 %), settling time (s, 2 %) and peak of a step response.

    Uses python-control's ``step_info`` on the sampled response.
    """
    import control  # imported here: heavy, and only the metrics need it

    info = control.step_info(np.asarray(y, dtype=float), T=np.asarray(t, dtype=float),
                             yfinal=y_final)
    return {'overshoot_pct': float(info['Overshoot']), 'rise_time_s': float(info['RiseTime']),
            'settling_time_s': float(info['SettlingTime']), 'peak': float(info['Peak'])}


def rms_difference_last_period(t: np.ndarray, a: np.ndarray, b: np.ndarray,
                               period_s: float) -> float:
    """RMS of a - b over the last ``period_s`` seconds of the run."""
    t = np.asarray(t, dtype=float)
    mask = t >= t[-1] - period_s + 0.5 * (t[1] - t[0])
    return rms(np.asarray(a)[mask] - np.asarray(b)[mask])


@dataclass(frozen=True)
class StepMetrics:
    """One command step: time (s), from / to (rad), overshoot (%), rise and settling time (s)."""

    t_s: float
    r_from: float
    r_to: float
    overshoot_pct: float
    rise_time_s: float
    settling_time_s: float


@dataclass
class RunMetrics:
    """All metrics of one run (SI units; NaN where a metric does not apply)."""

    name: str
    n_samples: int
    dt_s: float
    duration_s: float
    mrac_active: bool
    steps: list[StepMetrics] = field(default_factory=list)
    mean_overshoot_pct: float = math.nan
    max_overshoot_pct: float = math.nan
    mean_rise_time_s: float = math.nan
    mean_settling_time_s: float = math.nan
    rms_e: float = math.nan
    rms_alpha_minus_nominal: float = math.nan
    rms_alpha_minus_nominal_last_period: float = math.nan
    last_period_s: float = math.nan
    tv_u_ad: float = 0.0
    max_abs_u: float = math.nan
    K_alpha_min: float = 0.0
    K_alpha_max: float = 0.0
    K_alphadot_min: float = 0.0
    K_alphadot_max: float = 0.0
    K_r_min: float = 0.0
    K_r_max: float = 0.0
    K_z_norm_max: float = 0.0
    deadzone_time_s: float = 0.0
    deadzone_fraction: float = math.nan
    gain_drift_last_period: float = 0.0
    K_final: tuple[float, float, float] = (0.0, 0.0, 0.0)
    mrac_fallbacks: list[tuple[float, float]] = field(default_factory=list)
    mrac_fallback_count: int | None = None
    mrac_fallback_time_s: float = math.nan
    #: (t_start, t_end) of each run of samples with the augmentation disengaged (engaged 0).
    mrac_disengaged: list[tuple[float, float]] = field(default_factory=list)

    def as_dict(self) -> dict[str, Any]:
        """Plain data (JSON friendly; NaN becomes None)."""
        def clean(v: Any) -> Any:
            if isinstance(v, float) and not math.isfinite(v):
                return None
            if isinstance(v, (list, tuple)):
                return [clean(x) for x in v]
            if isinstance(v, dict):
                return {k: clean(x) for k, x in v.items()}
            return v
        return clean(asdict(self))


def fallback_intervals(t: np.ndarray, mrac_ok: np.ndarray) -> list[tuple[float, float]]:
    """
    Return the MRAC fallback intervals: (t_start, t_end) of each run of samples with mrac_ok off.

    t_start and t_end (s) are the stamps of the first and the last sample of the run that the
    plant applied without u_ad; the interval lasts (samples in it) x dt.
    """
    off = ~np.asarray(mrac_ok, dtype=bool)
    if not off.any():
        return []
    edges = np.diff(off.astype(np.int8))
    starts = list(np.flatnonzero(edges == 1) + 1)
    ends = list(np.flatnonzero(edges == -1))
    if off[0]:
        starts.insert(0, 0)
    if off[-1]:
        ends.append(len(off) - 1)
    return [(float(t[a]), float(t[b])) for a, b in zip(starts, ends)]


def command_steps(r: np.ndarray) -> np.ndarray:
    """Return the indices k where the command changes (r_k != r_{k-1}); 0 if r_0 != 0."""
    r = np.asarray(r, dtype=float)
    idx = np.flatnonzero(np.diff(r) != 0.0) + 1
    if r.size and r[0] != 0.0:
        idx = np.concatenate([[0], idx])
    return idx


def _step_table(res: SimResult, starts: np.ndarray) -> list[StepMetrics]:
    steps = []
    bounds = list(starts) + [len(res.t)]
    for a, b in zip(bounds[:-1], bounds[1:]):
        if b - a < 3:
            continue
        alpha0 = res.alpha[a]
        r_from = float(res.r[a - 1]) if a > 0 else 0.0
        target = float(res.r[a]) - alpha0
        if target == 0.0:
            continue
        t = res.t[a:b] - res.t[a]
        try:
            m = step_metrics(t, res.alpha[a:b] - alpha0, target)
        except (IndexError, ValueError):
            m = {'overshoot_pct': math.nan, 'rise_time_s': math.nan,
                 'settling_time_s': math.nan}
        steps.append(StepMetrics(float(res.t[a]), r_from, float(res.r[a]),
                                 m['overshoot_pct'], m['rise_time_s'], m['settling_time_s']))
    return steps


def _nanmean(values: list[float]) -> float:
    arr = np.array(values, dtype=float)
    return float(np.nanmean(arr)) if np.isfinite(arr).any() else math.nan


def compute_metrics(res: SimResult, name: str = 'run', *,
                    baseline: BaselineSettings | None = None,
                    nominal: np.ndarray | None = None,
                    mrac_ok: np.ndarray | None = None) -> RunMetrics:
    """
    Every metric of ``res`` (see module docstring).

    Parameters
    ----------
    res : SimResult
        The run (from ``simulate`` or ``bag_run.read_bag``).
    name : str
        The run's label in the table.
    baseline : BaselineSettings, optional
        Baseline tuning of the nominal response (default settings), if ``nominal`` is not given.
    nominal : ndarray, shape (n,), optional
        The nominal alpha, if already computed (``nominal_response``, ``nominal_from_bag``).
    mrac_ok : ndarray of bool, shape (n,), optional
        Per sample, u_ad was applied (a bag's /plant/applied ``mrac_ok``; ``BagRun.mrac_ok`` of a
        run with an MRAC). Without it an adaptive run has no fallback (in-process simulation)
        and a baseline-only run none to report ('-').

    """
    dt = sample_time(res)
    n = len(res.t)
    mrac_active = bool(np.any(res.e_norm != 0.0) or np.any(res.K_r != 0.0))
    starts = command_steps(res.r)
    steps = _step_table(res, starts)
    if len(starts) >= 3:
        period = float(np.median(np.diff(res.t[starts]))) * 2.0
    else:
        period = float(res.t[-1] - res.t[0] + dt)
    period = min(period, float(res.t[-1] - res.t[0] + dt))
    last = res.t >= res.t[-1] - period + 0.5 * dt
    nom = nominal if nominal is not None else nominal_response(res.r, dt, baseline).alpha
    K = np.column_stack([res.K_z, res.K_r])
    k_back = max(0, n - 1 - int(round(period / dt)))
    m = RunMetrics(
        name=name, n_samples=n, dt_s=dt, duration_s=n * dt, mrac_active=mrac_active,
        steps=steps,
        mean_overshoot_pct=_nanmean([s.overshoot_pct for s in steps]),
        max_overshoot_pct=float(np.nanmax([s.overshoot_pct for s in steps]))
        if steps and np.isfinite([s.overshoot_pct for s in steps]).any() else math.nan,
        mean_rise_time_s=_nanmean([s.rise_time_s for s in steps]),
        mean_settling_time_s=_nanmean([s.settling_time_s for s in steps]),
        rms_e=rms(res.e_norm) if mrac_active else math.nan,
        rms_alpha_minus_nominal=rms(res.alpha - nom),
        rms_alpha_minus_nominal_last_period=rms(res.alpha[last] - nom[last]),
        last_period_s=period,
        tv_u_ad=float(np.sum(np.abs(np.diff(res.u_ad)))),
        max_abs_u=float(np.max(np.abs(res.u))),
        K_alpha_min=float(res.K_z[:, 0].min()), K_alpha_max=float(res.K_z[:, 0].max()),
        K_alphadot_min=float(res.K_z[:, 1].min()), K_alphadot_max=float(res.K_z[:, 1].max()),
        K_r_min=float(res.K_r.min()), K_r_max=float(res.K_r.max()),
        K_z_norm_max=float(np.max(np.linalg.norm(res.K_z, axis=1))),
        deadzone_time_s=float(np.count_nonzero(res.in_deadzone)) * dt,
        deadzone_fraction=float(np.mean(res.in_deadzone)) if mrac_active else math.nan,
        gain_drift_last_period=float(np.linalg.norm(K[-1] - K[k_back])),
        K_final=tuple(float(v) for v in K[-1]),
    )
    if mrac_active:
        # disengaged: engaged exactly 0; a sample without /mrac/output (NaN) is not one
        m.mrac_disengaged = fallback_intervals(res.t, ~(np.asarray(res.engaged) == 0.0))
    if mrac_ok is not None:
        m.mrac_fallbacks = fallback_intervals(res.t, mrac_ok)
        m.mrac_fallback_count = len(m.mrac_fallbacks)
        m.mrac_fallback_time_s = float(np.count_nonzero(~np.asarray(mrac_ok, bool))) * dt
    elif mrac_active:
        m.mrac_fallback_count, m.mrac_fallback_time_s = 0, 0.0
    return m


#: Table rows: (label, attribute, format, unit).
_ROWS = (
    ('samples', 'n_samples', '{:d}', ''),
    ('sample time', 'dt_s', '{:g}', 's'),
    ('adaptation active', 'mrac_active', '{}', ''),
    ('command steps', 'steps', '{}', ''),
    ('mean overshoot', 'mean_overshoot_pct', '{:.2f}', '%'),
    ('max overshoot', 'max_overshoot_pct', '{:.2f}', '%'),
    ('mean rise time (10-90 %)', 'mean_rise_time_s', '{:.3f}', 's'),
    ('mean settling time (2 %)', 'mean_settling_time_s', '{:.3f}', 's'),
    ('RMS model-following error abs(e)', 'rms_e', '{:.3e}', ''),
    ('RMS(alpha - nominal), whole run', 'rms_alpha_minus_nominal', '{:.3e}', 'rad'),
    ('RMS(alpha - nominal), last period', 'rms_alpha_minus_nominal_last_period', '{:.3e}',
     'rad'),
    ('control ripple TV(u_ad)', 'tv_u_ad', '{:.3e}', 'rad'),
    ('max abs(u)', 'max_abs_u', '{:.3e}', 'rad'),
    ('K_alpha min / max', ('K_alpha_min', 'K_alpha_max'), '{:.4f}', ''),
    ('K_alphadot min / max', ('K_alphadot_min', 'K_alphadot_max'), '{:.4f}', ''),
    ('K_r min / max', ('K_r_min', 'K_r_max'), '{:.4f}', ''),
    ('max norm(K_z)', 'K_z_norm_max', '{:.4f}', ''),
    ('time in dead zone', 'deadzone_time_s', '{:.2f}', 's'),
    ('gain drift over the last period', 'gain_drift_last_period', '{:.3e}', ''),
    ('MRAC fallbacks (mrac_ok = 0)', 'mrac_fallback_count', '{:d}', ''),
    ('time on baseline only (MRAC fallback)', 'mrac_fallback_time_s', '{:.2f}', 's'),
)


def _cell(m: RunMetrics, attr: Any, fmt: str) -> str:
    if isinstance(attr, tuple):
        return ' / '.join(_cell(m, a, fmt) for a in attr)
    value = getattr(m, attr)
    if attr == 'steps':
        return str(len(value))
    if value is None or isinstance(value, float) and not math.isfinite(value):
        return '-'
    return fmt.format(value)


def metrics_table(runs: list[RunMetrics], *, steps: bool = True) -> str:
    """Markdown table: one row per metric, one column per run; then the per-step tables."""
    head = '| metric | unit | ' + ' | '.join(m.name for m in runs) + ' |'
    lines = [head, '|---|---|' + '---:|' * len(runs)]
    for label, attr, fmt, unit in _ROWS:
        lines.append(f'| {label} | {unit} | ' + ' | '.join(_cell(m, attr, fmt) for m in runs)
                     + ' |')
    for m in runs if steps else ():
        if not m.steps:
            continue
        lines += ['', f'Steps of {m.name}:', '',
                  '| t (s) | r from (rad) | r to (rad) | overshoot (%) | rise (s) '
                  '| settling (s) |',
                  '|---:|---:|---:|---:|---:|---:|']
        for s in m.steps:
            lines.append(f'| {s.t_s:.3f} | {s.r_from:+.4f} | {s.r_to:+.4f} | '
                         f'{s.overshoot_pct:.2f} | {s.rise_time_s:.3f} | '
                         f'{s.settling_time_s:.3f} |')
    for m in runs if steps else ():
        if not m.mrac_fallbacks:
            continue
        lines += ['', f'MRAC fallbacks of {m.name} (plant on baseline only, mrac_ok = 0):', '',
                  '| t start (s) | t end (s) | duration (s) |', '|---:|---:|---:|']
        for a, b in m.mrac_fallbacks:
            lines.append(f'| {a:.3f} | {b:.3f} | {b - a + m.dt_s:.3f} |')
    for m in runs if steps else ():
        if not m.mrac_disengaged:
            continue
        lines += ['', f'Augmentation disengaged in {m.name} (MRAC inactive, engaged = 0; u_ad '
                  'fading out, then 0):', '',
                  '| t start (s) | t end (s) | duration (s) |', '|---:|---:|---:|']
        for a, b in m.mrac_disengaged:
            lines.append(f'| {a:.3f} | {b:.3f} | {b - a + m.dt_s:.3f} |')
    return '\n'.join(lines) + '\n'


def as_json(runs: list[RunMetrics], extra: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Return ``{'runs': [...], **extra}`` for json.dump."""
    return {'runs': [m.as_dict() for m in runs], **(extra or {})}
