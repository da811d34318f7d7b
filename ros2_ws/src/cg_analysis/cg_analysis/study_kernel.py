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
Batched closed-loop kernel: many scenarios advanced per numpy step, same maths as the nodes.

``run_batch(scenarios)`` runs the per-sample sequence of ``cg_sim.simulator.simulate`` (sense,
reference, baseline step, MRAC step, plant step) for B scenarios at once, each array holding one
entry per scenario. The law arithmetic mirrors ``cg_mrac.laws.AdaptiveLaw.step`` operation by
operation and the structure of each law (masks, normalisation, gains) is read from the law
classes themselves, so a batched run equals the one-at-a-time run to rounding
(cg_analysis/test/test_study_kernel.py holds them equal to 1e-12).

The plant's optional input delay and elevator servo (``cg_plant.actuator``) are advanced with
the plant's own ``actuator.chain_step`` on arrays: a ring buffer of past commands per scenario
(its own whole-sample delay D) and one matrix row per (c.g. position, servo, delay fraction).
A batch where neither is on takes the plain ZOH path, operation by operation as before.

Instead of full time histories the kernel accumulates per-window statistics (sums of squared
differences to a nominal and a baseline run of the same batch, model-following error, dead-zone
and projection counts, gain snapshots, the ranges of alpha - r and u per quarter window), so that
1000 s runs of hundreds of scenarios fit in memory. ``record=True`` also keeps the full
histories (short runs, tests).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
import math
from typing import Callable, Sequence

from cg_mrac.design import design_mrac, nominal_loop
from cg_mrac.laws import make_law
from cg_plant.actuator import chain_row, chain_step, delay_split
from cg_plant.admire import pitch_model
from cg_plant.plant import zoh
from cg_sim.scenario import Scenario
import numpy as np

__all__ = ['BatchResult', 'reference_values', 'run_batch', 'schedule_positions']

_MODS = {'none': 0, 'sigma': 1, 'e': 2}
#: |x| or |u| beyond this (or non-finite) freezes a scenario: it is unstable beyond doubt.
HARD_BOUND = 1.0e3


def reference_values(ref, k: np.ndarray, dt_ns: int) -> np.ndarray:
    """``cg_plant.reference.reference_value`` for the steps ``k`` (int array), vectorised."""
    t_ns = np.asarray(k, dtype=np.int64) * np.int64(dt_ns)
    start_ns = np.int64(int(round(ref.t_start_s * 1e9)))
    if ref.profile == 'sequence':
        out = np.zeros(t_ns.shape)
        for t_i, v_i in zip(ref.sequence[0::2], ref.sequence[1::2]):
            out = np.where(t_ns >= np.int64(int(round(t_i * 1e9))), v_i, out)
        return out
    a = ref.amplitude_rad
    if ref.profile == 'step':
        out = np.full(t_ns.shape, a)
    else:
        period_ns = np.int64(int(round(ref.period_s * 1e9)))
        phase_ns = t_ns - start_ns
        if ref.profile == 'doublet':
            out = np.where(phase_ns >= period_ns, 0.0, np.where(2 * phase_ns < period_ns, a, -a))
        else:
            out = np.where(2 * (phase_ns % period_ns) < period_ns, a, -a)
    return np.where(t_ns < start_ns, 0.0, out)


def schedule_positions(plant_settings, k: np.ndarray) -> np.ndarray:
    """c.g. position s at steps ``k``, the same floats as ``schedule.position(k * dt_s)``."""
    sch = plant_settings.schedule()
    t = np.asarray(k, dtype=float) * plant_settings.dt_s
    kind = plant_settings.cg_schedule
    if kind == 'linear':
        frac = (t - sch.t_start_s) / (sch.t_end_s - sch.t_start_s)
        mid = sch.s_start + frac * (sch.s_end - sch.s_start)
        return np.where(t <= sch.t_start_s, float(sch.s_start),
                        np.where(t >= sch.t_end_s, float(sch.s_end), mid))
    if kind == 'step':
        return np.where(t >= sch.t_step_s, float(sch.s_after), float(sch.s_before))
    return np.full(t.shape, float(sch.s))


