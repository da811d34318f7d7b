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

"""Reference profiles evaluated on integer-ns stamps."""
from cg_common.errors import ParameterError
import pytest


def test_list_settings_of_any_length_where_declared():
    from cg_plant.reference import ReferenceSettings, reference_value
    ref = ReferenceSettings(profile='sequence', sequence=[0.0, 0.0, 1.0, 0.05, 3.0, -0.02])
    assert [reference_value(ref, int(t * 1e9)) for t in (0.5, 1.0, 2.9, 3.5)] == [
        0.0, 0.05, 0.05, -0.02]
    with pytest.raises(ParameterError, match='sequence must be a list of numbers'):
        ReferenceSettings(sequence=5.0)
    with pytest.raises(ValueError, match='sequence times must increase'):
        ReferenceSettings(sequence=[1.0, 0.0, 0.5, 0.1])


@pytest.mark.parametrize('profile, t_s, expected', [
    ('step', 0.999, 0.0), ('step', 1.0, 0.05),
    ('square', 1.0, 0.05), ('square', 10.999, 0.05), ('square', 11.0, -0.05),
    ('square', 21.0, 0.05), ('doublet', 5.0, 0.05), ('doublet', 12.0, -0.05),
    ('doublet', 21.0, 0.0),
])
def test_profiles_switch_on_exact_stamps(profile, t_s, expected):
    from cg_plant.reference import ReferenceSettings, reference_value
    ref = ReferenceSettings(profile=profile, amplitude_rad=0.05, period_s=20.0, t_start_s=1.0)
    assert reference_value(ref, round(t_s * 1e9)) == expected


@pytest.mark.parametrize('t_s, expected', [
    (0.999, 0.0), (1.0, 0.05), (3.999, 0.05), (4.0, -0.05), (5.999, -0.05), (6.0, 0.05),
    (7.0, -0.05), (7.999, -0.05), (8.0, 0.0), (20.999, 0.0), (21.0, 0.05),
])
def test_the_3211_pulses_are_3_2_1_1_units_and_repeat(t_s, expected):
    from cg_plant.reference import ReferenceSettings, reference_value
    ref = ReferenceSettings(profile='multistep_3211', amplitude_rad=0.05, period_s=20.0,
                            t_start_s=1.0, unit_s=1.0)
    assert reference_value(ref, round(t_s * 1e9)) == expected


def test_the_sweep_goes_from_its_low_to_its_high_frequency_each_period():
    from cg_plant.reference import ReferenceSettings, reference_values
    import numpy as np
    ref = ReferenceSettings(profile='sweep', amplitude_rad=0.02, period_s=60.0,
                            sweep_low_rad_s=0.1, sweep_high_rad_s=3.0)
    t = np.arange(0, 120_000_000_000, 1_000_000)  # two periods at 1 ms
    r = reference_values(ref, t)
    assert np.max(np.abs(r)) == pytest.approx(0.02, rel=1e-4) and r[0] == 0.0
    # zero crossings: sin(phi) crosses 0 every pi of phase; the frequency climbs as
    # w(t) = w0 (w1 / w0)^(t / T), so phi(t2) - phi(t1) = w0 T / ln(w1 / w0) (w(t2) - w(t1)) / w0
    crossings = np.flatnonzero(np.signbit(r[1:]) != np.signbit(r[:-1])) * 1e-3
    c = np.log(30.0) / 60.0

    def advance(t1, t2):
        return 0.1 / c * (np.exp(c * t2) - np.exp(c * t1))

    for t1, t2 in ((20.0, 40.0), (50.0, 59.0), (80.0, 100.0)):
        got = np.count_nonzero((crossings > t1) & (crossings <= t2))
        p1, p2 = (t - 60.0 * (t >= 60.0) for t in (t1, t2))
        assert abs(got - advance(p1, p2) / np.pi) <= 1.0, (t1, t2, got)
    assert np.array_equal(r[:60_000], r[60_000:])  # it repeats
