"""
The graph's Fast DDS profile (config/fastdds_graph.xml): the writers' heartbeat, on real processes.

A reliable reader delivers a writer's samples in order; a sample lost on the way (a loaded
machine: the reader's shared-memory port overflowed) holds back all later ones until the
writer's next heartbeat starts the repair, and a subscriber acknowledges only when a heartbeat
asks. With Fast DDS's 3 s default the plant could end a run before the repair, and the recorder
missed the run's last samples (docs/faults.md, "Lost samples"). The profile sets 50 ms.
"""
from __future__ import annotations

import os
from pathlib import Path
import subprocess
import sys
import textwrap
import xml.etree.ElementTree as ET

from cg_recording.fastdds_profile import fastdds_profile as _fastdds_profile
import pytest

ROOT = Path(__file__).resolve().parents[1]
GRAPH_PROFILE = ROOT / 'ros2_ws' / 'src' / 'cg_bringup' / 'config' / 'fastdds_graph.xml'
DOCKER_PROFILE = ROOT / 'docker' / 'fastdds_udp.xml'
NS = {'p': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}

LISTENER = textwrap.dedent("""
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String
    rclpy.init()
    node = rclpy.create_node('ack_listener')
    got = []
    node.create_subscription(String, 'ack_check', got.append,
                             QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    print('ready', flush=True)
    while len(got) < 5:
        rclpy.spin_once(node, timeout_sec=0.1)
    print('got', len(got), flush=True)
""")

TALKER = textwrap.dedent("""
    import time
    import rclpy
    from rclpy.duration import Duration
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String
    rclpy.init()
    node = rclpy.create_node('ack_talker')
    pub = node.create_publisher(String, 'ack_check',
                                QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    while pub.get_subscription_count() == 0:
        rclpy.spin_once(node, timeout_sec=0.05)
    time.sleep(0.5)  # the reader's side of the match too
    acked = []
    for i in range(5):
        pub.publish(String(data=f'sample {i}'))
        acked.append(pub.wait_for_all_acked(Duration(seconds=1.0)))
    print(' '.join(str(a) for a in acked), flush=True)
""")


def _heartbeat_ns(root: ET.Element) -> list[int]:
    """Heartbeat periods (ns) of the default data_writer profiles in a profile document."""
    out = []
    for writer in root.findall('p:data_writer', NS):
        if writer.get('is_default_profile') == 'true':
            period = writer.find('p:times/p:heartbeatPeriod', NS)
            out.append(int(period.findtext('p:sec', '0', NS)) * 10**9
                       + int(period.findtext('p:nanosec', '0', NS)))
    return out


def test_graph_and_compose_profiles_give_every_writer_the_same_short_heartbeat() -> None:
    graph = _heartbeat_ns(ET.parse(GRAPH_PROFILE).getroot())
    assert graph == [50_000_000]
    assert _heartbeat_ns(ET.parse(DOCKER_PROFILE).getroot()) == graph


def test_the_replay_profile_replaces_the_graph_writers_heartbeat_by_its_own() -> None:
    root = ET.fromstring(_fastdds_profile())
    assert _heartbeat_ns(root) == [2_000_000]  # one default writer profile, the replay's
    assert root.find('p:participant/p:rtps/p:builtin/p:discovery_config/p:leaseDuration',
                     NS) is not None  # the graph's lease is kept


@pytest.mark.graph
def test_a_subscriber_acknowledges_within_a_second_with_the_graph_profile() -> None:
    """Each of 5 samples acknowledged within 1 s (with Fast DDS's 3 s heartbeat: often not)."""
    env = dict(os.environ, FASTRTPS_DEFAULT_PROFILES_FILE=str(GRAPH_PROFILE),
               FASTDDS_DEFAULT_PROFILES_FILE=str(GRAPH_PROFILE),
               RMW_IMPLEMENTATION='rmw_fastrtps_cpp')
    listener = subprocess.Popen([sys.executable, '-c', LISTENER], env=env, text=True,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        assert listener.stdout.readline().strip() == 'ready'
        talker = subprocess.run([sys.executable, '-c', TALKER], env=env, capture_output=True,
                                text=True, timeout=60)
        out, err = listener.communicate(timeout=30)
    finally:
        if listener.poll() is None:
            listener.kill()
            listener.wait(timeout=10)
    assert talker.returncode == 0, talker.stderr
    assert talker.stdout.split() == ['True'] * 5, talker.stdout
    assert out.split() == ['got', '5'], err


def _memory_policies(root: ET.Element) -> dict[str, str]:
    """Kind (data_writer / data_reader) -> historyMemoryPolicy of the default profiles."""
    return {kind: el.findtext('p:historyMemoryPolicy', '', NS)
            for kind in ('data_writer', 'data_reader')
            for el in root.findall(f'p:{kind}', NS) if el.get('is_default_profile') == 'true'}


def test_every_graph_profile_frees_a_readers_big_samples_and_says_so() -> None:
    """
    Check the memory policies and the mark of every graph profile.

    Readers DYNAMIC (a neighbour's 24 MB sample is freed once taken), writers what rmw_fastrtps
    sets itself, in the graph's, the compose file's and the replay's profiles; each carries the
    mark that makes a node apply them (ros_node.graph_dds_defaults).
    """
    from cg_common.ros_node import GRAPH_PROFILE_MARK

    want = {'data_writer': 'PREALLOCATED_WITH_REALLOC', 'data_reader': 'DYNAMIC'}
    for text in (GRAPH_PROFILE.read_text(), DOCKER_PROFILE.read_text(), _fastdds_profile()):
        root = ET.fromstring(text)
        assert _memory_policies(root) == want
        assert GRAPH_PROFILE_MARK in text
        builtin = root.find('p:participant/p:rtps/p:builtin', NS)  # discovery: rmw's own too
        for kind in ('readerHistoryMemoryPolicy', 'writerHistoryMemoryPolicy'):
            assert builtin.findtext(f'p:{kind}', '', NS) == 'PREALLOCATED_WITH_REALLOC', kind
        for writer in root.findall('p:data_writer', NS):
            assert writer.findtext('p:qos/p:publishMode/p:kind', '', NS) == 'SYNCHRONOUS'


def test_a_node_applies_the_graph_profiles_memory_policies_and_not_a_users(tmp_path) -> None:
    from cg_common.ros_node import graph_dds_defaults

    env = {'FASTRTPS_DEFAULT_PROFILES_FILE': str(GRAPH_PROFILE)}
    assert 'RMW_FASTRTPS_USE_QOS_FROM_XML=1' in graph_dds_defaults(env)
    assert env['RMW_FASTRTPS_USE_QOS_FROM_XML'] == '1'
    mine = tmp_path / 'mine.xml'
    mine.write_text('<profiles/>')
    env = {'FASTRTPS_DEFAULT_PROFILES_FILE': str(mine)}
    graph_dds_defaults(env)
    assert 'RMW_FASTRTPS_USE_QOS_FROM_XML' not in env  # a user's profile: rmw's own policies
    env = {'FASTRTPS_DEFAULT_PROFILES_FILE': str(GRAPH_PROFILE),
           'RMW_FASTRTPS_USE_QOS_FROM_XML': '0'}
    graph_dds_defaults(env)
    assert env['RMW_FASTRTPS_USE_QOS_FROM_XML'] == '0'  # set by the user: kept