class _PlantTable:
    """ZOH matrices of the plant per distinct c.g. position, computed once (as PitchPlant does)."""

    def __init__(self, dt_s: float) -> None:
        self.dt_s = dt_s
        self.index: dict[float, int] = {}
        self.rows: list[np.ndarray] = []
        self._arr: np.ndarray | None = None

    def lookup(self, s_values: np.ndarray) -> np.ndarray:
        uniq, inv = np.unique(s_values, return_inverse=True)
        idx = np.empty(len(uniq), dtype=np.int64)
        for j, s in enumerate(uniq.tolist()):
            if s not in self.index:
                A, B = pitch_model(s)
                Ad, Bd = zoh(A, B, self.dt_s)
                self.index[s] = len(self.rows)
                self.rows.append(np.array([Ad[0, 0], Ad[0, 1], Ad[1, 0], Ad[1, 1],
                                           Bd[0, 0], Bd[1, 0]]))
            idx[j] = self.index[s]
        return idx[inv].reshape(np.shape(s_values))

    def table(self) -> np.ndarray:
        """(n, 6) rows [Ad00, Ad01, Ad10, Ad11, Bd0, Bd1], rebuilt only when rows were added."""
        if self._arr is None or len(self._arr) != len(self.rows):
            self._arr = np.array(self.rows)
        return self._arr


class _ChainTable(_PlantTable):
    """``actuator.chain_row`` per (c.g. position, servo bandwidth or None, delay fraction)."""

    def lookup(self, s_values: np.ndarray, bandwidth_rad_s: float | None = None,
               frac: float = 0.0) -> np.ndarray:
        uniq, inv = np.unique(s_values, return_inverse=True)
        idx = np.empty(len(uniq), dtype=np.int64)
        for j, s in enumerate(uniq.tolist()):
            key = (s, bandwidth_rad_s, frac)
            if key not in self.index:
                A, B = pitch_model(s)
                self.index[key] = len(self.rows)
                self.rows.append(chain_row(A, B, self.dt_s, bandwidth_rad_s, frac))
            idx[j] = self.index[key]
        return idx[inv].reshape(np.shape(s_values))


def _chain_settings(scs: Sequence[Scenario], dt_s: float) -> dict[str, np.ndarray]:
    """Per scenario: servo bandwidth (NaN: none), rate per sample, servo limit, D, f."""
    out: dict[str, list] = {k: [] for k in ('bw', 'rate_step', 'slim', 'D', 'frac')}
    for sc in scs:
        plant = sc.plant
        D, f = delay_split(plant.input_delay_s, dt_s)
        servo = plant.servo_enabled
        rate = plant.servo_rate_limit_rad_s if servo else 0.0
        out['bw'].append(plant.servo_bandwidth_rad_s if servo else math.nan)
        out['rate_step'].append(rate * dt_s if rate > 0.0 else math.inf)
        out['slim'].append(plant.servo_limit_rad if servo else 0.0)
        out['D'].append(D)
        out['frac'].append(f)
    return {k: np.array(v, dtype=np.int64 if k == 'D' else float) for k, v in out.items()}


@dataclass
class BatchResult:
    """
    Per-window statistics of a batch (B scenarios, W windows of ``window_steps`` samples).

    sq_nominal, sq_baseline : (B, W) sums of (alpha - alpha_ref)^2 against the scenario's
        nominal / baseline run in the batch (NaN where none was given); rad^2.
    sq_e : (B, W) sum of |e|^2.  n_adapt, n_proj : (B, W) samples outside the dead zone /
        with a projection acting.  K_z (B, W, 2), K_r, K_i (B, W): gains at each window end.
    quarter_max, quarter_min : (B, W, 4) largest / smallest alpha - r (rad) over each quarter
        of each window (sample k of window w is in quarter 4 (k mod window_steps) //
        window_steps); ``quarter_range()`` their difference.
    u_quarter_max, u_quarter_min : (B, W, 4) the same for the elevator command u (rad).
    max_alpha, max_u : (B,) largest |alpha| (rad) and |u| (rad) of the run (inf once frozen).
    t_frozen_s : (B,) time a scenario exceeded HARD_BOUND (NaN if never).
    history : the full histories when ``record=True`` (name -> (B, n) array).
    """

    window_steps: int
    dt_s: float
    n_steps: int
    sq_nominal: np.ndarray
    sq_baseline: np.ndarray
    sq_e: np.ndarray
    n_adapt: np.ndarray
    n_proj: np.ndarray
    K_z: np.ndarray
    K_r: np.ndarray
    K_i: np.ndarray
    max_alpha: np.ndarray
    max_u: np.ndarray
    t_frozen_s: np.ndarray
    quarter_max: np.ndarray
    quarter_min: np.ndarray
    u_quarter_max: np.ndarray
    u_quarter_min: np.ndarray
    history: dict[str, np.ndarray] = field(default_factory=dict)

    def window_rms(self, which: str = 'nominal') -> np.ndarray:
        """(B, W) RMS per window of alpha minus the nominal / baseline run, or of |e|."""
        sq = {'nominal': self.sq_nominal, 'baseline': self.sq_baseline, 'e': self.sq_e}[which]
        counts = np.full(sq.shape[1], float(self.window_steps))
        counts[-1] = self.n_steps - self.window_steps * (sq.shape[1] - 1)
        return np.sqrt(sq / counts)

    def quarter_range(self, which: str = 'alpha') -> np.ndarray:
        """(B, W, 4) peak-to-peak of alpha - r (``'alpha'``) or of u (``'u'``) per quarter."""
        hi, lo = ((self.quarter_max, self.quarter_min) if which == 'alpha' else
                  (self.u_quarter_max, self.u_quarter_min))
        with np.errstate(invalid='ignore'):
            return hi - lo


