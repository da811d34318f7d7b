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
Study cases: one closed-loop run each, named by law, tuning, command, c.g. motion and noise.

A ``Case`` is a flat, hashable record (one row of the results table). ``Case.scenario()`` turns
it into the ``Scenario`` the simulator and the batched kernel run; ``baseline()`` and
``nominal()`` give the runs it is compared with: baseline only on the same plant (same c.g.
motion, noise and seed), and the nominal response (forward c.g., baseline only, no noise).

The study's ``gamma`` and ``epsilon`` are the law's own adaptation gain and dead zone: gamma_z =
gamma_r = gamma_i and epsilon for the un-normalised laws, gamma_n and epsilon_n for the normalised
ones (cg_mrac.laws.AdaptiveLaw.gains).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields
import hashlib
import itertools
import json
import math
from typing import Any, Iterable, Sequence

from cg_common.errors import ParameterError
from cg_common.validation import check_scalar
from cg_mrac.laws import law_settings, LAWS
from cg_mrac.settings import MracSettings
from cg_plant.plant_settings import PlantSettings
from cg_plant.reference import ReferenceSettings
from cg_sim.scenario import Scenario
import numpy as np

__all__ = ['CASE_PROFILES', 'CG_EVENT_S', 'CG_MOTIONS', 'NOISE_STD', 'STUDY_DT_S', 'Case',
           'grid_cases', 'sample_cases', 'unique']

#: Sensor noise std (alpha rad, q rad/s) at noise level 1; a case's ``noise`` multiplies it.
NOISE_STD = (0.0005, 0.002)

#: c.g. motions: name -> plant settings (aft/mid/forward constant, linear drift 0 -> 1 over
#: 300 s, step 0 -> 1 at 100 s = store release).
CG_MOTIONS: dict[str, dict[str, Any]] = {
    'aft': {'cg_schedule': 'constant', 'cg_s_start': 1.0},
    'mid': {'cg_schedule': 'constant', 'cg_s_start': 0.5},
    'forward': {'cg_schedule': 'constant', 'cg_s_start': 0.0},
    'drift': {'cg_schedule': 'linear', 'cg_s_start': 0.0, 'cg_s_end': 1.0, 'cg_t_start_s': 0.0,
              'cg_t_end_s': 300.0},
    'step': {'cg_schedule': 'step', 'cg_s_start': 0.0, 'cg_s_end': 1.0, 'cg_t_start_s': 100.0},
}
#: Sample time of every study run (s): the plant's default.
STUDY_DT_S = PlantSettings().dt_s
#: Time of the c.g. event a recovery time is counted from (s): the store release, the end of
#: the drift (the plant keeps changing until then).
CG_EVENT_S = {'aft': 0.0, 'mid': 0.0, 'forward': 0.0, 'drift': 300.0, 'step': 100.0}
#: Command profiles of a case (cg_plant.reference): the square wave, the 3-2-1-1 repeated every
#: period (1 s units) and the 0.1-3 rad/s logarithmic sweep over each period.
CASE_PROFILES = ('square', 'multistep_3211', 'sweep')


@dataclass(frozen=True)
class Case:
    """
    One run of the study (all SI: rad, s).

    Attributes
    ----------
    law : key of ``cg_mrac.laws.LAWS``.
    gamma, epsilon : the law's adaptation gain and dead zone (see module docstring).
    amplitude_rad : command amplitude; period_s its period.
    profile : the command (``CASE_PROFILES``).
    cg : key of ``CG_MOTIONS``.
    noise : multiple of ``NOISE_STD``; seed : noise seed.
    duration_s : run length.
    extra : further MracSettings fields as sorted (name, value) pairs (m0, modification, ...).

    """

    law: str = 'paper'
    gamma: float = 100.0
    epsilon: float = 0.02
    amplitude_rad: float = 0.05
    cg: str = 'aft'
    noise: float = 0.0
    duration_s: float = 200.0
    period_s: float = 20.0
    seed: int = 0
    extra: tuple = field(default_factory=tuple)
    profile: str = 'square'

    def __post_init__(self) -> None:
        if self.law not in LAWS:
            raise ParameterError(f'unknown law {self.law!r}; expected one of {sorted(LAWS)}')
        if self.profile not in CASE_PROFILES:
            raise ParameterError(f'unknown command profile {self.profile!r}; expected one of '
                                 f'{list(CASE_PROFILES)}')
        if self.cg not in CG_MOTIONS:
            raise ParameterError(f'unknown c.g. motion {self.cg!r}; expected one of '
                                 f'{sorted(CG_MOTIONS)}')
        check_scalar('noise', self.noise, lo=0.0)
        if round(check_scalar('duration_s', self.duration_s, lo=0.0, lo_open=True)
                 / STUDY_DT_S) < 1:
            raise ParameterError(f'duration_s must be at least one sample ({STUDY_DT_S} s); '
                                 f'found {self.duration_s}')
        check_scalar('period_s', self.period_s, lo=0.0, lo_open=True)
        if check_scalar('amplitude_rad', self.amplitude_rad, lo=-1.0, hi=1.0) == 0.0:
            raise ParameterError('amplitude_rad must not be 0 (the measures are relative to '
                                 'it); found 0.0')
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) \
                or self.seed < 0:
            raise ParameterError(f'seed must be an integer >= 0; found {self.seed!r}')
        extra = tuple(sorted((str(k), v) for k, v in dict(self.extra).items()))
        object.__setattr__(self, 'extra', extra)
        self.mrac_settings()  # validates gamma, epsilon and extra

    @property
    def case_id(self) -> str:
        """Stable 16-hex-digit id of the case (the resume key)."""
        text = json.dumps(self.as_row(), sort_keys=True, default=str)
        return hashlib.sha1(text.encode()).hexdigest()[:16]

    def as_row(self) -> dict[str, Any]:
        """Flat dict of the case's fields (extra as a JSON string)."""
        row = asdict(self)
        row['extra'] = json.dumps(dict(self.extra), sort_keys=True)
        return row

    def mrac_settings(self) -> MracSettings:
        """Return the MRAC settings of this case."""
        changes: dict[str, Any] = dict(self.extra)
        if LAWS[self.law].normalised:
            changes.update(gamma_n=self.gamma, epsilon_n=self.epsilon)
        else:
            changes.update(gamma_z=self.gamma, gamma_r=self.gamma, gamma_i=self.gamma,
                           epsilon=self.epsilon)
        known = {f.name for f in fields(MracSettings)}
        unknown = sorted(set(changes) - known)
        if unknown:
            raise ParameterError(f'bad MRAC setting in extra {dict(self.extra)}: unknown name(s) '
                                 f'{unknown}; expected some of {sorted(known)}')
        return law_settings(self.law, **changes)

    def _plant(self, cg: str, noise: float) -> PlantSettings:
        return PlantSettings(**CG_MOTIONS[cg], noise_alpha_rad=noise * NOISE_STD[0],
                             noise_q_rad_s=noise * NOISE_STD[1], seed=self.seed)

    def _reference(self) -> ReferenceSettings:
        return ReferenceSettings(profile=self.profile, amplitude_rad=self.amplitude_rad,
                                 period_s=self.period_s)

    def scenario(self) -> Scenario:
        """Return the adaptive run."""
        return Scenario(f'study-{self.case_id}', self.duration_s, self._plant(self.cg, self.noise),
                        mrac=self.mrac_settings(), reference=self._reference(), law=self.law)

    def baseline(self) -> Scenario:
        """Baseline only on the same plant (c.g. motion, noise, seed)."""
        return Scenario('baseline', self.duration_s, self._plant(self.cg, self.noise),
                        reference=self._reference(), mrac_enabled=False)

    def nominal(self) -> Scenario:
        """Return the nominal response: forward c.g., baseline only, no noise."""
        return Scenario('nominal', self.duration_s, self._plant('forward', 0.0),
                        reference=self._reference(), mrac_enabled=False)


