"""The closed loop of Section V, its safety monitor and result types."""

from uascollab.sim.loop import ClosedLoop, scenario_sha256, simulate
from uascollab.sim.result import STATUSES, HumanLeg, SimResult

__all__ = [
    "STATUSES",
    "ClosedLoop",
    "HumanLeg",
    "SimResult",
    "scenario_sha256",
    "simulate",
]
