"""The closed loop of Section V, its safety monitor and result types."""

from uascollab.sim.loop import ClosedLoop, scenario_sha256, simulate
from uascollab.sim.outcome import STATUSES, run_status
from uascollab.sim.result import HumanLeg, SimResult

__all__ = [
    "STATUSES",
    "ClosedLoop",
    "HumanLeg",
    "SimResult",
    "run_status",
    "scenario_sha256",
    "simulate",
]
