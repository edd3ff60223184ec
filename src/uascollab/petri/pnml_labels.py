"""Labels and values of PNML dialects: counts, weights, names, arc types, extras.

Helpers of :mod:`uascollab.petri.pnml_read`; each raises
:class:`~uascollab.errors.PetriNetError` naming the element and the value.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET

from uascollab.errors import PetriNetError
from uascollab.petri.messages import short as _short
from uascollab.petri.net import MAX_COUNT

TOOL = "uascollab"

_ORDINARY = {"", "normal", "ordinary", "regular", "timed", "default", "standard"}
_ARC_TYPE = {
    "inhibitor": "inhibitor",
    "tapninhibitor": "inhibitor",
    "read": "read",
    "test": "read",
    "reset": "reset",
}


def _local(tag: object) -> str:
    """The name of a tag the reader's tree builder made.

    PNML (and MathML) elements have their bare name already; an element of another XML
    namespace keeps its ``{uri}name``, which never equals a PNML name
    (``pnml_read._PruningBuilder``).
    """
    return str(tag)


def _child(elem: ET.Element, name: str) -> ET.Element | None:
    for c in elem:
        if _local(c.tag).lower() == name.lower():
            return c
    return None


def _shown(elem: ET.Element) -> str:
    """An element's whole text (its children's too), bounded, for messages."""
    return _short("".join(elem.itertext()).strip(" \t\r\n"))


def _only_child(elem: ET.Element, name: str, what: str) -> ET.Element | None:
    """The one child ``<name>`` of ``elem`` (None when there is none).

    Raises
    ------
    PetriNetError
        When there are two or more: which one is meant is ambiguous (naming ``what``
        and the first two values).
    """
    found = [c for c in elem if _local(c.tag).lower() == name.lower()]
    if len(found) > 1:
        raise PetriNetError(
            f"{what} has {len(found)} <{name}> elements ({_shown(found[0])} and "
            f"{_shown(found[1])}); which one is meant is ambiguous: keep one"
        )
    return found[0] if found else None


def _plain_text(t: ET.Element, what: str) -> str | None:
    """The text of a ``<text>``/``<value>`` that must hold no element (a number)."""
    if len(t):
        raise PetriNetError(
            f"{what}: its <{_local(t.tag)}> holds a <{_local(t[0].tag)[:40]}> element "
            f"beside {_short((t.text or '').strip(XML_SPACE))} (whole text {_shown(t)}); "
            "which value is meant is ambiguous: a count is plain text"
        )
    return t.text


#: XML's whitespace (the ``S`` production): what a PNML writer may put around a value.
#: ``str.strip()`` would also remove a no-break space or an em space, which no tool writes
#: around a number, and turn ``"3\u00a0"`` into ``3``.
XML_SPACE = " \t\r\n"


def _label_text(elem: ET.Element | None) -> str | None:
    """The ``<text>`` (ISO) or ``<value>`` (PIPE) of a label element, XML space stripped."""
    if elem is None:
        return None
    for name in ("text", "value"):
        t = _child(elem, name)
        if t is not None and t.text is not None and len(t) == 0:
            return t.text.strip(XML_SPACE)
    return None


def _uascollab(elem: ET.Element) -> ET.Element | None:
    for c in elem:
        if _local(c.tag) == "toolspecific" and c.get("tool") == TOOL:
            return c
    return None


#: An integer as PNML writes it: ASCII digits only (``\\d`` and :func:`int` would also
#: take fullwidth or Arabic-Indic digits, which no PNML tool writes).
_INTEGER = re.compile(r"[ \t\r\n]*[+-]?[0-9]+[ \t\r\n]*")


def _int(value: str | None, what: str, minimum: int) -> int:
    """An integer count or weight in ``minimum..MAX_COUNT``, ASCII digits only."""
    if value is None or not value.strip(XML_SPACE):
        raise PetriNetError(f"{what} is empty; it must be an integer")
    if not _INTEGER.fullmatch(value):
        raise PetriNetError(f"{what} is {_short(value)}; it must be an integer")
    digits = value.strip(XML_SPACE).lstrip("+-")
    if len(digits) > 18:
        raise PetriNetError(
            f"{what} is a {len(digits)}-digit number; at most {MAX_COUNT} is supported "
            "(markings are int16)"
        )
    number = int(value.strip(XML_SPACE))
    if number < minimum:
        raise PetriNetError(f"{what} is {number}; it must be >= {minimum}")
    if number > MAX_COUNT:
        raise PetriNetError(
            f"{what} is {number}; at most {MAX_COUNT} is supported (markings are int16)"
        )
    return number


def _pipe_count(raw: str, what: str, minimum: int) -> int:
    """PIPE's ``Default,n`` (token classes as ``name,n`` pairs; only Default may be > 0)."""
    parts = [p.strip(XML_SPACE) for p in raw.split(",")]
    if len(parts) == 1:
        return _int(parts[0], what, minimum)
    if len(parts) % 2:
        raise PetriNetError(f"{what} is {_short(raw)}; expected PIPE's 'Default,n' pairs")
    total = None
    for name, count in zip(parts[::2], parts[1::2], strict=True):
        n = _int(count, f"{what} (token class {_short(name)})", 0)
        if name.lower() == "default":
            total = n
        elif n:
            raise PetriNetError(
                f"{what} has {n} token(s) of class {_short(name)}; only PIPE's Default class "
                "(uncoloured tokens) is supported"
            )
    if total is None:
        raise PetriNetError(f"{what} is {_short(raw)}; it has no Default token class")
    if total < minimum:
        raise PetriNetError(f"{what} is {total}; it must be >= {minimum}")
    return total


