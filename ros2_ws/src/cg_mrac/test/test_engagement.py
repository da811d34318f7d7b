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

"""Engaging and disengaging a law: the fades, the held gains, the gain choice."""
import dataclasses

from cg_common.errors import ParameterError
from cg_mrac.engagement import Engagement
from cg_mrac.laws import LAWS, make_law
from cg_mrac.settings import MracSettings
import numpy as np
import pytest

DT = 0.01


def _law(name='paper', **changes):
    law = make_law(name)
    if changes:
        law.update_settings(**changes)
    return law


def test_a_run_starts_engaged_without_a_fade():
    eng = Engagement(_law())
    assert eng.engaged and eng.level == 1.0
    assert eng.apply(0.3, DT) == 0.3


def test_disengage_fades_u_ad_out_linearly_to_exactly_zero():
    eng = Engagement(_law(disengage_time_s=0.05))
    eng.disengage()
    out = [eng.apply(-0.2, DT) for _ in range(8)]
    np.testing.assert_allclose(out[:5], [-0.2, -0.16, -0.12, -0.08, -0.04], atol=1e-15)
    assert out[5:] == [0.0, 0.0, 0.0]
    assert eng.apply(float('inf'), DT) == 0.0  # disengaged: nothing of u_ad is applied


def test_engage_fades_in_and_zero_time_is_at_once():
    law = _law(engage_time_s=0.04, disengage_time_s=0.0)
    eng = Engagement(law)
    eng.disengage()
    assert eng.apply(1.0, DT) == 1.0 and eng.apply(1.0, DT) == 0.0  # 0 s: gone at the next
    eng.engage([0.0, 0.0], 0.0, DT)
    np.testing.assert_allclose([eng.apply(1.0, DT) for _ in range(6)],
                               [0.0, 0.25, 0.5, 0.75, 1.0, 1.0])


def test_joining_a_run_starts_from_the_sensed_state_and_fades_in():
    law = _law(engage_time_s=0.03)
    eng = Engagement(law)
    eng.join([0.05, 0.0], 0.05, DT)
    out = law.step([0.05, 0.0], 0.05, DT, 0.0)
    assert out.e_norm == 0.0  # the reference model starts at the sensed alpha: no error
    np.testing.assert_allclose([eng.apply(1.0, DT) for _ in range(5)],
                               [0.0, 1 / 3, 2 / 3, 1.0, 1.0])
    idle = Engagement(_law(), engaged=False)
    idle.join([0.05, 0.0], 0.05, DT)  # an inactive MRAC joins disengaged: nothing applied
    assert not idle.engaged and idle.apply(1.0, DT) == 0.0


@pytest.mark.parametrize('name', sorted(LAWS))
def test_disengaged_gains_are_held_and_adapt_again_once_engaged(name):
    law = _law(name)
    eng = Engagement(law)
    y, r = np.array([0.05, 0.02]), 0.1  # an error: every law adapts here
    for _ in range(20):
        law.step(y, r, DT, 0.01)
    eng.disengage()
    held = law.state
    assert law.core.held
    for _ in range(50):
        law.step(y * 1.5, r, DT, 0.01)
    for f in ('K_z', 'K_r', 'K_i', 'K_u'):
        np.testing.assert_array_equal(getattr(law.state, f), getattr(held, f))
    eng.engage(y * 1.5, r, DT, 0.01)
    assert not law.core.held
    np.testing.assert_allclose(law.step(y * 1.5, r, DT, 0.01).e, 0.0, atol=1e-15)


def test_engage_keeps_or_zeroes_the_gains_as_set():
    for keep in (True, False):
        law = _law(engage_keep_gains=keep)
        law.state = dataclasses.replace(law.state, K_z=np.array([0.2, 0.1]), K_r=0.3)
        eng = Engagement(law)
        eng.disengage()
        eng.engage([0.05, 0.0], 0.05, DT)
        assert law.state.K_r == (0.3 if keep else 0.0)


def test_the_user_s_adaptation_flag_is_not_changed_by_engaging():
    law = _law(adaptation_enabled=False)
    eng = Engagement(law)
    eng.disengage()
    eng.engage([0.0, 0.0], 0.0, DT)
    assert law.settings.adaptation_enabled is False and not law.core.any_adapt


@pytest.mark.parametrize('field', ['engage_time_s', 'disengage_time_s'])
@pytest.mark.parametrize('value', [-0.1, 61.0, float('nan')])
def test_fade_times_out_of_range_are_refused_by_name(field, value):
    with pytest.raises((ParameterError, ValueError), match=field):
        MracSettings(**{field: value})
