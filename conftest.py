"""Test-session isolation for DDS: a ROS_DOMAIN_ID of its own, localhost discovery, temp ROS_HOME.

The domain ID is taken with an exclusive lock file, so parallel test runs on one machine never
share a domain (and so never see each other's nodes). Child processes inherit the environment.

A shell without job control starts a background job (``./run.sh test &``, ``nohup``) with
SIGINT ignored, and every process the tests start would inherit that: the Ctrl-C tests would
then see their SIGINT ignored. The session takes SIGINT back (Python's default handler, which
an exec'd child sees as the default action).
"""
from __future__ import annotations

import os
import signal
import tempfile

from dds_domain import claim_domain_id


def pytest_configure(config) -> None:
    if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    os.environ['ROS_DOMAIN_ID'] = str(claim_domain_id())
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    ros_home = tempfile.mkdtemp(prefix='cg_mrac_ros_home_')
    os.environ['ROS_HOME'] = ros_home
    os.environ['ROS_LOG_DIR'] = os.path.join(ros_home, 'log')
    os.environ.setdefault('MPLBACKEND', 'Agg')
    # The graph's Fast DDS profile (a killed node leaves the graph within 4 s), as the
    # supervisor gives its nodes: the tests start nodes directly too.
    profile = os.path.join(os.path.dirname(__file__), 'ros2_ws', 'src', 'cg_bringup', 'config',
                           'fastdds_graph.xml')
    if not any(os.environ.get(v) for v in ('FASTRTPS_DEFAULT_PROFILES_FILE',
                                            'FASTDDS_DEFAULT_PROFILES_FILE')):
        os.environ['FASTRTPS_DEFAULT_PROFILES_FILE'] = profile
        os.environ['FASTDDS_DEFAULT_PROFILES_FILE'] = profile