def _snakes_value(value: ET.Element, what: str) -> None:
    """A SNAKES ``<value>`` must hold a black token (``<token/>``)."""
    inner = list(value)
    if len(inner) != 1 or _local(inner[0].tag) != "token":
        kind = _local(inner[0].tag)[:40] if inner else "empty value"
        raise PetriNetError(
            f"{what} holds a coloured SNAKES value <{kind}>; only black tokens "
            "(<token/>) are P/T tokens"
        )


def _marking(el: ET.Element, what: str) -> int:
    """Tokens of an ``<initialMarking>`` (ISO text, PIPE value or SNAKES multiset)."""
    multiset = _child(el, "multiset")
    if multiset is not None:
        total = 0
        for item in multiset:
            if _local(item.tag) != "item":
                continue
            value = _child(item, "value")
            if value is None:
                raise PetriNetError(f"{what}: a SNAKES <item> has no <value>")
            _snakes_value(value, what)
            mult = _child(item, "multiplicity")
            raw = "1" if mult is None else mult.text
            total += _int(raw, f"{what} (multiplicity)", 0)
        return _int(str(total), what, 0)
    for name in ("text", "value"):
        t = _only_child(el, name, what)
        if t is not None:
            if name == "value" and len(t):
                _snakes_value(t, what)
                return 1
            raw = _plain_text(t, what)
            if not (raw or "").strip(XML_SPACE):
                return 0  # PIPE writes an empty place as <value></value>
            if name == "text":  # ISO: a number, never PIPE's "class,n" pairs
                return _int(raw, what, 0)
            return _pipe_count(raw or "", what, 0)
    if el.text and el.text.strip(XML_SPACE):
        return _pipe_count(el.text, what, 0)
    return 0


