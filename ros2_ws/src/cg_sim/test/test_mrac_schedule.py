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

"""Scheduled engage / disengage in ``simulate`` (``Scenario.mrac_schedule``)."""
from cg_common.errors import ParameterError
from cg_sim.scenario import Scenario, SCENARIOS
from cg_sim.simulator import simulate
import numpy as np
import pytest

SC = SCENARIOS['fig3_aft'].replace(duration_s=40.0, plant={'dt_s': 0.01})


def test_no_schedule_is_the_run_as_before_and_engaged_throughout():
    plain = simulate(SC)
    again = simulate(SC.replace(mrac_schedule=()))
    np.testing.assert_array_equal(plain.alpha, again.alpha)
    assert np.all(plain.engaged == 1.0)
    assert np.all(simulate(SC.replace(mrac_enabled=False)).engaged == 0.0)


def test_the_run_is_unchanged_until_the_first_transition_and_u_ad_is_0_after_the_fade():
    plain = simulate(SC)
    sc = SC.replace(mrac_schedule=((15.0, False), (25.0, True)), mrac={'disengage_time_s': 0.5})
    res = simulate(sc)
    k_off, k_on = 1500, 2500
    np.testing.assert_array_equal(res.alpha[:k_off + 1], plain.alpha[:k_off + 1])
    assert np.all(res.engaged[k_off:k_on] == 0.0) and np.all(res.engaged[k_on:] == 1.0)
    assert res.u_ad[k_off] == plain.u_ad[k_off]  # the fade starts at the transition's sample
    assert np.all(res.u_ad[k_off + 50:k_on] == 0.0)
    assert np.all(res.u_ad[k_off + 1:k_off + 50] != 0.0)
    # held while disengaged; engaged again, the error starts at zero (start_from)
    np.testing.assert_array_equal(res.K_r[k_off:k_on], res.K_r[k_off])
    np.testing.assert_allclose(res.e[k_on], 0.0, atol=1e-15)


def test_the_schedule_round_trips_and_bad_ones_are_refused():
    sc = SC.replace(mrac_schedule=((5.0, False), (7.5, True)))
    assert Scenario.from_dict(sc.to_dict()) == sc
    assert Scenario.from_dict({**sc.to_dict(), 'mrac_schedule': [[5, False]]}).mrac_schedule == (
        (5.0, False),)
    for bad, match in (([(5.0, False), (5.0, True)], 'increase'), ([(50.0, False)], 'time'),
                       ([(1.0, 'no')], 'true or false'), ([1.0], r'\(t_s, engaged\)'),
                       ([(float('nan'), True)], 'time')):
        with pytest.raises(ParameterError, match=match):
            SC.replace(mrac_schedule=bad)
