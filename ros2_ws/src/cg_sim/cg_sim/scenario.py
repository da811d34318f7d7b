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
A scenario: everything that defines one closed-loop run, shared by the simulator and the graph.

A scenario maps onto the nodes' parameters one to one: ``plant`` -> the plant node,
``baseline`` -> the baseline node, ``mrac`` (+ ``law``, ``mrac_enabled``) -> the MRAC node,
``reference`` -> the reference node. ``Scenario.from_dict`` reads the same sections from YAML.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
import math
from typing import Any, Mapping

from cg_baseline.settings import BaselineSettings
from cg_common.errors import ParameterError
from cg_common.validation import check_scalar
from cg_mrac.laws import law_settings, LAWS
from cg_mrac.settings import MracSettings
from cg_plant.plant_settings import PlantSettings
from cg_plant.reference import ReferenceSettings

__all__ = ['SCENARIOS', 'Scenario', 'get_scenario']


@dataclass(frozen=True)
class Scenario:
    """
    One closed-loop run.

    Attributes
    ----------
    name : str
    duration_s : float  run length (s); the run has round(duration_s / dt_s) steps.
    plant, baseline, mrac, reference : the settings of each node; ``mrac`` defaults to the
        law's own (``cg_mrac.laws.law_settings(law)``).
    law : name of the adaptive law (``cg_mrac.laws.LAWS``).
    mrac_enabled : False runs the baseline alone (u_ad = 0).
    mrac_schedule : ((t_s, engaged), ...): from time t_s (s) on, the augmentation is engaged
        (True) or disengaged (False), with the fades and gain choice of ``mrac``
        (``cg_mrac.engagement``); it starts engaged. Times increase, within the run.
        In-process (``simulate``, the batched study kernel); in the graph the transitions are
        the MRAC lifecycle node's.

    """

    name: str = 'custom'
    duration_s: float = 200.0
    plant: PlantSettings = field(default_factory=PlantSettings)
    baseline: BaselineSettings = field(default_factory=BaselineSettings)
    mrac: MracSettings | None = None
    reference: ReferenceSettings = field(default_factory=ReferenceSettings)
    law: str = 'paper'
    mrac_enabled: bool = True
    mrac_schedule: tuple[tuple[float, bool], ...] = ()

    def __post_init__(self) -> None:
        check_scalar('duration_s', self.duration_s, lo=0.0, lo_open=True)
        object.__setattr__(self, 'mrac_schedule', _schedule(self.mrac_schedule,
                                                            self.duration_s))
        if self.law not in LAWS:
            raise ParameterError(f'unknown law {self.law!r}; expected one of {sorted(LAWS)}')
        if self.mrac is None:
            object.__setattr__(self, 'mrac', law_settings(self.law))

    @property
    def n_steps(self) -> int:
        """Return the number of samples in the run."""
        return int(round(self.duration_s / self.plant.dt_s))

    def mrac_events(self) -> dict[int, bool]:
        """``mrac_schedule`` by sample: the first sample at or after each time -> engaged."""
        return {int(math.ceil(t_s / self.plant.dt_s - 1e-9)): engaged
                for t_s, engaged in self.mrac_schedule}

    def replace(self, **changes: Any) -> 'Scenario':
        """
        Copy with top-level changes; nested sections take dicts of field changes.

        A new ``law`` whose MRAC settings are still the old law's own starts from the new law's
        own settings (``law_settings``), with any ``mrac`` changes laid over them.
        """
        out = {}
        new_law = changes.get('law', self.law)
        if new_law != self.law and new_law in LAWS and self.mrac == law_settings(self.law):
            base = law_settings(new_law)
            mrac = changes.get('mrac', {})
            changes = {**changes, 'mrac': (dataclasses.replace(base, **mrac)
                                           if isinstance(mrac, Mapping) else mrac)}
        for key, value in changes.items():
            current = getattr(self, key)
            if dataclasses.is_dataclass(current) and isinstance(value, Mapping):
                value = dataclasses.replace(current, **value)
            out[key] = value
        return dataclasses.replace(self, **out)

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form (YAML/JSON friendly)."""
        d = dataclasses.asdict(self)
        d['reference']['sequence'] = list(d['reference']['sequence'])
        d['mrac_schedule'] = [list(item) for item in d['mrac_schedule']]
        return d

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> 'Scenario':
        """Build from ``to_dict`` output or a hand-written YAML mapping; unknown keys raise."""
        sections = {'plant': PlantSettings, 'baseline': BaselineSettings, 'mrac': MracSettings,
                    'reference': ReferenceSettings}
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ParameterError(f'unknown scenario key(s) {unknown}; expected some of '
                                 f'{sorted(known)}')
        kwargs: dict[str, Any] = {}
        for key, value in data.items():
            if key in sections:
                fields_ = {f.name for f in dataclasses.fields(sections[key])}
                bad = sorted(set(value or {}) - fields_)
                if bad:
                    raise ParameterError(f'unknown {key} setting(s) {bad}; expected some of '
                                         f'{sorted(fields_)}')
                own = key == 'mrac' and data.get('law', 'paper') in LAWS
                kwargs[key] = (law_settings(data.get('law', 'paper'), **(value or {})) if own
                               else sections[key](**(value or {})))
            else:
                kwargs[key] = value
        return cls(**kwargs)


def _schedule(items: Any, duration_s: float) -> tuple[tuple[float, bool], ...]:
    """Validate an engage/disengage schedule; return it as ((t_s, engaged), ...)."""
    out: list[tuple[float, bool]] = []
    for i, item in enumerate(items or ()):
        try:
            t_s, engaged = item
        except (TypeError, ValueError):
            raise ParameterError(f'mrac_schedule[{i}]: expected (t_s, engaged), got '
                                 f'{item!r}') from None
        t_s = check_scalar(f'mrac_schedule[{i}] time', t_s, lo=0.0, hi=duration_s)
        if not isinstance(engaged, bool):
            raise ParameterError(f'mrac_schedule[{i}]: engaged must be true or false, got '
                                 f'{engaged!r}')
        if out and t_s <= out[-1][0]:
            raise ParameterError(f'mrac_schedule[{i}]: times must increase ({t_s} s after '
                                 f'{out[-1][0]} s)')
        out.append((t_s, engaged))
    return tuple(out)


def _square(amplitude: float = 0.05, period: float = 20.0) -> ReferenceSettings:
    return ReferenceSettings(profile='square', amplitude_rad=amplitude, period_s=period)


#: Named scenarios: the paper's figures and the c.g.-motion cases.
SCENARIOS: dict[str, Scenario] = {
    # Figure 2: baseline only, unit-free alpha step, c.g. forward / middle / aft.
    'fig2_forward': Scenario('fig2_forward', 10.0, PlantSettings(cg_s_start=0.0),
                             reference=ReferenceSettings(profile='step', amplitude_rad=0.05),
                             mrac_enabled=False),
    'fig2_middle': Scenario('fig2_middle', 10.0, PlantSettings(cg_s_start=0.5),
                            reference=ReferenceSettings(profile='step', amplitude_rad=0.05),
                            mrac_enabled=False),
    'fig2_aft': Scenario('fig2_aft', 10.0, PlantSettings(cg_s_start=1.0),
                         reference=ReferenceSettings(profile='step', amplitude_rad=0.05),
                         mrac_enabled=False),
    # Figure 3: aft c.g., square wave +/-0.05 rad, period 20 s, 200 s, with adaptation.
    'fig3_aft': Scenario('fig3_aft', 200.0, PlantSettings(cg_s_start=1.0), reference=_square()),
    'forward_adaptive': Scenario('forward_adaptive', 200.0, PlantSettings(cg_s_start=0.0),
                                 reference=_square()),
    'cg_drift': Scenario('cg_drift', 400.0,
                         PlantSettings(cg_schedule='linear', cg_s_start=0.0, cg_s_end=1.0,
                                       cg_t_start_s=0.0, cg_t_end_s=300.0),
                         reference=_square()),
    'store_release': Scenario('store_release', 300.0,
                              PlantSettings(cg_schedule='step', cg_s_start=0.0, cg_s_end=1.0,
                                            cg_t_start_s=100.0),
                              reference=_square()),
}


def get_scenario(name: str) -> Scenario:
    """Return a named scenario from ``SCENARIOS``; an unknown name raises, listing the known."""
    if name not in SCENARIOS:
        raise ParameterError(f'unknown scenario {name!r}; expected one of {sorted(SCENARIOS)}')
    return SCENARIOS[name]
