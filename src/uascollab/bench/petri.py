"""Benchmark of the Petri-net reachability analysis against SNAKES, in one run.

The nets are token rings (``L`` places ``p_i -> t_i -> p_{i+1 mod L}``, ``k``
tokens at ``p_0``); their reachable-marking count is the number of ways to put
``k`` tokens in ``L`` places, ``C(L + k - 1, k)``, which the benchmark checks. Our
exploration runs on a large ring (10^5-10^6 markings) and on the small ring that
SNAKES (``snakes.nets.StateGraph``, pure Python) explores in the same run; both
medians, rates (markings per second) and the ratios are printed.

``uascollab bench petri [--json] [--places L] [--tokens k] [--snakes-tokens k2]
[--repeats N]``
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from collections.abc import Callable
from typing import Any

from uascollab.errors import UascollabError
from uascollab.jsontext import dumps_json
from uascollab.petri import Kind, PetriNet, explore

__all__ = ["add_arguments", "main", "snakes_net", "snakes_reachable_count", "token_ring"]


def token_ring(n_places: int, n_tokens: int) -> PetriNet:
    """A human token ring with ``n_tokens`` tokens at its first place."""
    places = [f"p{i}" for i in range(n_places)]
    transitions = [f"t{i}" for i in range(n_places)]
    arcs = []
    for i in range(n_places):
        arcs += [(places[i], transitions[i], 1), (transitions[i], places[(i + 1) % n_places], 1)]
    return PetriNet(places, transitions, arcs, [], {"p0": n_tokens}, {}, name="ring")


def snakes_net(net: PetriNet) -> Any:
    """The same net in SNAKES: tokens ``"human"``/``"uas"``, one transition per mode.

    Ordinary (Rules 2-3) semantics only; a net with a dependency transition that has
    arcs of both kinds is refused, since Rule 4 mixes kinds.
    """
    import snakes.nets as sn

    out = sn.PetriNet(net.name)
    init = net.initial_marking
    for i, p in enumerate(net.places):
        tokens = ["human"] * int(init.human[i]) + ["uas"] * int(init.uas[i])
        out.add_place(sn.Place(p, tokens))
    for mode in net.modes:
        t = net.transitions[mode.transition]
        if (
            mode.dependency
            and len({m.kind for m in net.modes if m.transition == mode.transition}) > 1
        ):
            raise UascollabError(f"SNAKES baseline: dependency {t!r} mixes kinds (Rule 4)")
        name = f"{t}@{mode.kind.value}"
        out.add_transition(sn.Transition(name))
        pre, post = net.pre(mode.kind)[:, mode.transition], net.post(mode.kind)[:, mode.transition]

        def arc(w: int, kind: Kind = mode.kind) -> Any:
            value = sn.Value(kind.value)
            return value if w == 1 else sn.MultiArc([value] * w)

        for i, w in enumerate(pre):
            if w:
                out.add_input(net.places[i], name, arc(int(w)))
        for i, w in enumerate(post):
            if w:
                out.add_output(net.places[i], name, arc(int(w)))
    return out


def snakes_reachable_count(net: PetriNet) -> int:
    """Reachable markings counted by SNAKES' ``StateGraph``."""
    import snakes.nets as sn

    graph = sn.StateGraph(snakes_net(net))
    graph.build()
    return len(graph)


