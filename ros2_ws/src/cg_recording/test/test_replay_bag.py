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

"""The replay's bag content: messages chosen, foreign samples left out, stamps grouped."""
from __future__ import annotations

from cg_common.cdr_vector import encode_joint_state, encode_time_message
from cg_common.interfaces import FIELDS
from cg_recording.bag_reader import BagError
from cg_recording.bag_writer import BagWriter, OfferedQos
from cg_recording.replay_bag import load_bag, samples_by_stamp
import pytest

JS = 'sensor_msgs/msg/JointState'
RUN, OTHER = 'run-0a1b2c3d', 'run-ffff0000'


def _bag(path):
    names = FIELDS['/reference']
    with BagWriter(path) as w:
        w.add_topic('/reference', JS, [OfferedQos(depth=1000)])
        w.add_topic('/clock', 'rosgraph_msgs/msg/Clock', [OfferedQos(depth=1)])
        w.add_topic('/plant/state', JS, [OfferedQos(depth=1000)])
        w.write('/plant/state', encode_joint_state(0, FIELDS['/plant/state'], [0.0, 0.0], RUN),
                0, 0)
        for k in range(3):
            t_ns = k * 10_000_000
            w.write('/clock', encode_time_message(t_ns), t_ns, t_ns)
            w.write('/reference', encode_joint_state(t_ns, names, [0.1 * k], RUN), t_ns + 1,
                    t_ns)
        w.write('/reference', encode_joint_state(0, names, [9.0], OTHER), 30_000_001, 0)
    return path


def test_only_the_runs_own_samples_of_the_chosen_topics(tmp_path):
    content = load_bag(_bag(tmp_path / 'bag'), ['/plant/state', '/reference'])
    assert content.types == {'/plant/state': JS, '/reference': JS}
    assert [(t, log) for t, log, _ in content.messages] == [
        ('/plant/state', 0), ('/reference', 1), ('/reference', 10_000_001),
        ('/reference', 20_000_001)]
    assert any('left out 1 message(s) of other graphs' in n for n in content.notices)


def test_drop_clock_and_unknown_topics(tmp_path):
    bag = _bag(tmp_path / 'bag')
    assert set(load_bag(bag, drop_clock=True).types) == {'/plant/state', '/reference'}
    with pytest.raises(BagError, match=r"no topic\(s\) \['/nope'\]"):
        load_bag(bag, ['/nope'])


def test_samples_group_by_stamp_in_stamp_order_file_order_within():
    a0, b0 = encode_time_message(0), encode_time_message(0)
    a1 = encode_time_message(10)
    grouped = samples_by_stamp([('/a', 5, a1), ('/a', 1, a0), ('/b', 2, b0)])
    assert grouped == [(0, [('/a', a0), ('/b', b0)]), (10, [('/a', a1)])]