def _law_arrays(scenarios: Sequence[Scenario], design) -> dict[str, np.ndarray]:
    """Per-scenario law parameters, read from the law objects (structure and gains)."""
    cols: dict[str, list] = {k: [] for k in (
        'gz', 'gr', 'gi', 'eps', 'm0sq', 'norm', 'mask0', 'mask1', 'kr', 'ki', 'kz_max',
        'kr_max', 'ki_max', 'eps_p', 'adapt', 'on', 'mod', 'sigma', 'tau', 'uin', 'eps_a',
        'nomref', 'nf_k', 'nf_win')}
    for sc in scenarios:
        law = make_law(sc.law, sc.mrac, design)
        cfg = law.settings
        g_z, g_r, g_i, eps = law.gains()
        for key, val in (('gz', g_z), ('gr', g_r), ('gi', g_i), ('eps', eps),
                         ('m0sq', cfg.m0 * cfg.m0), ('norm', law.normalised),
                         ('mask0', law.kz_mask[0]), ('mask1', law.kz_mask[1]),
                         ('kr', law.uses_kr), ('ki', law.uses_ki), ('kz_max', cfg.kz_max),
                         ('kr_max', cfg.kr_max), ('ki_max', cfg.ki_max), ('eps_p', cfg.eps_p),
                         ('adapt', cfg.adaptation_enabled and sc.mrac_enabled),
                         ('on', sc.mrac_enabled), ('mod', _MODS[cfg.modification]),
                         ('sigma', cfg.sigma), ('tau', cfg.adapt_filter_tau_s),
                         ('uin', law.uses_input), ('eps_a', cfg.epsilon_a),
                         ('nomref', law.nominal_reference), ('nf_k', cfg.noise_floor_k),
                         ('nf_win', cfg.noise_window_s)):
            cols[key].append(val)
    return {k: np.array(v) for k, v in cols.items()}


def _euler_vec(th0, th1, y0, y1, dt, tmax, eps_p):
    """projection.euler_step for B 2-vectors (th0, th1) with rates (y0, y1)."""
    denom = eps_p * tmax ** 2
    f = ((1.0 + eps_p) * (th0 * th0 + th1 * th1) - tmax ** 2) / denom
    c = 2.0 * (1.0 + eps_p)
    g0 = c * th0 / denom
    g1 = c * th1 / denom
    g_y = g0 * y0 + g1 * y1
    act = (f > 0.0) & (g_y > 0.0)
    if act.any():
        with np.errstate(divide='ignore', invalid='ignore'):
            w = g_y / (g0 * g0 + g1 * g1)
        y0 = np.where(act, y0 - g0 * w * f, y0)
        y1 = np.where(act, y1 - g1 * w * f, y1)
    n0 = th0 + dt * y0
    n1 = th1 + dt * y1
    norm = np.sqrt(n0 * n0 + n1 * n1)
    over = norm > tmax
    if over.any():
        with np.errstate(divide='ignore', invalid='ignore'):
            scale = tmax / norm
        n0 = np.where(over, n0 * scale, n0)
        n1 = np.where(over, n1 * scale, n1)
    return n0, n1, act | over


def _euler_scalar(th, y, dt, tmax, eps_p):
    """projection.euler_step for B scalars (1-vectors)."""
    denom = eps_p * tmax ** 2
    f = ((1.0 + eps_p) * (th * th) - tmax ** 2) / denom
    g = 2.0 * (1.0 + eps_p) * th / denom
    g_y = g * y
    act = (f > 0.0) & (g_y > 0.0)
    if act.any():
        with np.errstate(divide='ignore', invalid='ignore'):
            w = g_y / (g * g)
        y = np.where(act, y - g * w * f, y)
    new = th + dt * y
    norm = np.sqrt(new * new)
    over = norm > tmax
    if over.any():
        with np.errstate(divide='ignore', invalid='ignore'):
            new = np.where(over, new * (tmax / norm), new)
    return new, act | over