def _inscription(el: ET.Element, what: str) -> tuple[int, str | None]:
    """Weight of an ``<inscription>``, and the arc type SNAKES encodes in it."""
    for name in ("text", "value"):
        t = _only_child(el, name, what)
        if t is not None:
            if name == "value" and len(t):
                _snakes_value(t, what)
                return 1, None
            raw = _plain_text(t, what)
            if name == "text":  # ISO: a number, never PIPE's "class,n" pairs
                return _int(raw, what, 1), None
            return _pipe_count(raw or "", what, 1), None
    test = _child(el, "test")
    if test is not None:
        return _inscription(test, what)[0], "read"
    inhibitor = _child(el, "inhibitor")
    if inhibitor is not None:
        condition = _child(inhibitor, "condition")
        expr = None if condition is None else _child(condition, "expression")
        if expr is not None and (expr.text or "").strip(XML_SPACE) != "True":
            raise PetriNetError(f"{what}: a SNAKES inhibitor with a condition is not supported")
        annotation = _child(inhibitor, "annotation")
        return (1 if annotation is None else _inscription(annotation, what)[0]), "inhibitor"
    inner = [_local(c.tag)[:40] for c in el if _local(c.tag) not in ("graphics", "toolspecific")]
    if inner:
        raise PetriNetError(
            f"{what} is a <{inner[0]}> inscription (a coloured net); only integer weights "
            "are supported"
        )
    if el.text and el.text.strip(XML_SPACE):
        return _pipe_count(el.text, what, 1), None
    return 1, None


def _arc_type(el: ET.Element, what: str) -> str | None:
    """The arc's type from TAPAAL's attribute, PIPE's ``<type>`` or pm4py's ``<arctype>``."""
    raw = el.get("type")
    t = _child(el, "type")
    if raw is None and t is not None:
        raw = t.get("value") if t.get("value") is not None else _label_text(t) or t.text
    a = _child(el, "arctype")
    if raw is None and a is not None:
        raw = _label_text(a) or a.text
    if raw is None:
        return None
    key = raw.strip(XML_SPACE).lower().replace("-", "_").removesuffix("_arc").replace("_", "")
    if key in _ORDINARY:
        return "ordinary"
    if key in _ARC_TYPE:
        return _ARC_TYPE[key]
    raise PetriNetError(
        f"{what} has type {_short(raw)}; supported: ordinary, inhibitor, read (test), reset"
    )


def _tapaal_interval(el: ET.Element, what: str) -> int | None:
    """TAPAAL's ``inscription`` attribute: a weight, or the trivial interval ``[0,inf)``."""
    raw = el.get("inscription")
    if raw is None:
        return None
    text = raw.replace(" ", "")
    if text.startswith(("[", "(")) and ":" in text:
        raise PetriNetError(
            f"{what} has the inscription {_short(raw)}, a TAPAAL transport arc; transport "
            "arcs are not supported"
        )
    if text.startswith(("[", "(")):
        if text != "[0,inf)":
            raise PetriNetError(
                f"{what} has the time interval {_short(raw)}; only untimed nets are supported"
            )
        return None
    return _int(raw, f"{what} inscription", 1)


def _check_place_extras(el: ET.Element, pid: str) -> None:
    """Refuse what would change the reachable markings: capacities and time invariants."""
    cap = _child(el, "capacity")
    raw = _label_text(cap) if cap is not None else el.get("capacity")
    if raw is not None and raw.strip(XML_SPACE) not in ("", "0", "-1"):
        raise PetriNetError(
            f"place {_short(pid)} has capacity {_short(raw)}; place capacities are not supported "
            "(model them with a complementary place)"
        )
    inv = el.get("invariant")
    if inv is not None and inv.replace(" ", "") not in ("<inf", ""):
        raise PetriNetError(
            f"place {_short(pid)} has the time invariant {_short(inv)}; only untimed nets are "
            "supported"
        )


#: A MathML ``<cn>`` decimal (``0``, ``0.0``, ``.0``, ``0e0``).
_DECIMAL = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
#: TINA's unbounded upper end of a time interval (MathML ``<ci>infty</ci>``).
_INFINITY = {"infty", "inf", "infinity", "\u221e", "w"}
#: Brackets of a MathML ``<interval closure=...>`` (``closed`` by default).
_CLOSURE = {"closed": ("[", "]"), "open": ("(", ")"), "closed-open": ("[", ")"),
            "open-closed": ("(", "]")}


