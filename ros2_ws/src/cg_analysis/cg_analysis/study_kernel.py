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
Batched closed-loop kernel: many scenarios advanced per numpy step, with the nodes' own code.

``run_batch(scenarios)`` runs the per-sample sequence of ``cg_sim.simulator.simulate`` (sense,
reference, baseline step, MRAC step, plant step) for B scenarios at once, each array holding one
entry per scenario. The MRAC step is ``cg_mrac.law_core.LawCore`` itself on arrays (one core per
law and error model in the batch), the reference and the c.g. schedule are
``cg_plant.reference.reference_values`` and the schedules' ``positions``, and the baseline and
plant steps are written with the same elementwise arithmetic as ``BaselineController.step`` and
``PitchPlant.step``: a batched run equals the one-at-a-time run exactly
(cg_analysis/test/test_study_kernel.py compares every history bit for bit).

The plant's optional input delay and elevator servo (``cg_plant.actuator``) are advanced with
the plant's own ``actuator.chain_step`` on arrays: a ring buffer of past commands per scenario
(its own whole-sample delay D) and one matrix row per (c.g. position, servo, delay fraction).
A batch where neither is on takes the plain ZOH path.

Instead of full time histories the kernel accumulates per-window statistics (sums of squared
differences to a nominal and a baseline run of the same batch, model-following error, dead-zone
and projection counts, gain snapshots, the ranges of alpha - r and u per quarter window), so that
1000 s runs of hundreds of scenarios fit in memory. ``record=True`` also keeps the full
histories (short runs, tests).

Over 400 lines: one batched kernel mirroring the simulator's sample sequence.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
import math
from typing import Callable, Sequence

from cg_mrac.design import design_mrac
from cg_mrac.elementwise import ARRAY
from cg_mrac.engagement import BatchEngagement
from cg_mrac.law_core import LawCore, StepResult
from cg_mrac.laws import law_settings, LAWS
from cg_plant.actuator import chain_row, chain_step, delay_split
from cg_plant.admire import pitch_model
from cg_plant.plant import zoh
from cg_plant.reference import reference_values
from cg_sim.scenario import Scenario
import numpy as np

__all__ = ['BatchResult', 'run_batch', 'schedule_positions']

#: |x| or |u| beyond this (or non-finite) freezes a scenario: it is unstable beyond doubt.
HARD_BOUND = 1.0e3


def schedule_positions(plant_settings, k: np.ndarray) -> np.ndarray:
    """c.g. position s at steps ``k``: the plant's own ``schedule().positions(k dt)``."""
    return plant_settings.schedule().positions(np.asarray(k, dtype=float) * plant_settings.dt_s)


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
    """Per scenario: servo bandwidth (NaN: none), rate per sample, servo limit, D, f, delay on."""
    out: dict[str, list] = {k: [] for k in ('bw', 'rate_step', 'slim', 'D', 'frac', 'on')}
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
        out['on'].append(plant.input_delay_on_s if plant.input_delay_s > 0.0 else 0.0)
    return {k: np.array(v, dtype=np.int64 if k == 'D' else float) for k, v in out.items()}


