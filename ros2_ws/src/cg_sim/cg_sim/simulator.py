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
In-process closed-loop simulator: the same step functions the nodes call, in one loop.

Per sample k (t_k = k dt): the plant is sensed (y_k), the reference gives r_k, the baseline and
the MRAC each compute their output from (y_k, r_k) (an input-aware law also from u_{k-1}, the
elevator of the previous sample: the command, or the servo's deflection) and advance their own
state, and the plant applies u_k = u_bl + u_ad (after the elevator limit) to advance to x_{k+1}.
The node graph runs exactly this sequence in lock-step, one message exchange per sample.
"""
from __future__ import annotations

from dataclasses import dataclass, fields

from cg_mrac.engagement import Engagement
from cg_mrac.laws import make_law
from cg_plant.reference import reference_value
from cg_sim.scenario import Scenario
import numpy as np

__all__ = ['SimResult', 'simulate']


@dataclass
class SimResult:
    """
    Time histories of one run, one row per sample (SI units: s, rad, rad/s).

    alpha, q are the true states x_k; y_alpha, y_q what the controllers sensed; u the applied
    elevator; K_z (n, 2), K_r, e (n, 2), e_norm the MRAC quantities used at each sample
    (zeros when the MRAC is off); s the c.g. position. dead_zone: the level the law's dead-zone
    test compared |e| with at each sample (``MracOutput.dead_zone``, rad, rad/s: epsilon, or
    epsilon_n m for a normalised law; zeros when the MRAC is off). K_u, estimate (n, 3),
    change: the composite law's gain on u_bl, its estimate (a21, a22, b2) and change flag
    (zeros for the other laws). engaged: 1 while the augmentation is engaged (``mrac_schedule``;
    u_ad is the applied, faded one), 0 while disengaged or the MRAC is off.
    """

    t: np.ndarray
    alpha: np.ndarray
    q: np.ndarray
    y_alpha: np.ndarray
    y_q: np.ndarray
    r: np.ndarray
    y_ref: np.ndarray
    u_bl: np.ndarray
    u_ad: np.ndarray
    u: np.ndarray
    K_z: np.ndarray
    K_r: np.ndarray
    e: np.ndarray
    e_norm: np.ndarray
    in_deadzone: np.ndarray
    projecting: np.ndarray
    s: np.ndarray
    dead_zone: np.ndarray
    K_u: np.ndarray | None = None
    estimate: np.ndarray | None = None
    change: np.ndarray | None = None
    engaged: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = len(self.t)
        self.engaged = np.zeros(n) if self.engaged is None else self.engaged
        self.K_u = np.zeros(n) if self.K_u is None else self.K_u
        self.estimate = np.zeros((n, 3)) if self.estimate is None else self.estimate
        self.change = np.zeros(n, dtype=bool) if self.change is None else self.change

    def __len__(self) -> int:
        return len(self.t)

    def as_arrays(self) -> dict[str, np.ndarray]:
        """Field name -> array (scalars excluded)."""
        return {f.name: getattr(self, f.name) for f in fields(self)
                if isinstance(getattr(self, f.name), np.ndarray)}


def simulate(scenario: Scenario) -> SimResult:
    """Run ``scenario`` in-process and return its time histories."""
    plant = scenario.plant.make_plant()
    baseline = scenario.baseline.make_controller()
    law = make_law(scenario.law, scenario.mrac) if scenario.mrac_enabled else None
    engagement = Engagement(law) if law is not None else None
    events = scenario.mrac_events()
    dt_s, dt_ns, n = scenario.plant.dt_s, scenario.plant.dt_ns, scenario.n_steps
    names = ('t', 'alpha', 'q', 'y_alpha', 'y_q', 'r', 'y_ref', 'u_bl', 'u_ad', 'u', 'K_r',
             'e_norm', 's', 'dead_zone', 'K_u', 'engaged')
    cols = {name: np.zeros(n) for name in names}
    K_z = np.zeros((n, 2))
    e = np.zeros((n, 2))
    in_dz = np.zeros(n, dtype=bool)
    proj = np.zeros(n, dtype=bool)
    estimate = np.zeros((n, 3))
    change = np.zeros(n, dtype=bool)
    u_prev = 0.0  # the elevator applied over the previous sample (input-aware laws)
    for k in range(n):
        x = plant.x
        y = plant.measure()
        r = reference_value(scenario.reference, k * dt_ns)
        bl = baseline.step(y, r, dt_s)
        u_ad = 0.0
        if law is not None:
            if k in events:
                if events[k]:
                    engagement.engage(y, r, dt_s, u_prev)
                else:
                    engagement.disengage()
            ad = law.step(y, r, dt_s, u_prev)
            u_ad = engagement.apply(ad.u_ad, dt_s)
            cols['engaged'][k] = engagement.engaged
            K_z[k], cols['K_r'][k], e[k], cols['e_norm'][k] = ad.K_z, ad.K_r, ad.e, ad.e_norm
            in_dz[k], proj[k], cols['dead_zone'][k] = ad.in_deadzone, ad.projecting, ad.dead_zone
            cols['K_u'][k], estimate[k], change[k] = ad.K_u, ad.estimate, ad.change
        applied = plant.step(bl.u_bl + u_ad)
        u_prev = applied.elevator  # the surface sensor: the deflection behind a servo
        for name, value in (('t', k * dt_s), ('alpha', x[0]), ('q', x[1]), ('y_alpha', y[0]),
                            ('y_q', y[1]), ('r', r), ('y_ref', bl.y_ref), ('u_bl', bl.u_bl),
                            ('u_ad', u_ad), ('u', applied.u_applied), ('s', applied.s)):
            cols[name][k] = value
    return SimResult(K_z=K_z, e=e, in_deadzone=in_dz, projecting=proj, estimate=estimate,
                     change=change, **cols)
