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

"""``cg_testing.recording`` and ``cg_testing.hostile``: the values and messages tests check."""
from __future__ import annotations

import math

from cg_common.cdr_vector import decode_joint_state
from cg_common.interfaces import FIELDS
from cg_testing.hostile import oversized_message
from cg_testing.recording import (DT_NS, expected_value, graph_scenario, ros_executable,
                                  sample_time_ns)


def test_every_published_value_of_a_topic_is_its_own() -> None:
    """Distinct per sample and field, so a decoded message shows which one it is."""
    for topic, names in FIELDS.items():
        values = {(k, i): expected_value(topic, k, i)
                  for k in (0, 1, 999) for i in range(len(names))}
        assert all(math.isfinite(v) for v in values.values())
        assert len(set(values.values())) == len(values), topic
    assert expected_value('/reference', 5, 0) == expected_value('/reference', 5, 0)


def test_samples_are_one_millisecond_apart_from_t0() -> None:
    assert DT_NS == 1_000_000
    assert [sample_time_ns(k) for k in range(3)] == [0, DT_NS, 2 * DT_NS]
    assert sample_time_ns(2, t0_s=1.5) == 1_500_000_000 + 2 * DT_NS


def test_the_graph_scenario_is_short_and_coarse() -> None:
    sc = graph_scenario()
    assert (sc.duration_s, sc.plant.dt_s, sc.reference.period_s) == (6.0, 0.01, 2.0)
    assert sc.n_steps == 600 and sc.mrac_enabled
    assert not graph_scenario(mrac=False).mrac_enabled


def test_the_installed_recorder_is_found() -> None:
    assert ros_executable('cg_recording', 'recorder').endswith('/recorder')


def test_an_oversized_message_is_a_joint_state_of_that_many_names() -> None:
    data = oversized_message(1000, frame_id='run-x', stamp_ns=1_000_000_001)
    stamp_ns, names, positions = decode_joint_state(data)
    assert (stamp_ns, len(names), len(positions)) == (1_000_000_001, 1000, 1000)
    assert names[0] == b'j0000000' and len(set(names)) == 1000 and set(positions) == {0.1}
    assert b'run-x' in data[:64]
