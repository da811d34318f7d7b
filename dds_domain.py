"""A ROS_DOMAIN_ID of this process's own, for the test suite (conftest.py) and bench/.

The one implementation is ``cg_bringup.domain.claim_domain_id`` (the supervisor's ``--domain
auto`` uses it too), so test, bench and supervisor runs on one machine never share a domain.
"""
from __future__ import annotations

from cg_bringup.domain import claim_domain_id

__all__ = ['claim_domain_id']
