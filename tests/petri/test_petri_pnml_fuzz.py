"""Fuzzing the PNML reader and ``petri check``: mutated documents of every dialect.

Whatever the bytes, reading gives a :class:`PetriNet` or a :class:`PetriNetError`
(never another exception), and ``petri check`` in-process exits 0, 1 or 2 without
an exception escaping. ``UASCOLLAB_FUZZ_EXAMPLES`` raises the number of examples
(the CI default is kept small, about 150 per test).
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_petri_dialects import inhibitor_net, iso, pipe, pm4py, producer_consumer, tapaal, woped

from uascollab.cli import main
from uascollab.errors import PetriNetError
from uascollab.petri import PetriNet, read_pnml, write_pnml

_EXAMPLES = int(os.environ.get("UASCOLLAB_FUZZ_EXAMPLES", "150"))

SEEDS = [
    iso(producer_consumer()),
    pm4py(inhibitor_net()),
    woped(producer_consumer()),
    pipe(inhibitor_net()),
    tapaal(inhibitor_net()),
    write_pnml(read_pnml(pm4py(producer_consumer()))),
]
WEIRD = ["", "-1", "1e30", "9" * 40, "Default,x", "[/]", "\x00", "&amp;", "NaN", "0x10", " 3 "]


@st.composite
def mutated(draw: st.DrawFn) -> bytes:
    text = draw(st.sampled_from(SEEDS))
    for _ in range(draw(st.integers(1, 4))):
        op = draw(st.sampled_from(["flip", "cut", "dup", "value", "tag"]))
        if op == "flip" and text:
            i = draw(st.integers(0, len(text) - 1))
            text = text[:i] + chr(draw(st.integers(0, 0x2FF))) + text[i + 1 :]
        elif op == "cut" and text:
            i = draw(st.integers(0, len(text) - 1))
            j = draw(st.integers(i, min(len(text), i + 80)))
            text = text[:i] + text[j:]
        elif op == "dup" and text:
            i = draw(st.integers(0, len(text) - 1))
            j = draw(st.integers(i, min(len(text), i + 120)))
            text = text[:j] + text[i:j] + text[j:]
        elif op == "value":
            for marker in ("<text>", 'weight="', 'initialMarking="', "<value>"):
                if marker in text:
                    i = text.index(marker) + len(marker)
                    j = i + 1
                    text = text[:i] + draw(st.sampled_from(WEIRD)) + text[j:]
                    break
        elif op == "tag":
            old = draw(st.sampled_from(["place", "transition", "arc", "page", "net", "name"]))
            new = draw(st.sampled_from(["place", "transition", "arc", "page", "toolspecific"]))
            text = text.replace(f"<{old}", f"<{new}", 1)
    encoding = draw(st.sampled_from(["utf-8", "latin-1", "utf-16"]))
    return text.encode(encoding, errors="replace")


@settings(max_examples=_EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated())
def test_reader_never_crashes(data: bytes) -> None:
    text = data.decode("latin-1")
    try:
        net = read_pnml(text if text.lstrip().startswith("<") else "<" + text)
    except PetriNetError:
        return
    assert isinstance(net, PetriNet)


@settings(
    max_examples=max(_EXAMPLES // 3, 10),
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
@given(mutated())
def test_check_exit_codes(tmp_path: Path, data: bytes) -> None:
    path = tmp_path / "fuzz.pnml"
    path.write_bytes(data)
    try:
        code = main(["petri", "check", str(path), "--limit", "2000", "--max-memory", "64M"])
    except BaseException as exc:  # pragma: no cover - the assertion names it
        pytest.fail(f"petri check raised {type(exc).__name__}: {exc}")
    assert code in (0, 1, 2)
