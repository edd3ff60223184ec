"""The Petri-net workplace model of Section II.

Places are workstations, transitions are displacements or task steps, and tokens are
co-workers of two kinds (:class:`Kind`: human, UAS) with separate arcs, weights and
markings. The package provides the net (:class:`PetriNet`, incidence matrices, the
derived sets ``N_H, N_U, E', R_H, R_U``), the five constructs of Fig. 1, firing
Rules 1-5, breadth-first safety verification with the Rule-5 supervisor, the UAS-only
supervisor synthesised with the humans uncontrollable, and PNML import/export.

>>> from uascollab.petri import PetriNet, Kind, check_safety
>>> net = PetriNet(["a", "b"], ["go"], [("a", "go", 1), ("go", "b", 1)], [],
...                {"a": 1}, {})
>>> net.R_H("a")
('b',)
>>> net.fire(net.initial_marking, "go", Kind.HUMAN).as_dict(net.places)
{'human': {'b': 1}, 'uas': {}}
>>> check_safety(net).n_markings
2
"""

from uascollab.petri.constructs import CONSTRUCT_NAMES, Construct, classify_constructs
from uascollab.petri.marking import KINDS, Kind, Marking, rule5_mask
from uascollab.petri.net import ARC_TYPES, MAX_COUNT, Arc, ExtendedArc, PetriNet
from uascollab.petri.pnml import read_pnml, write_pnml
from uascollab.petri.reachability import ReachabilityGraph, SafetyReport, check_safety, explore
from uascollab.petri.supervisor import UasSupervisor, synthesize_uas_supervisor

__all__ = [
    "ARC_TYPES",
    "CONSTRUCT_NAMES",
    "KINDS",
    "MAX_COUNT",
    "Arc",
    "Construct",
    "ExtendedArc",
    "Kind",
    "Marking",
    "PetriNet",
    "ReachabilityGraph",
    "SafetyReport",
    "UasSupervisor",
    "check_safety",
    "classify_constructs",
    "explore",
    "read_pnml",
    "rule5_mask",
    "synthesize_uas_supervisor",
    "write_pnml",
]
