"""A Petri net built in code: constructs, Rule-5 safety, the UAS-only supervisor, PNML.

Two humans at WS A may walk to the UAS's goal G or to F. Run:
``python examples/petri_safety.py``.
"""

from uascollab.petri import (
    PetriNet,
    check_safety,
    read_pnml,
    synthesize_uas_supervisor,
    write_pnml,
)

net = PetriNet(
    places=["A", "F", "G", "U"],
    transitions=["tAG", "tAF", "tUG"],
    human_arcs=[("A", "tAG", 1), ("tAG", "G", 1), ("A", "tAF", 1), ("tAF", "F", 1)],
    uas_arcs=[("U", "tUG", 1), ("tUG", "G", 1)],
    marking_human={"A": 2},
    marking_uas={"U": 1},
)
for c in net.constructs():
    print("construct:", c.name, c.places, c.transitions)

report = check_safety(net)
print("unsupervised:", report.n_markings, "markings, safe =", report.safe)
print("counterexample:", report.counterexample)

sup = synthesize_uas_supervisor(net)
print("UAS-only supervisor exists:", sup.exists)
print("disabled at the initial marking:", sup.disabled(net.initial_marking))

text = write_pnml(net)
again = read_pnml(text)
print("PNML round trip keeps the places:", sorted(again.places) == sorted(net.places))
