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

"""
The replay's Fast DDS profile: the graph's, with a 2 ms writer heartbeat, while rclpy starts.

An acknowledgement round of a reliable writer takes about one heartbeat (Fast DDS's default is
3 s, which would make acknowledgement-paced replay crawl). ``fast_acknowledgements`` points
Fast DDS at such a profile while the replay's ROS context is created, then restores the
environment. No rclpy here: the XML is edited as text and tested without DDS.
"""
from __future__ import annotations

from contextlib import contextmanager
import os
import re
import tempfile
from typing import Iterator, MutableMapping

from cg_common.install_paths import find_share_file

__all__ = ['fast_acknowledgements', 'fastdds_profile', 'PROFILE_VARS', 'without_writer_profiles']

#: The environment variables Fast DDS reads its profile file from (old and new name).
PROFILE_VARS = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')
#: The replay's own publishers: 2 ms writer heartbeat, synchronous, no data sharing.
_WRITER_PROFILE = """  <data_writer profile_name="cg_bringup_replay" is_default_profile="true">
    <qos>
      <publishMode><kind>SYNCHRONOUS</kind></publishMode>
      <data_sharing><kind>OFF</kind></data_sharing>
    </qos>
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>2000000</nanosec></heartbeatPeriod>
    </times>
    <historyMemoryPolicy>PREALLOCATED_WITH_REALLOC</historyMemoryPolicy>
  </data_writer>
"""
_EMPTY_PROFILES = ('<?xml version="1.0" encoding="UTF-8"?>\n'
                   '<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">\n'
                   '</profiles>\n')


def without_writer_profiles(text: str) -> str:
    """Return a Fast DDS profile document (XML text) with its data_writer profiles removed."""
    return re.sub(r'[ \t]*<data_writer\b.*?</data_writer>\s*', '', text, flags=re.DOTALL)


def fastdds_profile(graph_profile: str | None = None) -> str:
    """
    Return the graph's Fast DDS profile with its writer profile swapped for the replay's.

    ``graph_profile``: the profile's text; default config/fastdds_graph.xml of the installed
    cg_bringup (an empty profile document when it is not installed).
    """
    if graph_profile is None:
        graph = find_share_file('cg_bringup', 'config/fastdds_graph.xml')
        graph_profile = graph.read_text(encoding='utf-8') if graph is not None else _EMPTY_PROFILES
    return without_writer_profiles(graph_profile).replace('</profiles>',
                                                          _WRITER_PROFILE + '</profiles>')


@contextmanager
def fast_acknowledgements(environ: MutableMapping[str, str] | None = None) -> Iterator[None]:
    """
    Give this process's Fast DDS writers a 2 ms heartbeat while its ROS context is created.

    Only when no Fast DDS profile file is set by the user (the graph's own,
    config/fastdds_graph.xml, may be: its participant lease is kept) and the RMW is Fast DDS;
    the environment (``environ``, default ``os.environ``) is restored right after (child
    processes and later nodes are not affected) and the temporary profile file removed.
    """
    env = os.environ if environ is None else environ
    rmw = env.get('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')
    users = [env[v] for v in PROFILE_VARS
             if env.get(v) and os.path.basename(env[v]) != 'fastdds_graph.xml']
    if users or not rmw.startswith('rmw_fastrtps'):
        yield
        return
    saved = {v: env.get(v) for v in PROFILE_VARS}
    fd, path = tempfile.mkstemp(prefix='cg_replay_fastdds_', suffix='.xml')
    try:
        with os.fdopen(fd, 'w') as handle:
            handle.write(fastdds_profile())
        env.update({v: path for v in PROFILE_VARS})
        yield
    finally:
        for var, value in saved.items():
            if value is None:
                env.pop(var, None)
            else:
                env[var] = value
        os.unlink(path)