def _chunk_statistics(acc: dict[str, np.ndarray], A: np.ndarray, U: np.ndarray, E2: np.ndarray,
                      GO: np.ndarray, PR: np.ndarray, ks: np.ndarray, win: int,
                      nom_i: np.ndarray, bl_i: np.ndarray, max_alpha: np.ndarray,
                      max_u: np.ndarray, R: np.ndarray) -> None:
    """Add one block of samples (rows: time, columns: scenarios; R the command) to the sums."""
    with np.errstate(over='ignore', invalid='ignore'):
        D_n = A - A[:, nom_i]
        D_b = A - A[:, bl_i]
        np.maximum(max_alpha, np.abs(A).max(axis=0), out=max_alpha)
        np.maximum(max_u, np.abs(U).max(axis=0), out=max_u)
        w_of = ks // win
        quarter = (ks % win) * 4 // win
        for w in np.unique(w_of).tolist():
            sl = slice(int(np.searchsorted(w_of, w)), int(np.searchsorted(w_of, w, 'right')))
            acc['sq_nominal'][:, w] += np.einsum('ij,ij->j', D_n[sl], D_n[sl])
            acc['sq_baseline'][:, w] += np.einsum('ij,ij->j', D_b[sl], D_b[sl])
            acc['sq_e'][:, w] += E2[sl].sum(axis=0)
            acc['n_adapt'][:, w] += GO[sl].sum(axis=0)
            acc['n_proj'][:, w] += PR[sl].sum(axis=0)
            qs = quarter[sl]
            for sig, name in ((A[sl] - R[sl], 'q'), (U[sl], 'uq')):
                for j in np.unique(qs).tolist():
                    v = sig[qs == j]
                    hi, lo = acc[name + 'max'][:, w, j], acc[name + 'min'][:, w, j]
                    np.maximum(hi, v.max(axis=0), out=hi)
                    np.minimum(lo, v.min(axis=0), out=lo)


