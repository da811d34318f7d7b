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

"""A respawned MRAC joining a run under way: no kick (``Engagement.join``)."""
from cg_mrac.engagement import Engagement
from cg_mrac.laws import make_law
from cg_plant.reference import reference_value
from cg_sim.scenario import SCENARIOS
from cg_sim.simulator import simulate
import numpy as np
import pytest

DT = 0.01
#: Aft c.g., 0.05 rad square wave (period 20 s): the first plateau is 0 <= t < 10 s.
SCENARIO = SCENARIOS['fig3_aft'].replace(duration_s=8.0, plant={'dt_s': DT})


def _fly(law_name: str, *, start_from: bool, kill_s: float = 2.2, back_s: float = 3.6):
    """
    Fly SCENARIO; the MRAC dies at ``kill_s`` and a fresh one joins at ``back_s``.

    ``start_from``: the new one joins as mrac_node does (``Engagement.join``); else it starts
    at rest and at full authority (what a respawn did before issue 23).

    Between the two the plant flies on u_bl alone (the graph's fallback). Returns (t, alpha).
    """
    sc = SCENARIO
    plant, baseline = sc.plant.make_plant(), sc.baseline.make_controller()
    settings = sc.mrac if law_name == 'paper' else None  # the others: their own tuning
    law = make_law(law_name, settings)
    engagement = Engagement(law)
    t = np.arange(sc.n_steps) * DT
    alpha = np.zeros(sc.n_steps)
    u_prev = 0.0
    for k in range(sc.n_steps):
        y = plant.measure()
        r = reference_value(sc.reference, k * sc.plant.dt_ns)
        u = baseline.step(y, r, DT).u_bl
        if k == round(back_s / DT):
            law = make_law(law_name, settings)
            engagement = Engagement(law)
            if start_from:  # as mrac_node joins: from the sensed state, fading in
                engagement.join(y, r, DT, u_prev)
        if k < round(kill_s / DT) or k >= round(back_s / DT):
            u += engagement.apply(law.step(y, r, DT, u_prev).u_ad, DT)
        u_prev = plant.step(u).elevator
        alpha[k] = plant.x[0]
    return t, alpha


@pytest.mark.parametrize('law_name', ['paper', 'normalised_nominal'])
def test_a_law_joining_mid_plateau_keeps_alpha_within_the_baseline_envelope(law_name):
    """
    Issue 23, item 6: a respawned MRAC on a 0.05 rad plateau, in-process.

    Started at rest (z_m = 0 while alpha = 0.05) its error is the command and its first gains
    kick alpha beyond what the baseline alone ever does on this plateau; started from the
    sensed state it stays within that envelope.
    """
    envelope = np.max(np.abs(simulate(SCENARIO.replace(mrac_enabled=False)).alpha))
    t, kicked = _fly(law_name, start_from=False)
    _, joined = _fly(law_name, start_from=True)
    after = (t >= 3.6) & (t < 6.6)
    assert np.max(np.abs(kicked[after])) > envelope  # what the fix is for (0.080, 0.101 rad)
    assert np.max(np.abs(joined[after])) <= envelope, (np.max(np.abs(joined[after])), envelope)
