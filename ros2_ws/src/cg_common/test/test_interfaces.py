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

"""The interface schema: every field of every named-vector topic once, with a unit and meaning."""
from cg_common import interfaces


def test_the_schema_names_every_field_once_with_a_unit_and_a_meaning() -> None:
    assert set(interfaces.FIELD_SPECS) <= set(interfaces.TOPICS)
    units: dict[str, str] = {}
    for topic, fields in interfaces.FIELD_SPECS.items():
        names = [f.name for f in fields]
        assert len(set(names)) == len(names), topic
        assert tuple(names) == interfaces.FIELDS[topic]
        for f in fields:
            assert f.unit and f.meaning, (topic, f.name)
            # a name on two topics (u_bl, u_ad) is one quantity: one unit
            assert units.setdefault(f.name, f.unit) == f.unit, (topic, f.name)


def test_the_gain_units_follow_from_u_ad() -> None:
    """u_ad = -K_z z + K_r r (rad), z = [alpha (rad), alpha_dot (rad/s)]: K_alphadot is in s."""
    units = {f.name: f.unit for f in interfaces.FIELD_SPECS['/mrac/output']}
    assert units['u_ad'] == 'rad'
    assert (units['K_alpha'], units['K_alphadot'], units['K_r'], units['K_u']) == ('1', 's', '1',
                                                                                   '1')