@dataclass
class BatchResult:
    """
    Per-window statistics of a batch (B scenarios, W windows of ``window_steps`` samples).

    sq_nominal, sq_baseline : (B, W) sums of (alpha - alpha_ref)^2 against the scenario's
        nominal / baseline run in the batch (NaN where none was given); rad^2.
    sq_e : (B, W) sum of |e|^2.  n_adapt, n_proj : (B, W) samples outside the dead zone /
        with a projection acting.  K_z (B, W, 2), K_r, K_i, K_u (B, W): gains at each window
        end.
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
    K_u: np.ndarray | None = None
    history: dict[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.K_u is None:  # laws without the composite law's gain on u_bl
            self.K_u = np.zeros_like(self.K_r)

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


class _LawGroups:
    """The scenarios of a batch grouped by law structure, each group one ``LawCore``."""

    def __init__(self, scs: Sequence[Scenario], design) -> None:
        keys: dict[tuple, list[int]] = {}
        self.settings = []
        for i, sc in enumerate(scs):
            cfg = sc.mrac if sc.mrac is not None else law_settings(sc.law)
            self.settings.append(cfg)
            keys.setdefault((sc.law, cfg.error_model), []).append(i)
        B = len(scs)
        self.groups = []
        for (name, _), idx in keys.items():
            core = LawCore(LAWS[name], [self.settings[i] for i in idx], design, ARRAY,
                           enabled=[scs[i].mrac_enabled for i in idx])
            whole = len(idx) == B  # one group: whole arrays, no gather / scatter
            self.groups.append((core, None if whole else np.array(idx)))
        self.on = np.array([sc.mrac_enabled for sc in scs])
        #: may adapt (MRAC on, adaptation_enabled, not frozen)
        self.can_adapt = self.on & np.array([c.adaptation_enabled for c in self.settings])
        self.held = np.zeros(B, dtype=bool)  # disengaged (mrac_schedule): the gains held
        #: adaptation on now (can_adapt, not held)
        self.adapting = self.can_adapt.copy()
        self.B = B

    def gains(self) -> tuple[np.ndarray, ...]:
        """Return the gains now (K_{k+1} after a step): K_z0, K_z1, K_r, K_i, K_u, each (B,)."""
        names = ('K_z0', 'K_z1', 'K_r', 'K_i', 'K_u')
        if len(self.groups) == 1 and self.groups[0][1] is None:
            core = self.groups[0][0]
            return tuple(np.array(getattr(core, n), dtype=float) for n in names)
        out = tuple(np.zeros(self.B) for _ in names)
        for core, idx in self.groups:
            for arr, n in zip(out, names):
                arr[idx] = getattr(core, n)
        return out

    def step(self, y0, y1, r, u_prev, dt_s):
        """Step every group; returns the per-scenario outputs as (B,) arrays."""
        if len(self.groups) == 1 and self.groups[0][1] is None:
            return self.groups[0][0].step(y0, y1, r, u_prev, dt_s)
        out = None
        for core, idx in self.groups:
            o = core.step(y0[idx], y1[idx], r[idx], u_prev[idx], dt_s)
            if out is None:
                out = {f: np.zeros(self.B, dtype=np.asarray(getattr(o, f)).dtype)
                       for f in _OUT_FIELDS}
                out['estimate'] = [np.zeros(self.B) for _ in range(3)]
            for f in _OUT_FIELDS:
                out[f][idx] = getattr(o, f)
            for j in range(3):
                out['estimate'][j][idx] = o.estimate[j]
        return StepResult(**out)

    def zero(self, mask) -> None:
        """Back to the initial state for the scenarios where ``mask`` holds."""
        for core, idx in self.groups:
            core.zero(mask if idx is None else mask[idx])
        self.can_adapt = self.can_adapt & ~mask
        self.adapting = self.can_adapt & ~self.held

    # the engagement's calls (cg_mrac.engagement.BatchEngagement), arrays of B
    def start_from(self, y0, y1, r, u_prev, dt_s: float, mask) -> None:
        """Start the reference models from the sensed state where ``mask`` holds."""
        for core, idx in self.groups:
            if idx is None:
                core.start_from(y0, y1, r, u_prev, dt_s, mask)
            else:
                core.start_from(y0[idx], y1[idx], r[idx], u_prev[idx], dt_s, mask[idx])

    def reset_gains(self, mask) -> None:
        """Zero the gains where ``mask`` holds."""
        for core, idx in self.groups:
            core.reset_gains(mask if idx is None else mask[idx])

    def hold_gains(self, held) -> None:
        """Hold the gains where ``held`` holds (those of frozen scenarios stay held)."""
        self.held = np.asarray(held, dtype=bool)
        self.adapting = self.can_adapt & ~self.held
        for core, idx in self.groups:
            h = ~self.adapting  # a frozen scenario's core must not adapt again either
            core.hold_gains(h if idx is None else h[idx])


_OUT_FIELDS = ('u_ad', 'e0', 'e1', 'e_norm', 'e_dz', 'in_deadzone', 'projecting', 'K_z0',
               'K_z1', 'K_r', 'K_i', 'K_u', 'z_m0', 'z_m1', 'm', 'dead_zone', 'gain_z', 'gain_r',
               'change')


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
        K_r, K_i, K_u, e_norm, in_deadzone, projecting, deflection: the servo's at t_k, 0
        without one; a21_hat, a22_hat, b2_hat, change: the composite law's estimator; dead_zone,
        e_dz, m: the dead-zone test; engaged: 1 while the augmentation is engaged,
        ``mrac_schedule``), each (B, n).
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
    laws = _LawGroups(scs, design_mrac())
    # engage / disengage (Scenario.mrac_schedule): sample -> (engage where, disengage where)
    events: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    for i, sc in enumerate(scs):
        for k_event, engaged in sc.mrac_events().items():
            masks = events.setdefault(k_event, (np.zeros(B, dtype=bool), np.zeros(B, dtype=bool)))
            masks[0 if engaged else 1][i] = True
    engagement = BatchEngagement(laws) if events else None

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
    delay_on = CH['on']
    late_any = bool(np.any(delay_on > 0.0))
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
            key = ((ref.profile, ref.period_s, ref.t_start_s, ref.unit_s, ref.sweep_low_rad_s,
                    ref.sweep_high_rad_s), True)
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
    x_ref0 = np.zeros(B)  # the baseline's nominal loop (y_ref = x_ref0)
    x_ref1 = np.zeros(B)
    Ab_ = tuple(float(v) for v in Ab.ravel())
    Bb_ = (float(Bb[0, 0]), float(Bb[1, 0]))
    u_prev = np.zeros(B)  # the elevator over the previous sample (the surface behind a servo)
    servo = ~np.isnan(CH['bw']) if chain_any else np.zeros(B, dtype=bool)
    any_servo = bool(servo.any())

    shape = (B, n_win)
    acc = {k: np.zeros(shape) for k in ('sq_nominal', 'sq_baseline', 'sq_e', 'n_adapt',
                                        'n_proj', 'K_r', 'K_i', 'K_u')}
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
                  'K_r', 'K_i', 'K_u', 'e_norm', 'in_deadzone', 'projecting', 'deflection',
                  'a21_hat', 'a22_hat', 'b2_hat', 'change', 'dead_zone', 'e_dz', 'm',
                  'engaged')
    hist = {k: np.zeros((B, n)) for k in hist_names} if record else {}

    on = laws.on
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
            if unit:  # a unit profile times each amplitude (exact: +/-1, 0 or a sine times a)
                R[:, members] = (reference_values(dataclasses.replace(ref, amplitude_rad=1.0),
                                                  ks * dt_ns)[:, None] * amp[members])
            else:
                R[:, members] = reference_values(ref, ks * dt_ns)[:, None]
        S = np.empty((nc, B), dtype=np.int64)
        S0 = np.empty((nc, B), dtype=np.int64) if late_any else None
        for key, members in cg_groups.items():
            s_k = schedule_positions(scs[members[0]].plant, ks)
            S[:, members] = table.lookup(s_k, *(key[-1] or ()))[:, None]
            if late_any:  # the rows before the delay begins (input_delay_on_s): no split
                S0[:, members] = table.lookup(s_k, key[-1][0], 0.0)[:, None]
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
            integ = integ + dt_s * (y0 - x_ref0)
            x_ref0, x_ref1 = (Ab_[0] * x_ref0 + Ab_[1] * x_ref1 + Bb_[0] * r,
                              Ab_[2] * x_ref0 + Ab_[3] * x_ref1 + Bb_[1] * r)
            # MRAC (cg_mrac.law_core, the code AdaptiveLaw.step runs)
            if k in events:  # as simulate(): Engagement.engage / disengage, then the step
                engage, disengage = events[k]
                engagement.engage(engage, y0, y1, r, u_prev, dt_s)
                engagement.disengage(disengage)
            o = laws.step(y0, y1, r, u_prev, dt_s)
            u_ad = o.u_ad if engagement is None else engagement.apply(o.u_ad, dt_s)
            if record:
                k_prev = (o.K_z0, o.K_z1, o.K_r, o.K_i, o.K_u)
            b_go[j] = ~o.in_deadzone & laws.adapting
            b_proj[j] = o.projecting
            e2 = o.e0 * o.e0 + o.e1 * o.e1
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
                u_cur = H[(k - D_del) % n_hist, cols_B]
                u_old = H[(k - D_del - 1) % n_hist, cols_B]
                rows = S[j]
                if late_any:  # PitchPlant: before input_delay_on_s the command goes straight in
                    before = k * dt_s < delay_on
                    rows = np.where(before, S0[j], rows)
                    u_cur = np.where(before, u, u_cur)
                    u_old = np.where(before, u, u_old)
                x0, x1, dlt, _ = chain_step(P[rows].T, x0, x1, dlt, u_cur, u_old, rate_step)
            else:
                p = P[j]
                x0, x1 = p[0] * x0 + p[1] * x1 + p[4] * u, p[2] * alpha + p[3] * x1 + p[5] * u
            b_alpha[j] = alpha
            b_u[j] = u
            u_prev = np.where(servo, dlt, u) if any_servo else u
            b_e2[j] = e2
            if record:
                hist['alpha'][:, k], hist['q'][:, k] = alpha, q
                hist['y_alpha'][:, k], hist['y_q'][:, k] = y0, y1
                hist['r'][:, k], hist['u_bl'][:, k], hist['u_ad'][:, k] = r, u_bl, u_ad
                hist['u'][:, k], hist['e_norm'][:, k] = u, np.where(on, o.e_norm, 0.0)
                hist['in_deadzone'][:, k] = o.in_deadzone & on
                hist['projecting'][:, k] = b_proj[j]
                for name, v in zip(('K_z0', 'K_z1', 'K_r', 'K_i', 'K_u'), k_prev):
                    hist[name][:, k] = v
                for name, v in zip(('a21_hat', 'a22_hat', 'b2_hat'), o.estimate):
                    hist[name][:, k] = v
                hist['change'][:, k] = o.change
                hist['dead_zone'][:, k] = np.where(on, o.dead_zone, 0.0)
                hist['e_dz'][:, k] = o.e_dz
                hist['m'][:, k] = o.m
                hist['engaged'][:, k] = on if engagement is None else on & engagement.engaged
            if (k + 1) % win == 0:
                w = k // win
                acc_kz[:, w, 0], acc_kz[:, w, 1], acc['K_r'][:, w], acc['K_i'][:, w], \
                    acc['K_u'][:, w] = laws.gains()
        _chunk_statistics(acc, b_alpha[:nc], b_u[:nc], b_e2[:nc] * on, b_go[:nc], b_proj[:nc],
                          ks, win, nom_i, bl_i, max_alpha, max_u, R)
        # freeze runaway scenarios so that the numbers stay finite
        bad = ~frozen & ~(np.isfinite(x0) & np.isfinite(x1) & (np.abs(x0) < HARD_BOUND)
                          & (np.abs(x1) < HARD_BOUND) & (max_u < HARD_BOUND))
        if bad.any():
            frozen |= bad
            t_frozen[bad] = c1 * dt_s
            for arr in (x0, x1, integ, x_ref0, x_ref1, dlt, u_prev):
                arr[bad] = 0.0
            laws.zero(bad)
            H[:, bad] = 0.0
            max_alpha[bad] = np.inf
            max_u[bad] = np.inf
        if progress is not None:
            progress(nc)
    err_state.__exit__(None, None, None)
    if n % win:
        w = n_win - 1
        acc_kz[:, w, 0], acc_kz[:, w, 1], acc['K_r'][:, w], acc['K_i'][:, w], \
            acc['K_u'][:, w] = laws.gains()
    acc['sq_nominal'][~has_nom] = np.nan
    acc['sq_baseline'][~has_bl] = np.nan
    for key in ('sq_nominal', 'sq_baseline'):
        acc[key][frozen] = np.where(np.isnan(acc[key][frozen]), np.nan, np.inf)
    return BatchResult(window_steps=win, dt_s=dt_s, n_steps=n, sq_nominal=acc['sq_nominal'],
                       sq_baseline=acc['sq_baseline'], sq_e=acc['sq_e'],
                       n_adapt=acc['n_adapt'], n_proj=acc['n_proj'], K_z=acc_kz,
                       K_r=acc['K_r'], K_i=acc['K_i'], K_u=acc['K_u'], max_alpha=max_alpha,
                       max_u=max_u,
                       t_frozen_s=t_frozen, quarter_max=acc['qmax'],
                       quarter_min=acc['qmin'], u_quarter_max=acc['uqmax'],
                       u_quarter_min=acc['uqmin'], history=hist)
