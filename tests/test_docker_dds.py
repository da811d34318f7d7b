"""
The Fast DDS profile that docker/compose.yaml gives every container, checked on real processes.

docker/fastdds_udp.xml must switch the shared-memory transport off (containers do not share
/dev/shm) and still carry messages between processes over UDPv4. The compose graph uses it with
ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET (with LOCALHOST, rmw_fastrtps replaces the transports of
the profile by its own). Here the test keeps every packet on this machine: it runs the profile
with SUBNET but with one line added, an interface allow-list of 127.0.0.1.
"""
from __future__ import annotations

import os
from pathlib import Path
import subprocess
import sys
import textwrap
import xml.etree.ElementTree as ET

import pytest

ROOT = Path(__file__).resolve().parents[1]
PROFILE = ROOT / 'docker' / 'fastdds_udp.xml'

pytestmark = pytest.mark.graph

SHM_PROBE = textwrap.dedent("""
    import rclpy
    rclpy.init()
    node = rclpy.create_node('shm_probe')
    node.create_publisher(__import__('std_msgs.msg').msg.String, 'shm_probe', 10)
    maps = open('/proc/self/maps').read()
    print('SHM' if '/dev/shm/fastrtps' in maps else 'NO-SHM', flush=True)
    node.destroy_node()
    rclpy.shutdown()
""")

TALKER = textwrap.dedent("""
    import time
    import rclpy
    from std_msgs.msg import String
    rclpy.init()
    node = rclpy.create_node('udp_talker')
    pub = node.create_publisher(String, 'udp_check', 10)
    for i in range(400):
        pub.publish(String(data=f'hello {i}'))
        rclpy.spin_once(node, timeout_sec=0.05)
""")

LISTENER = textwrap.dedent("""
    import sys
    import rclpy
    from std_msgs.msg import String
    rclpy.init()
    node = rclpy.create_node('udp_listener')
    got = []
    node.create_subscription(String, 'udp_check', lambda m: got.append(m.data), 10)
    while not got:
        rclpy.spin_once(node, timeout_sec=0.1)
    maps = open('/proc/self/maps').read()
    print(got[0], 'SHM' if '/dev/shm/fastrtps' in maps else 'NO-SHM', flush=True)
""")


NS = {'p': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}


def _loopback_profile(tmp_path: Path) -> Path:
    """Return docker/fastdds_udp.xml restricted to the loopback interface (the only change)."""
    text = PROFILE.read_text()
    assert text.count('<type>UDPv4</type>') == 1, 'expected one UDPv4 transport descriptor'
    text = text.replace('<type>UDPv4</type>', '<type>UDPv4</type>\n      <interfaceWhiteList>'
                        '<address>127.0.0.1</address></interfaceWhiteList>')
    path = tmp_path / 'fastdds_udp_loopback.xml'
    path.write_text(text)
    return path


def _env(profile: Path | None) -> dict[str, str]:
    env = dict(os.environ, RMW_IMPLEMENTATION='rmw_fastrtps_cpp')
    env.pop('FASTRTPS_DEFAULT_PROFILES_FILE', None)
    env.pop('FASTDDS_DEFAULT_PROFILES_FILE', None)
    if profile is not None:
        env['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(profile)
        env['FASTDDS_DEFAULT_PROFILES_FILE'] = str(profile)
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SUBNET'
    else:
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    return env


def _probe(profile: Path | None) -> str:
    result = subprocess.run([sys.executable, '-c', SHM_PROBE], env=_env(profile),
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    return result.stdout.strip().splitlines()[-1]


def test_profile_is_a_default_udpv4_only_participant() -> None:
    root = ET.parse(PROFILE).getroot()
    participant = root.find('p:participant', NS)
    assert participant.get('is_default_profile') == 'true'
    rtps = participant.find('p:rtps', NS)
    assert rtps.findtext('p:useBuiltinTransports', namespaces=NS) == 'false'
    used = [t.text for t in rtps.findall('p:userTransports/p:transport_id', NS)]
    kinds = {d.findtext('p:transport_id', namespaces=NS): d.findtext('p:type', namespaces=NS)
             for d in root.findall('p:transport_descriptors/p:transport_descriptor', NS)}
    assert used and all(kinds[t] == 'UDPv4' for t in used), (used, kinds)


def test_profile_switches_the_shared_memory_transport_off(tmp_path: Path) -> None:
    # Without the profile Fast DDS maps its shared-memory segments: the probe can tell.
    assert _probe(None) == 'SHM'
    assert _probe(_loopback_profile(tmp_path)) == 'NO-SHM'


def test_processes_talk_over_udp_with_the_profile(tmp_path: Path) -> None:
    env = _env(_loopback_profile(tmp_path))
    listener = subprocess.Popen([sys.executable, '-c', LISTENER], env=env,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    talker = subprocess.Popen([sys.executable, '-c', TALKER], env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        out, err = listener.communicate(timeout=40)
    finally:
        for proc in (listener, talker):
            if proc.poll() is None:
                proc.kill()
            proc.wait(timeout=10)
    assert listener.returncode == 0, err
    words = out.split()
    assert words[0] == 'hello' and words[-1] == 'NO-SHM', out
