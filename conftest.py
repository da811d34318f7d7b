"""Test-session isolation for DDS: a ROS_DOMAIN_ID of its own, localhost discovery, temp ROS_HOME.

The domain ID is taken with an exclusive lock file, so parallel test runs on one machine never
share a domain (and so never see each other's nodes). Child processes inherit the environment.
"""
from __future__ import annotations

import fcntl
import os
import tempfile

_LOCK_HANDLE = None


def _claim_domain_id() -> int:
    global _LOCK_HANDLE
    lock_dir = os.path.join(tempfile.gettempdir(), 'cg_mrac_domains')
    os.makedirs(lock_dir, exist_ok=True)
    start = os.getpid() % 100
    for i in range(100):
        domain = 1 + (start + i) % 100
        handle = open(os.path.join(lock_dir, f'{domain}.lock'), 'w')
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        _LOCK_HANDLE = handle  # held until this process exits
        return domain
    raise RuntimeError('no free ROS_DOMAIN_ID in 1..100 for this test session')


def pytest_configure(config) -> None:
    os.environ['ROS_DOMAIN_ID'] = str(_claim_domain_id())
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    ros_home = tempfile.mkdtemp(prefix='cg_mrac_ros_home_')
    os.environ['ROS_HOME'] = ros_home
    os.environ['ROS_LOG_DIR'] = os.path.join(ros_home, 'log')
    os.environ.setdefault('MPLBACKEND', 'Agg')
