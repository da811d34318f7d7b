"""The MRAC node's choice of adaptive law (a read-only ROS parameter)."""
from __future__ import annotations

from dataclasses import dataclass

from cg_mrac.laws import LAWS
from cg_plant.settings import setting, validate_settings

__all__ = ['MracNodeSettings']


@dataclass(frozen=True)
class MracNodeSettings:
    """Which adaptive law of ``cg_mrac.laws.LAWS`` the node runs."""

    law: str = setting('paper', 'Adaptive law (cg_mrac.laws.LAWS)', choices=tuple(sorted(LAWS)),
                       read_only=True)

    def __post_init__(self) -> None:
        validate_settings(self)