def run_batch(scenarios: Sequence[Scenario], *, window_s: float | None = None,
              nominal_index: Sequence[int] | None = None,
              baseline_index: Sequence[int] | None = None, record: bool = False,
              chunk_steps: int = 2000,
              progress: Callable[[int], None] | None = None) -> BatchResult:
    """
    Advance all ``scenarios`` together and return per-window statistics.

    Parameters
    ----------
    scenarios : sequence of Scenario
        Same ``plant.dt_s`` and ``n_steps``, same LQ weights (k_i may differ).
    window_s : float, optional
        Statistics window (s); default the first scenario's reference period.
    nominal_index, baseline_index : sequence of int, optional
        For each scenario, the batch index of the run it is compared with (-1: none).
    record : bool
        Also return the full histories (alpha, q, y_alpha, y_q, r, u_bl, u_ad, u, K_z0, K_z1,
        K_r, K_i, e_norm, in_deadzone, projecting, deflection: the servo's at t_k, 0 without
        one), each (B, n).
    chunk_steps : int
        Steps per block of precomputed reference, c.g. and noise values.
    progress : callable, optional
        Called with the number of steps just done, after each block.

    """
    scs = list(scenarios)
    if not scs:
        raise ValueError('run_batch needs at least one scenario')
    B = len(scs)
    dt_s, n = scs[0].plant.dt_s, scs[0].n_steps
    dt_ns = scs[0].plant.dt_ns
    base0 = scs[0].baseline
    for i, sc in enumerate(scs):
        if sc.plant.dt_s != dt_s or sc.n_steps != n:
            raise ValueError(f'scenario {i} ({sc.name}) has dt_s={sc.plant.dt_s}, '
                             f'n_steps={sc.n_steps}; the batch needs dt_s={dt_s}, n_steps={n}')
        if (sc.baseline.q_alpha, sc.baseline.q_q, sc.baseline.r_weight) != (
                base0.q_alpha, base0.q_q, base0.r_weight):
            raise ValueError(f'scenario {i} ({sc.name}) has other LQ weights than scenario 0')
    if window_s is None:
        window_s = scs[0].reference.period_s
    win = max(1, int(round(window_s / dt_s)))
    n_win = -(-n // win)
    nom = np.full(B, -1) if nominal_index is None else np.asarray(nominal_index, dtype=int)
    bli = np.full(B, -1) if baseline_index is None else np.asarray(baseline_index, dtype=int)
    for name, idx in (('nominal_index', nom), ('baseline_index', bli)):
        if idx.shape != (B,) or np.any(idx >= B) or np.any(idx < -1):
            raise ValueError(f'{name} must hold {B} indices in [-1, {B - 1}]; found {idx}')

    # controller designs (the same objects simulate() builds)
    ctrl = scs[0].baseline.make_controller()
    bd = ctrl.design
    K0, K1, F = float(bd.K[0, 0]), float(bd.K[0, 1]), float(bd.F)
    k_i = np.array([sc.baseline.k_i for sc in scs], dtype=float)
    Ab, Bb = zoh(bd.A_cl, bd.B_cl, dt_s)
    d = design_mrac()
    T10, T11 = float(d.T[1, 0]), float(d.T[1, 1])
    PB0, PB1 = float(d.PB[0]), float(d.PB[1])
    sgn = float(d.sgn_lambda)
    b_force = float(d.b_force)
    Am, Bm = zoh(d.A_m, d.B_m, dt_s)
    L = _law_arrays(scs, d)
    adapt_any = bool(L['adapt'].any())
    use_kr, use_ki = L['kr'].astype(bool), L['ki'].astype(bool)
    norm = L['norm'].astype(bool)
    mod = L['mod']
    sig = L['sigma']
    any_mod = bool((mod != 0).any())

    # plant, reference, noise sources
    table = _PlantTable(dt_s)
    lim = np.array([sc.plant.u_limit_rad for sc in scs], dtype=float)
    has_lim = lim > 0.0
    has_lim_any = bool(has_lim.any())
    # input delay and servo (cg_plant.actuator): all scenarios take chain_step if any has one
    CH = _chain_settings(scs, dt_s)
    chain_any = bool(np.any(~np.isnan(CH['bw'])) or np.any(CH['D'] > 0)
                     or np.any(CH['frac'] > 0.0))
    slim = CH['slim']
    has_slim = slim > 0.0
    has_slim_any = bool(has_slim.any())
    rate_step, D_del = CH['rate_step'], CH['D']
    n_hist = int(D_del.max()) + 2
    H = np.zeros((n_hist, B))  # ring buffer: the command of step k in row k % n_hist
    cols_B = np.arange(B)
    dlt = np.zeros(B)  # servo deflection
    if chain_any:
        table = _ChainTable(dt_s)
    std = np.array([(sc.plant.noise_alpha_rad, sc.plant.noise_q_rad_s) for sc in scs])
    noisy = np.flatnonzero(np.any(std > 0.0, axis=1))
    rngs = {int(i): np.random.default_rng(scs[i].plant.seed) for i in noisy}
    ref_groups: dict[tuple, list[int]] = {}
    cg_groups: dict[tuple, list[int]] = {}
    amp = np.array([sc.reference.amplitude_rad for sc in scs])
    for i, sc in enumerate(scs):
        ref = sc.reference
        if ref.profile == 'sequence':
            key = (tuple(sorted(ref.__dict__.items())), False)
        else:
            key = ((ref.profile, ref.period_s, ref.t_start_s), True)
        ref_groups.setdefault(key, []).append(i)
        variant = ((None if math.isnan(CH['bw'][i]) else float(CH['bw'][i]), float(CH['frac'][i]))
                   if chain_any else None)
        cg_groups.setdefault((sc.plant.cg_schedule, sc.plant.cg_s_start, sc.plant.cg_s_end,
                              sc.plant.cg_t_start_s, sc.plant.cg_t_end_s, variant),
                             []).append(i)

    # state
    x0 = np.zeros(B)
    x1 = np.zeros(B)
    integ = np.zeros(B)
    REF = np.zeros((4, B))  # [x_ref (baseline nominal loop), z_m (MRAC reference model)]
    M_ref = np.zeros((4, 4))
    M_ref[:2, :2], M_ref[2:, 2:] = Ab, Am
    b_ref = np.array([Bb[0, 0], Bb[1, 0], Bm[0, 0], Bm[1, 0]])
    Kz0 = np.zeros(B)
    Kz1 = np.zeros(B)
    Kr = np.zeros(B)
    Ki = np.zeros(B)
    xi = np.zeros(B)
    zero = np.zeros(B)
    FLT = np.zeros((5, B))  # low-passed [e0, e1, z0, z1, r] (adapt_filter_tau_s > 0)
    filt = L['tau'] > 0.0
    any_filt = bool(filt.any())
    f_pole = np.array([math.exp(-dt_s / t) if t > 0.0 else 0.0 for t in L['tau']])
    uin = L['uin'].astype(bool)
    any_uin = bool(uin.any())
    u_prev = np.zeros(B)  # the elevator applied over the previous sample (input-aware laws)
    eps_a = L['eps_a']
    any_eps_a = bool((eps_a != 0.0).any())
    nomref = L['nomref'].astype(bool)
    any_nomref = bool(nomref.any())
    loop = nominal_loop(dt_s) if any_nomref else None
    NOM = np.zeros((6, B))  # nominal-loop reference model (laws with nominal_reference)
    nf = (L['nf_k'] > 0.0) & filt
    any_nf = bool(nf.any())
    nf_k = L['nf_k']
    nf_b = np.exp(-dt_s / L['nf_win'])
    nf_gain = (1.0 - f_pole) / (1.0 + f_pole)
    NV = np.zeros(B)  # running mean of |e - e_filtered|^2 (noise_floor_k > 0)
    NW = np.zeros(B)  # the same mean of 1 (NV / NW is unbiased from the first sample)

    shape = (B, n_win)
    acc = {k: np.zeros(shape) for k in ('sq_nominal', 'sq_baseline', 'sq_e', 'n_adapt',
                                        'n_proj', 'K_r', 'K_i')}
    for name in ('q', 'uq'):
        acc[name + 'max'] = np.full(shape + (4,), -np.inf)
        acc[name + 'min'] = np.full(shape + (4,), np.inf)
    acc_kz = np.zeros((B, n_win, 2))
    max_alpha = np.zeros(B)
    max_u = np.zeros(B)
    t_frozen = np.full(B, np.nan)
    frozen = np.zeros(B, dtype=bool)
    has_nom, has_bl = nom >= 0, bli >= 0
    nom_i, bl_i = np.where(has_nom, nom, 0), np.where(has_bl, bli, 0)
    hist_names = ('alpha', 'q', 'y_alpha', 'y_q', 'r', 'u_bl', 'u_ad', 'u', 'K_z0', 'K_z1',
                  'K_r', 'K_i', 'e_norm', 'in_deadzone', 'projecting', 'deflection')
    hist = {k: np.zeros((B, n)) for k in hist_names} if record else {}

    gz, gr, gi, eps, m0sq = L['gz'], L['gr'], L['gi'], L['eps'], L['m0sq']
    mask0, mask1 = L['mask0'], L['mask1']
    kz_max, kr_max, ki_max, eps_p = L['kz_max'], L['kr_max'], L['ki_max'], L['eps_p']
    adapt = L['adapt'].astype(bool)
    on = L['on'].astype(bool)
    # homogeneous batches (one law per batch, as the study groups them) skip whole branches;
    # every skipped operation is exact (x * 1, x / 1, x + 0) in the one-at-a-time law
    all_norm, any_norm = bool(norm.all()), bool(norm.any())
    any_kr, any_ki = bool(use_kr.any()), bool(use_ki.any())
    mask0_one = bool((mask0 == 1.0).all())
    mask1_one, mask1_zero = bool((mask1 == 1.0).all()), bool((mask1 == 0.0).all())
    chunk_steps = max(1, min(int(chunk_steps), n))
    buf = {k: np.zeros((chunk_steps, B)) for k in ('alpha', 'u', 'e2', 'go', 'proj')}

    # runaway (unstable) scenarios may overflow before the next freeze check: expected
    err_state = np.errstate(over='ignore', invalid='ignore', divide='ignore')
    err_state.__enter__()
    for c0 in range(0, n, chunk_steps):
        c1 = min(n, c0 + chunk_steps)
        nc = c1 - c0
        ks = np.arange(c0, c1)
        # time-major blocks: row j holds sample c0 + j of every scenario (contiguous)
        R = np.empty((nc, B))
        for (_, unit), members in ref_groups.items():
            ref = scs[members[0]].reference
            if unit:  # square / step / doublet: a unit wave times each amplitude (exact)
                R[:, members] = (reference_values(dataclasses.replace(ref, amplitude_rad=1.0),
                                                  ks, dt_ns)[:, None] * amp[members])
            else:
                R[:, members] = reference_values(ref, ks, dt_ns)[:, None]
        S = np.empty((nc, B), dtype=np.int64)
        for key, members in cg_groups.items():
            s_k = schedule_positions(scs[members[0]].plant, ks)
            S[:, members] = table.lookup(s_k, *(key[-1] or ()))[:, None]
        if chain_any:  # (n rows, 23): each sample gathers its scenarios' rows in the loop
            P = table.table()
        else:
            P = np.ascontiguousarray(table.table()[S].transpose(0, 2, 1))  # (chunk, 6, B)
        NZ = None
        if rngs:
            NZ = np.zeros((nc, 2, B))
            for i, rng in rngs.items():
                NZ[:, :, i] = rng.normal(0.0, 1.0, (nc, 2)) * std[i]
        b_alpha, b_u, b_e2, b_go, b_proj = (buf[k] for k in ('alpha', 'u', 'e2', 'go', 'proj'))
        b_go[:] = 0.0
        b_proj[:] = 0.0
        for j in range(nc):
            k = c0 + j
            r = R[j]
            alpha, q = x0, x1
            if NZ is not None:
                y0 = x0 + NZ[j, 0]
                y1 = x1 + NZ[j, 1]
            else:
                y0, y1 = x0, x1
            # baseline (BaselineController.step): y_ref = C x_ref = x_ref[0]
            u_bl = -(K0 * y0 + K1 * y1) + F * r - k_i * integ
            integ = integ + dt_s * (y0 - REF[0])
            # MRAC (AdaptiveLaw.step)
            zm0, zm1 = REF[2], REF[3]  # nominal_reference: G NOM, set below
            z0 = y0
            z1 = T10 * y0 + T11 * y1
            if any_uin:
                z1 = np.where(uin, z1 + b_force * u_prev, z1)
            e0 = z0 - zm0
            e1 = z1 - zm1
            e2 = e0 * e0 + e1 * e1
            e_norm = np.sqrt(e2)
            if any_filt:  # AdaptiveLaw: the adaptation uses e, z, r low-passed alike
                FLT = np.where(filt, f_pole * FLT + (1.0 - f_pole) * np.array([e0, e1, z0, z1, r]),
                               0.0)
                ea0 = np.where(filt, FLT[0], e0)
                ea1 = np.where(filt, FLT[1], e1)
                za0 = np.where(filt, FLT[2], z0)
                za1 = np.where(filt, FLT[3], z1)
                ra = np.where(filt, FLT[4], r)
                ea_norm = np.where(filt, np.sqrt(ea0 * ea0 + ea1 * ea1), e_norm)
            else:
                ea0, ea1, ea_norm, za0, za1, ra = e0, e1, e_norm, z0, z1, r
            floor = eps_a
            if any_nf:  # AdaptiveLaw: the noise-aware floor of the dead zone
                dd0 = e0 - ea0
                dd1 = e1 - ea1
                NV = np.where(nf, nf_b * NV + (1.0 - nf_b) * (dd0 * dd0 + dd1 * dd1), 0.0)
                NW = np.where(nf, nf_b * NW + (1.0 - nf_b), 1.0)
                floor = np.where(nf, eps_a + nf_k * np.sqrt(NV / NW * nf_gain), eps_a)
            u_ad = -(Kz0 * z0 + Kz1 * z1)
            if any_kr:
                u_ad = u_ad + Kr * r
            if any_ki:
                u_ad = u_ad - Ki * xi
            if all_norm:
                m2 = m0sq + (za0 * za0 + za1 * za1) + ra * ra
                m = np.sqrt(m2)
                in_dz = ea_norm / m <= (eps + floor / m if any_eps_a or any_nf else eps)
            elif any_norm:
                m2 = np.where(norm, m0sq + (za0 * za0 + za1 * za1) + ra * ra, 1.0)
                m = np.sqrt(m2)
                in_dz = np.where(norm, ea_norm / m, ea_norm) <= (
                    np.where(norm, eps + floor / m, eps) if any_eps_a or any_nf else eps)
            else:
                m2 = m = None
                in_dz = ea_norm <= eps
            if record:
                hist['K_z0'][:, k], hist['K_z1'][:, k] = Kz0, Kz1
                hist['K_r'][:, k], hist['K_i'][:, k] = Kr, Ki
            if adapt_any:
                go = adapt & ~in_dz
                if go.any():
                    s_e = (ea0 * PB0 + ea1 * PB1) * sgn
                    gs = gz * s_e
                    kd0 = gs * (za0 if mask0_one else za0 * mask0)
                    if m2 is not None:
                        kd0 = kd0 / m2
                    if any_mod:
                        lz, lr, li = (np.where(mod == 1, g * sig, np.where(
                            mod == 2, g * sig * np.abs(s_e) / (1.0 if m is None else m), 0.0))
                            for g in (gz, gr, gi))
                        kd0 = kd0 - lz * Kz0
                    if mask1_zero:
                        n0, p_z = _euler_scalar(Kz0, kd0, dt_s, kz_max, eps_p)
                        n1 = zero
                    else:
                        kd1 = gs * (za1 if mask1_one else za1 * mask1)
                        if m2 is not None:
                            kd1 = kd1 / m2
                        if any_mod:
                            kd1 = kd1 - lz * Kz1
                        n0, n1, p_z = _euler_vec(Kz0, Kz1, kd0, kd1, dt_s, kz_max, eps_p)
                    Kz0 = np.where(go, n0, Kz0)
                    Kz1 = np.where(go, n1, Kz1)
                    proj = p_z
                    if any_kr:
                        kdr = -gr * s_e * ra
                        if m2 is not None:
                            kdr = kdr / m2
                        if any_mod:
                            kdr = kdr - lr * Kr
                        nr, p_r = _euler_scalar(Kr, kdr, dt_s, kr_max, eps_p)
                        Kr = np.where(go & use_kr, nr, Kr)
                        proj = proj | (p_r & use_kr)
                    if any_ki:
                        kdi = gi * s_e * xi
                        if m2 is not None:
                            kdi = kdi / m2
                        if any_mod:
                            kdi = kdi - li * Ki
                        ni, p_i = _euler_scalar(Ki, kdi, dt_s, ki_max, eps_p)
                        Ki = np.where(go & use_ki, ni, Ki)
                        proj = proj | (p_i & use_ki)
                    proj = proj & go
                    b_go[j] = go
                    b_proj[j] = proj
            if any_ki:
                xi = np.where(use_ki, xi + dt_s * (y0 - r), 0.0)
            # both reference models (x_ref and z_m) advance: [x_ref; z_m] = M [x_ref; z_m] + b r
            REF = M_ref @ REF + b_ref[:, None] * r
            if any_nomref:  # its z_m is G NOM, in the rows of the A_m model's z_m
                NOM = loop.M @ NOM + loop.b[:, None] * r
                REF[2:] = np.where(nomref, loop.G @ NOM, REF[2:])
            # plant (PitchPlant.step)
            u = u_bl + u_ad
            if has_lim_any:
                u = np.where(has_lim, np.minimum(np.maximum(u, -lim), lim), u)
            if record:
                hist['deflection'][:, k] = dlt
            if chain_any:  # PitchPlant.step with delay / servo: actuator.chain_step
                if has_slim_any:
                    u = np.where(has_slim, np.minimum(np.maximum(u, -slim), slim), u)
                H[k % n_hist] = u
                x0, x1, dlt, _ = chain_step(P[S[j]].T, x0, x1, dlt,
                                            H[(k - D_del) % n_hist, cols_B],
                                            H[(k - D_del - 1) % n_hist, cols_B], rate_step)
            else:
                p = P[j]
                x0, x1 = p[0] * x0 + p[1] * x1 + p[4] * u, p[2] * alpha + p[3] * x1 + p[5] * u
            b_alpha[j] = alpha
            b_u[j] = u
            u_prev = u
            b_e2[j] = e2
            if record:
                hist['alpha'][:, k], hist['q'][:, k] = alpha, q
                hist['y_alpha'][:, k], hist['y_q'][:, k] = y0, y1
                hist['r'][:, k], hist['u_bl'][:, k], hist['u_ad'][:, k] = r, u_bl, u_ad
                hist['u'][:, k], hist['e_norm'][:, k] = u, np.where(on, e_norm, 0.0)
                hist['in_deadzone'][:, k] = in_dz & on
                hist['projecting'][:, k] = b_proj[j]
            if (k + 1) % win == 0:
                w = k // win
                acc_kz[:, w, 0], acc_kz[:, w, 1] = Kz0, Kz1
                acc['K_r'][:, w], acc['K_i'][:, w] = Kr, Ki
        _chunk_statistics(acc, b_alpha[:nc], b_u[:nc], b_e2[:nc] * on, b_go[:nc], b_proj[:nc],
                          ks, win, nom_i, bl_i, max_alpha, max_u, R)
        # freeze runaway scenarios so that the numbers stay finite
        bad = ~frozen & ~(np.isfinite(x0) & np.isfinite(x1) & (np.abs(x0) < HARD_BOUND)
                          & (np.abs(x1) < HARD_BOUND) & (max_u < HARD_BOUND))
        if bad.any():
            frozen |= bad
            t_frozen[bad] = c1 * dt_s
            for arr in (x0, x1, integ, Kz0, Kz1, Kr, Ki, xi, dlt, u_prev):
                arr[bad] = 0.0
            REF[:, bad] = 0.0
            NOM[:, bad] = 0.0
            H[:, bad] = 0.0
            FLT[:, bad] = 0.0
            NV[bad] = 0.0
            NW[bad] = 0.0
            max_alpha[bad] = np.inf
            max_u[bad] = np.inf
            adapt = adapt & ~bad
        if progress is not None:
            progress(nc)
    err_state.__exit__(None, None, None)
    if n % win:
        w = n_win - 1
        acc_kz[:, w, 0], acc_kz[:, w, 1] = Kz0, Kz1
        acc['K_r'][:, w], acc['K_i'][:, w] = Kr, Ki
    acc['sq_nominal'][~has_nom] = np.nan
    acc['sq_baseline'][~has_bl] = np.nan
    for key in ('sq_nominal', 'sq_baseline'):
        acc[key][frozen] = np.where(np.isnan(acc[key][frozen]), np.nan, np.inf)
    return BatchResult(window_steps=win, dt_s=dt_s, n_steps=n, sq_nominal=acc['sq_nominal'],
                       sq_baseline=acc['sq_baseline'], sq_e=acc['sq_e'],
                       n_adapt=acc['n_adapt'], n_proj=acc['n_proj'], K_z=acc_kz,
                       K_r=acc['K_r'], K_i=acc['K_i'], max_alpha=max_alpha, max_u=max_u,
                       t_frozen_s=t_frozen, quarter_max=acc['qmax'],
                       quarter_min=acc['qmin'], u_quarter_max=acc['uqmax'],
                       u_quarter_min=acc['uqmin'], history=hist)