def _median_seconds(fn: Callable[[], int], repeats: int) -> tuple[float, int]:
    times, result = [], 0
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), result


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``uascollab bench petri``."""
    from uascollab.commands.argtypes import positive_int

    parser.add_argument("--json", action="store_true", help="print one JSON document")
    parser.add_argument("--places", type=positive_int, default=20,
                        help="ring length L (default 20)")
    parser.add_argument(
        "--tokens", type=positive_int, default=7,
        help="tokens k of the large ring (default 7: 657800)"
    )
    parser.add_argument(
        "--snakes-tokens", type=positive_int, default=4, help="tokens of the ring SNAKES explores"
    )
    parser.add_argument("--repeats", type=positive_int, default=3,
                        help="timed repetitions (median)")


def _count(n: int) -> str:
    """``n`` with thousands separators, or as a power of ten when it is huge."""
    return f"{n:,}" if n < 10**15 else f"~10^{len(str(n)) - 1}"


def main(args: argparse.Namespace) -> int:
    """Run the benchmark; returns the exit code (1 if a count is wrong)."""
    if args.repeats < 1 or args.places < 2 or args.tokens < 1 or args.snakes_tokens < 1:
        raise UascollabError(
            f"bench petri: need --repeats >= 1, --places >= 2, --tokens >= 1, --snakes-tokens "
            f">= 1 (got {args.repeats}, {args.places}, {args.tokens}, {args.snakes_tokens})"
        )
    from uascollab.petri.memory import bytes_per_marking, default_max_bytes

    budget = default_max_bytes()
    for opt, tokens in (("--tokens", args.tokens), ("--snakes-tokens", args.snakes_tokens)):
        count = math.comb(args.places + tokens - 1, tokens)  # markings of the ring
        need = count * bytes_per_marking(args.places)
        if need > budget:
            raise UascollabError(
                f"bench petri: the ring of --places {args.places} with {opt} {tokens} has "
                f"{_count(count)} markings, about {_count(need >> 20)} MiB, more than the "
                f"{budget >> 20:,} MiB a reachability analysis may use; lower "
                f"--places or {opt}")
    big, small = token_ring(args.places, args.tokens), token_ring(args.places, args.snakes_tokens)
    big_s, big_n = _median_seconds(lambda: explore(big, limit=10**8).n_markings, args.repeats)
    small_s, small_n = _median_seconds(lambda: explore(small, limit=10**8).n_markings, args.repeats)
    res: dict[str, Any] = {
        "net": f"token ring L={args.places}",
        "tokens": args.tokens,
        "markings": big_n,
        "expected_markings": math.comb(args.places + args.tokens - 1, args.tokens),
        "ours_s": big_s,
        "ours_markings_per_s": big_n / big_s,
        "small_tokens": args.snakes_tokens,
        "small_markings": small_n,
        "ours_small_s": small_s,
        "repeats": args.repeats,
    }
    try:
        import snakes.nets  # noqa: F401
    except ImportError:
        res["snakes"] = "not installed (pip install snakes)"
    else:
        sn_s, sn_n = _median_seconds(lambda: snakes_reachable_count(small), args.repeats)
        res |= {
            "snakes_small_markings": sn_n,
            "snakes_small_s": sn_s,
            "snakes_markings_per_s": sn_n / sn_s,
            "speedup_same_net": sn_s / small_s,
            "rate_ratio": (big_n / big_s) / (sn_n / sn_s),
        }
    ok = big_n == res["expected_markings"] and res.get("snakes_small_markings", small_n) == small_n
    res["counts_agree"] = ok
    if args.json:
        print(dumps_json(res, indent=2))
        return 0 if ok else 1
    print(f"Petri reachability, {res['net']} (median of {args.repeats}):")
    print(
        f"  ours   k={args.tokens}: {big_n} markings (expected {res['expected_markings']}) in "
        f"{big_s:.3f} s = {big_n / big_s:,.0f} markings/s"
    )
    print(f"  ours   k={args.snakes_tokens}: {small_n} markings in {small_s * 1e3:.1f} ms")
    if "snakes_small_s" in res:
        print(
            f"  SNAKES k={args.snakes_tokens}: {res['snakes_small_markings']} markings in "
            f"{res['snakes_small_s']:.3f} s = {res['snakes_markings_per_s']:,.0f} markings/s"
        )
        print(
            f"  speed-up on the same net: {res['speedup_same_net']:.1f}x; "
            f"rate ratio (ours large / SNAKES small): {res['rate_ratio']:.0f}x"
        )
    else:
        print(f"  SNAKES: {res['snakes']}")
    if not ok:
        print("  COUNTS DISAGREE")
    return 0 if ok else 1
