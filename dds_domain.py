"""A ROS_DOMAIN_ID of this process's own, shared by the test suite (conftest.py) and bench/.

The ID is taken with an exclusive lock file in $TMPDIR/cg_mrac_domains, so parallel test and bench
runs on one machine never share a DDS domain (and never see each other's nodes).
"""
from __future__ import annotations

import fcntl
import os
import tempfile

__all__ = ['claim_domain_id']

_LOCK = None
_DOMAIN: int | None = None


def claim_domain_id() -> int:
    """Return a free domain ID in 1..100, locked until this process exits (same ID on re-call)."""
    global _LOCK, _DOMAIN
    if _DOMAIN is not None:
        return _DOMAIN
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
        _LOCK, _DOMAIN = handle, domain  # the lock is held until this process exits
        return domain
    raise RuntimeError('no free ROS_DOMAIN_ID in 1..100 for this run')
