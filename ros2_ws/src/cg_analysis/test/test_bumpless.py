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

"""Issue 23, item 4 in-process: disengage and re-engage the recommended law without a kick."""
from cg_analysis.bumpless import measure, PERIOD_S, STEP_RATIO
from cg_mrac.settings import MracSettings
import pytest

FADE_S = MracSettings().engage_time_s  # the default fades (5 s each way)


@pytest.mark.parametrize('keep_gains', [True, False])
def test_default_fades_are_bumpless_with_sensor_noise(keep_gains):
    f = measure(FADE_S, keep_gains, noise=1.0, seed=7)  # not one of seeds 0-4 (the fades' choice)
    # the transition adds at most 1.5x to the largest elevator step of the run that stays
    # engaged, over the same 2 s with the same noise (docs/faults.md, 'Engaging and
    # disengaging': at most 0.98x with 5 s fades, seeds 0-4)
    assert f['off_step_vs_engaged'] <= STEP_RATIO and f['on_step_vs_engaged'] <= STEP_RATIO, f
    assert f['off_u_ad_exactly_0'], f
    assert f['off_max_alpha'] <= f['baseline_max_alpha'] + 1e-6, f
    assert f['on_recovery_s'] <= PERIOD_S, f


def test_without_a_fade_the_transition_kicks_and_with_one_it_does_not():
    kick = measure(0.0, True)
    smooth = measure(FADE_S, True)
    # noise-free: the square wave's own edge step (0.11 rad) is the scale
    assert kick['off_step_rad'] > 0.1 * kick['edge_step_rad'], kick
    assert smooth['off_step_rad'] < 0.01 * smooth['edge_step_rad'], smooth
    assert smooth['on_step_rad'] < 0.01 * smooth['edge_step_rad'], smooth
    # the baseline's integral takes over what u_ad carried: the fade halves alpha's transient
    # at least (measured 0.0063 against 0.0164 rad)
    assert smooth['off_alpha_dev'] < 0.5 * kick['off_alpha_dev'], (smooth, kick)
