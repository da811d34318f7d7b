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

"""A law that joins a run under way (``start_from``): zero error, kept gains."""
import dataclasses

from cg_mrac.laws import LAWS, make_law
import numpy as np
import pytest

DT = 0.01


@pytest.mark.parametrize('name', sorted(LAWS))
def test_the_first_sample_after_start_from_has_zero_error(name):
    law = make_law(name)
    y, r, u_prev = np.array([0.05, 0.01]), 0.05, -0.02
    law.start_from(y, r, DT, u_prev)
    out = law.step(y, r, DT, u_prev)
    np.testing.assert_allclose(out.e, 0.0, atol=1e-15)
    assert out.e_norm <= 1e-15 and out.e_dz <= 1e-15


@pytest.mark.parametrize('name', sorted(LAWS))
def test_start_from_keeps_the_gains(name):
    law = make_law(name)
    law.state = dataclasses.replace(law.state, K_z=np.array([0.3, -0.1]), K_r=0.2, K_i=0.1,
                                    K_u=0.05)
    before = law.state
    law.start_from([0.05, 0.0], 0.05, DT)
    after = law.state
    for f in ('K_z', 'K_r', 'K_i', 'K_u'):
        np.testing.assert_array_equal(getattr(after, f), getattr(before, f))
    np.testing.assert_allclose(after.z_m[0], 0.05)


def test_start_from_refuses_a_non_finite_measurement():
    with pytest.raises(ValueError, match='measurement'):
        make_law('paper').start_from([np.nan, 0.0], 0.05, DT)