def _delay_text(delay: ET.Element) -> tuple[str, bool]:
    """A TINA ``<delay>`` as ``[a,b]``-style text, and whether it is ``[0,inf)``.

    TINA writes a time Petri net's static interval as ``<delay><interval
    xmlns="http://www.w3.org/1998/Math/MathML" closure="closed-open"><cn>0</cn>
    <ci>infty</ci></interval></delay>``; only ``[0,inf)`` (TINA's default, no
    constraint) is the untimed semantics.
    """
    interval = _child(delay, "interval")
    bounds = [] if interval is None else [c for c in interval if _local(c.tag) in ("cn", "ci")]
    if interval is None or len(bounds) != 2:
        inner = ", ".join(f"<{_local(c.tag)[:20]}>" for c in delay) or "nothing"
        return f"<delay> holding {inner}", False
    closure = (interval.get("closure") or "closed").strip(XML_SPACE).lower()
    left, right = _CLOSURE.get(closure, ("?", "?"))
    lo, hi = ((b.text or "").strip(XML_SPACE) for b in bounds)
    low_zero = _local(bounds[0].tag) == "cn" and _DECIMAL.fullmatch(lo) is not None \
        and float(lo) == 0.0
    high_inf = _local(bounds[1].tag) == "ci" and hi.lower() in _INFINITY
    # 0 to infinity, whatever the brackets ((0,inf) and [0,inf] too): every untimed
    # firing sequence stays possible
    return f"{left}{lo[:20]},{hi[:20]}{right}", low_zero and high_inf


def _check_transition_delay(el: ET.Element, tid: str) -> None:
    """Refuse a TINA time interval (``<delay>``) other than ``[0,inf)``.

    Under the time semantics a transition fires only inside its interval, so some
    untimed firing sequences (and a Rule-5 counterexample among them) cannot happen;
    TAPAAL's and PIPE's timing are refused alike.
    """
    delay = _child(el, "delay")
    if delay is None:
        return
    shown, untimed = _delay_text(delay)
    if not untimed:
        raise PetriNetError(
            f"transition {_short(tid)} has the time interval <delay> {shown} (a TINA time "
            "Petri net); only untimed nets are supported: under the time semantics some "
            "untimed firing sequences cannot happen"
        )


def _transition_timing(el: ET.Element) -> tuple[str, str] | None:
    """A transition's firing priority and timing as PIPE or TAPAAL write them.

    PIPE (a GSPN editor): ``<timed><value>true|false</value></timed>`` and
    ``<priority><value>n</value></priority>``; TAPAAL: a ``priority`` attribute. ``None``
    when the transition says neither.
    """
    timed = _label_text(_child(el, "timed"))
    prio = _label_text(_child(el, "priority"))
    if prio is None:
        prio = el.get("priority")
    if timed is None and prio is None:
        return None
    timing = "timed" if (timed or "").strip(XML_SPACE).lower() == "true" else "immediate"
    if timed is None:
        timing = "-"
    return timing, (prio or "").strip(XML_SPACE)


def _check_transition_timing(transitions: dict[str, ET.Element]) -> None:
    """Refuse transitions with different priorities, or immediate and timed ones mixed.

    Under PIPE's GSPN semantics an enabled immediate transition fires before any timed
    one, and of the immediate ones only those of the highest priority may fire; read as
    an untimed P/T net, every enabled transition may fire, so the reachable markings
    (and a Rule-5 verdict) would differ. A net whose transitions all share one priority
    and one timing has the same markings either way and is read.
    """
    seen: dict[tuple[str, str], str] = {}
    for tid, el in transitions.items():
        timing = _transition_timing(el)
        if timing is not None:
            seen.setdefault(timing, tid)
    if len(seen) < 2:
        return
    shown = "; ".join(
        f"{_short(tid)}: {'' if t == '-' else t + ', '}priority {_short(p) if p else '(none)'}"
        for (t, p), tid in list(seen.items())[:4])
    raise PetriNetError(
        f"transitions have different priorities or mix immediate and timed firing ({shown}): "
        "only nets in which every enabled transition may fire (untimed P/T nets) are read, "
        "and under priorities some could not; give every transition the same priority and "
        "timing"
    )