def _extra_pairs(extra: dict[str, Any] | None) -> tuple:
    return tuple(sorted((extra or {}).items()))


def grid_cases(laws: Sequence[str], gammas: Sequence[float], epsilons: Sequence[float],
               amplitudes: Sequence[float], cgs: Sequence[str] = ('aft',),
               noises: Sequence[float] = (0.0,), duration_s: float = 200.0,
               extra: dict[str, Any] | None = None, seed: int = 0,
               period_s: float = 20.0, seeds: int = 1) -> list[Case]:
    """Every combination of the given values (full factorial grid); noisy cases ``seeds`` times."""
    ex = _extra_pairs(extra)
    return [Case(law=law, gamma=float(g), epsilon=float(e), amplitude_rad=float(a), cg=cg,
                 noise=float(nz), duration_s=float(duration_s), period_s=float(period_s),
                 seed=s, extra=ex)
            for law, g, e, a, cg, nz in itertools.product(laws, gammas, epsilons, amplitudes,
                                                          cgs, noises)
            for s in (range(seed, seed + seeds) if nz > 0 else (seed,))]


def _log_uniform(rng: np.random.Generator, lo: float, hi: float, n: int) -> np.ndarray:
    if not (math.isfinite(lo) and math.isfinite(hi)) or lo <= 0 or hi < lo:
        raise ParameterError(f'log-uniform range needs 0 < lo <= hi (finite); found [{lo}, {hi}]')
    return np.exp(rng.uniform(np.log(lo), np.log(hi), n))


def sample_cases(n: int, laws: Sequence[str], gamma_range: tuple[float, float],
                 epsilon_range: tuple[float, float], amplitude_range: tuple[float, float],
                 cgs: Sequence[str] = ('aft',), noises: Sequence[float] = (0.0,),
                 duration_s: float = 200.0, extra: dict[str, Any] | None = None,
                 seed: int = 0, period_s: float = 20.0) -> list[Case]:
    """
    ``n`` random cases: gamma, epsilon and amplitude log-uniform, the rest uniform choices.

    The same ``seed`` gives the same cases (so an interrupted sample study resumes).
    """
    rng = np.random.default_rng(seed)
    g = _log_uniform(rng, *gamma_range, n)
    e = _log_uniform(rng, *epsilon_range, n)
    a = _log_uniform(rng, *amplitude_range, n)
    law_i = rng.integers(0, len(laws), n)
    cg_i = rng.integers(0, len(cgs), n)
    nz_i = rng.integers(0, len(noises), n)
    ex = _extra_pairs(extra)
    return [Case(law=laws[law_i[i]], gamma=float(g[i]), epsilon=float(e[i]),
                 amplitude_rad=float(a[i]), cg=cgs[cg_i[i]], noise=float(noises[nz_i[i]]),
                 duration_s=float(duration_s), period_s=float(period_s), seed=seed, extra=ex)
            for i in range(n)]


def unique(cases: Iterable[Case]) -> list[Case]:
    """Cases without repeats, in first-seen order."""
    seen: dict[str, Case] = {}
    for c in cases:
        seen.setdefault(c.case_id, c)
    return list(seen.values())
