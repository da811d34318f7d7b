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
Verdict of one study run: error reduction, drift, recovery time and its class.

Statistics come from ``study_kernel.BatchResult`` windows of half a command period. A "period
RMS" is the RMS of alpha minus the nominal response over the two windows of one period; the
error reduction is the baseline-only period RMS divided by the adaptive one (the paper's Figure 3
metric). Each run is classified, first match wins:

- ``unstable``: frozen by the kernel, or max |alpha| or max |u| beyond ``bound_rel`` times the
  command amplitude;
- ``pinned``: at the end a gain is on its projection bound (|K| >= 0.98 of its bound) or the
  projection acted in more than 1 % of the samples of the last window;
- ``drifting``: the gains still move (|K(T) - K(3T/4)| > ``drift_tol``) or the period RMS of the
  last quarter exceeds ``growth_tol`` times that of the quarter before;
- ``converged`` otherwise.
"""
from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any

from cg_analysis.study_cases import Case, CG_EVENT_S
from cg_analysis.study_kernel import BatchResult
import numpy as np

__all__ = ['STATUSES', 'Thresholds', 'case_metrics']

#: Run classes, best last (the order used by the maps' colour scale).
STATUSES = ('unstable', 'pinned', 'drifting', 'converged')


@dataclass(frozen=True)
class Thresholds:
    """Classification thresholds (see module docstring)."""

    bound_rel: float = 10.0
    drift_tol: float = 0.02
    growth_tol: float = 1.2
    pinned_frac: float = 0.01
    target: float = 5.0


def _period_rms(sq: np.ndarray, win: int) -> np.ndarray:
    """
    (W//2,) RMS per full period from the per-half-period sums ``sq`` (W,).

    A run shorter than one period gives one value over all its windows.
    """
    if len(sq) < 2:
        return np.sqrt(np.atleast_1d(np.sum(sq)) / (len(sq) * win))
    n = (len(sq) // 2) * 2
    return np.sqrt((sq[0:n:2] + sq[1:n:2]) / (2 * win))


def case_metrics(res: BatchResult, i: int, b: int, case: Case,
                 th: Thresholds = Thresholds()) -> dict[str, Any]:
    """Return the results-table row of scenario ``i`` (its baseline run is scenario ``b``)."""
    win, dt = res.window_steps, res.dt_s
    amp = abs(case.amplitude_rad)
    frozen = not math.isnan(res.t_frozen_s[i])
    rn_ad = _period_rms(res.sq_nominal[i], win)
    rn_bl = _period_rms(res.sq_nominal[b], win)
    P = len(rn_ad)
    t_period = 2 * win * dt
    p200 = min(P, int(round(200.0 / t_period))) - 1
    with np.errstate(divide='ignore', invalid='ignore'):
        red = rn_bl / rn_ad
    # gains
    K = np.column_stack([res.K_z[i, :, 0], res.K_z[i, :, 1], res.K_r[i], res.K_i[i],
                         res.K_u[i]])
    W = K.shape[0]
    k_end = K[-1]
    k_q3 = K[max(0, int(round(0.75 * W)) - 1)]
    gain_drift = float(np.linalg.norm(k_end - k_q3))
    cfg = case.mrac_settings()
    kz_n = float(np.hypot(k_end[0], k_end[1]))
    on_bound = (kz_n >= 0.98 * cfg.kz_max or abs(k_end[2]) >= 0.98 * cfg.kr_max
                or abs(k_end[3]) >= 0.98 * cfg.ki_max or abs(k_end[4]) >= 0.98 * cfg.ku_max)
    proj_last = float(res.n_proj[i, -1] / max(1, win))
    adapt_last = float(res.n_adapt[i, -1] / max(1, win))
    q = max(1, P // 4)
    growth = 1.0
    if P >= 3 * q:
        late, before = float(np.mean(rn_ad[-q:])), float(np.mean(rn_ad[-2 * q:-q]))
        growth = late / before if before > 0.0 else (1.0 if late == 0.0 else math.inf)
    # forward-c.g. style check: RMS(adaptive - baseline only) over the whole run, % of amplitude
    rms_vs_bl = math.sqrt(float(np.sum(res.sq_baseline[i])) / res.n_steps)
    # recovery: half-period windows within the bound (baseline-only end RMS / target)
    rw_ad = np.sqrt(res.sq_nominal[i] / win)
    rw_bl_end = float(np.sqrt(res.sq_nominal[b, -2:].sum() / (2 * win)))
    bound = rw_bl_end / th.target
    t_end_w = (np.arange(len(rw_ad)) + 1) * win * dt
    event = CG_EVENT_S[case.cg]
    after = t_end_w > event
    over = np.flatnonzero(after & ~(rw_ad <= bound))
    if frozen:
        t_settled = math.inf
    elif over.size == 0:
        t_settled = event
    elif over[-1] == len(rw_ad) - 1:
        t_settled = math.inf
    else:
        t_settled = float(t_end_w[over[-1]])
    if frozen or res.max_alpha[i] > th.bound_rel * amp or res.max_u[i] > th.bound_rel * amp:
        status = 'unstable'
    elif on_bound or proj_last > th.pinned_frac:
        status = 'pinned'
    elif gain_drift > th.drift_tol or growth > th.growth_tol:
        status = 'drifting'
    else:
        status = 'converged'
    row = case.as_row()
    row.update(
        case_id=case.case_id, status=status,
        reduction_200=float(red[p200]) if P else math.nan,
        reduction_end=float(red[-1]) if P else math.nan,
        rms_200=float(rn_ad[p200]) if P else math.nan,
        rms_end=float(rn_ad[-1]) if P else math.nan,
        rms_baseline_200=float(rn_bl[p200]) if P else math.nan,
        rms_baseline_end=float(rn_bl[-1]) if P else math.nan,
        rms_vs_baseline_pct=100.0 * rms_vs_bl / amp if amp > 0 else math.nan,
        growth=growth, gain_drift=gain_drift,
        K_z_alpha=float(k_end[0]), K_z_alphadot=float(k_end[1]), K_r=float(k_end[2]),
        K_i=float(k_end[3]), K_u=float(k_end[4]), K_z_norm=kz_n, proj_frac_last=proj_last,
        adapt_frac_last=adapt_last,
        max_alpha_rad=float(res.max_alpha[i]), max_u_rad=float(res.max_u[i]),
        t_settled_s=t_settled,
        recovery_s=(t_settled - event) if math.isfinite(t_settled) else math.inf,
        frozen_at_s=float(res.t_frozen_s[i]),
    )
    return row
