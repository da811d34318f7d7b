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

"""The replay's Fast DDS profile: XML edited as text, the environment swapped and restored."""
from __future__ import annotations

from pathlib import Path
import xml.etree.ElementTree as ET

from cg_recording.fastdds_profile import (fast_acknowledgements, fastdds_profile, PROFILE_VARS,
                                          without_writer_profiles)
import pytest

NS = {'p': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}
GRAPH = """<?xml version="1.0" encoding="UTF-8"?>
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="graph" is_default_profile="true">
    <rtps><builtin><discovery_config><leaseDuration><sec>4</sec></leaseDuration>
    </discovery_config></builtin></rtps>
  </participant>
  <data_writer profile_name="graph_writer" is_default_profile="true">
    <times><heartbeatPeriod><sec>0</sec><nanosec>50000000</nanosec></heartbeatPeriod></times>
  </data_writer>
  <data_reader profile_name="graph_reader" is_default_profile="true"/>
</profiles>
"""


def _writers(text: str) -> list[ET.Element]:
    return ET.fromstring(text.encode()).findall('p:data_writer', NS)


def test_writer_profiles_are_removed_and_the_rest_kept():
    text = without_writer_profiles(GRAPH)
    assert _writers(text) == []
    root = ET.fromstring(text.encode())
    assert [e.get('profile_name') for e in root] == ['graph', 'graph_reader']


def test_the_replay_profile_keeps_the_participant_and_has_a_2_ms_heartbeat():
    root = ET.fromstring(fastdds_profile(GRAPH).encode())
    (writer,) = root.findall('p:data_writer', NS)
    assert writer.get('profile_name') == 'cg_bringup_replay'
    assert writer.find('p:times/p:heartbeatPeriod/p:nanosec', NS).text == '2000000'
    assert root.find('p:participant', NS).get('profile_name') == 'graph'


def test_without_a_graph_profile_the_replay_profile_is_the_writer_alone():
    root = ET.fromstring(fastdds_profile('<profiles xmlns="%s">\n</profiles>\n'
                                         % NS['p']).encode())
    assert [e.get('profile_name') for e in root] == ['cg_bringup_replay']


def test_the_environment_points_at_the_profile_while_inside_and_is_restored():
    env = {'RMW_IMPLEMENTATION': 'rmw_fastrtps_cpp', PROFILE_VARS[0]: '/x/fastdds_graph.xml'}
    before = dict(env)
    with fast_acknowledgements(env):
        paths = {env[v] for v in PROFILE_VARS}
        assert len(paths) == 1
        path = Path(paths.pop())
        assert [w.get('profile_name') for w in _writers(path.read_text())] == [
            'cg_bringup_replay']
    assert env == before
    assert not path.exists()


@pytest.mark.parametrize('env', [
    {'RMW_IMPLEMENTATION': 'rmw_cyclonedds_cpp'},
    {PROFILE_VARS[1]: '/home/me/my_profile.xml'},
])
def test_another_rmw_or_a_users_profile_is_left_alone(env):
    before = dict(env)
    with fast_acknowledgements(env):
        assert env == before
    assert env == before


def test_restored_after_an_error_inside():
    env: dict[str, str] = {}
    with pytest.raises(RuntimeError, match='inside'):
        with fast_acknowledgements(env):
            assert set(env) == set(PROFILE_VARS)
            raise RuntimeError('inside')
    assert env == {}
