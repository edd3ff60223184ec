"""What a sweep varies: ``--vary NAME=SPEC`` options, parsed and sampled per run.

``NAME`` is a dotted override path into the scenario document (as understood by
:func:`uascollab.scenario.apply_overrides`, for example ``planner.c0`` or
``humans.*.motion.distraction``). ``SPEC`` is one of

=============================  ==========================================================
``[a,b,c]`` or ``a,b,c``       a list of values (numbers, ``true``/``false``, ``null``,
                               or text; quote text with ``'`` or ``"`` to keep commas)
``range(start,stop[,step])``   the integers of Python's ``range`` (stop excluded)
``linspace(a,b,n)``            ``n`` evenly spaced floats from ``a`` to ``b`` inclusive
``uniform(a,b)``               a float drawn uniformly from ``[a, b)``
``normal(mu,sigma)``           a float drawn from the normal law ``N(mu, sigma²)``
``choice(a,b,c)``              one of the values, drawn with equal probability
``randint(a,b)``               an integer drawn uniformly from ``a..b``, both included
=============================  ==========================================================

Lists, ranges and linspaces are *enumerated*: together they form a full-factorial grid
(the product of every enumerated option, the last ``--vary`` changing fastest) and run
``i`` takes grid point ``i mod (grid size)``, so ``--runs`` equal to a multiple of the grid
size covers every combination equally often. Distributions are *sampled*: the value of
option ``NAME`` for run ``i`` is drawn from a generator seeded by
``(base seed, i, crc32(NAME))``. Either way a run's values depend only on the base seed
and its run index, never on the order in which runs execute or on the other options'
distributions, and every planner of the sweep sees the same values for the same run.
"""

from __future__ import annotations

import math
import re
import zlib
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from uascollab.errors import SweepError

#: A value a sweep can put into the scenario document (JSON scalar).
Scalar = bool | int | float | str | None

_NAME_RE = re.compile(r"^[A-Za-z0-9_*-]+(\.[A-Za-z0-9_*-]+)*$")
_CALL_RE = re.compile(r"^\s*([a-z]+)\s*\((.*)\)\s*$", re.DOTALL)
_NUMBER_RE = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")
_INT_RE = re.compile(r"^[+-]?\d+$")

#: Most dot-separated parts of a NAME (a scenario document is far shallower).
MAX_NAME_PARTS = 32
#: Longest text of an option quoted in a message, characters.
MAX_QUOTED_CHARS = 80

#: Most values one enumerated option may have (a range or linspace is refused beyond,
#: before its values are made).
MAX_ENUMERATED_VALUES = 100_000

#: Names that cannot be varied, with the reason given to the user.
RESERVED_NAMES: dict[str, str] = {
    "seed": "the seed of run i is always --seed + i (the scenario's seed is replaced); "
    "choose the base seed with --seed and the number of seeds with --runs",
}

#: Spec kinds whose values are enumerated over the runs (the factorial grid).
ENUMERATED_KINDS: tuple[str, ...] = ("list", "range", "linspace")
#: Spec kinds whose values are drawn at random for each run.
SAMPLED_KINDS: tuple[str, ...] = ("uniform", "normal", "choice", "randint")


@dataclass(frozen=True)
class VarySpec:
    """One parsed ``--vary NAME=SPEC`` option.

    Parameters
    ----------
    name : str
        Dotted override path into the scenario document.
    kind : str
        One of :data:`ENUMERATED_KINDS` or :data:`SAMPLED_KINDS`.
    values : tuple
        For enumerated kinds, every value of the option in order; for ``choice``, the
        candidates.
    params : tuple of float (int for ``randint``)
        Distribution parameters: ``(a, b)`` for ``uniform`` and ``randint``,
        ``(mu, sigma)`` for ``normal``; empty otherwise.
    text : str
        The option as the user wrote it (``NAME=SPEC``), kept for the manifest.
    """

    name: str
    kind: str
    values: tuple[Scalar, ...] = ()
    params: tuple[float, ...] = ()
    text: str = ""

    @property
    def enumerated(self) -> bool:
        """Whether the values are enumerated over runs (list, range, linspace)."""
        return self.kind in ENUMERATED_KINDS

    def canonical(self) -> str:
        """A normalised ``NAME=kind(...)`` text: equal for equal options."""
        if self.kind == "randint":  # whole-number bounds, as written
            args = ",".join(str(int(p)) for p in self.params)
        elif self.kind in ("uniform", "normal"):
            args = ",".join(repr(p) for p in self.params)
        else:
            args = ",".join(repr(v) for v in self.values)
        return f"{self.name}={self.kind}({args})"

    def sample(self, base_seed: int, run_index: int) -> Scalar:
        """Draw this option's value for one run of a sampled kind.

        Parameters
        ----------
        base_seed : int
            The sweep's ``--seed`` (non-negative).
        run_index : int
            0-based index of the run.

        Returns
        -------
        value : bool, int, float, str or None
        """
        if self.enumerated:
            raise SweepError(f"--vary {self.name}: {self.kind} is enumerated, not sampled")
        tag = zlib.crc32(self.name.encode("utf-8"))
        rng = np.random.default_rng(np.random.SeedSequence([base_seed, run_index, tag]))
        if self.kind == "uniform":
            return float(rng.uniform(self.params[0], self.params[1]))
        if self.kind == "normal":
            return float(rng.normal(self.params[0], self.params[1]))
        if self.kind == "randint":
            return int(rng.integers(int(self.params[0]), int(self.params[1]), endpoint=True))
        return self.values[int(rng.integers(len(self.values)))]


def _q(text: object, limit: int = MAX_QUOTED_CHARS) -> str:
    """``repr`` of a user's text, cut to ``limit`` characters (``…`` marks the cut)."""
    s = str(text)
    r = repr(s if len(s) <= limit else s[: limit - 1] + "…")
    return r


def parse_scalar(token: str, option: str = "") -> Scalar:
    """Read one literal of a SPEC: int, float, ``true``/``false``, ``null`` or text.

    Quoted text (``'a,b'`` or ``"a,b"``) is returned without its quotes and never
    converted to a number.

    Parameters
    ----------
    token : str
        The literal.
    option : str
        The whole ``--vary`` option, named in messages.

    Raises
    ------
    SweepError
        An integer literal too long for Python to convert (more than 4300 digits).
    """
    tok = token.strip()
    if len(tok) >= 2 and tok[0] == tok[-1] and tok[0] in "'\"":
        return tok[1:-1]
    low = tok.lower()
    if low in ("true", "false"):
        return low == "true"
    if low in ("null", "none"):
        return None
    if _INT_RE.match(tok):
        try:
            return int(tok)
        except ValueError:  # more digits than sys.get_int_max_str_digits()
            raise SweepError(
                f"--vary {_q(option or tok)}: the integer {_q(tok, 30)} has {len(tok):,} "
                "characters, too many to be a value"
            ) from None
    if _NUMBER_RE.match(tok) or low in ("inf", "+inf", "-inf"):
        return float(tok)
    return tok


def _split_args(body: str, option: str) -> list[str]:
    """Split ``body`` at top-level commas, honouring quotes."""
    parts: list[str] = []
    buf: list[str] = []
    quote = ""
    for ch in body:
        if quote:
            buf.append(ch)
            if ch == quote:
                quote = ""
        elif ch in "'\"":
            quote = ch
            buf.append(ch)
        elif ch == ",":
            parts.append("".join(buf))
            buf = []
        else:
            buf.append(ch)
    if quote:
        raise SweepError(f"--vary {_q(option)}: unterminated quote {quote}")
    if len(parts) + 1 > MAX_ENUMERATED_VALUES:
        raise SweepError(f"--vary {_q(option)}: more than {MAX_ENUMERATED_VALUES:,} values")
    parts.append("".join(buf))
    if any(not p.strip() for p in parts):
        raise SweepError(f"--vary {_q(option)}: empty value in {_q(body)}")
    return parts


def _numbers(args: list[str], option: str, kind: str, count: int) -> list[float]:
    if len(args) != count:
        raise SweepError(f"--vary {_q(option)}: {kind} takes {count} arguments, got {len(args)}")
    out: list[float] = []
    for a in args:
        v = parse_scalar(a, option)
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise SweepError(
                f"--vary {_q(option)}: {kind} needs finite numbers, got {_q(a.strip(), 30)}")
        out.append(float(v))
    return out


def _integers(args: list[str], option: str, kind: str) -> list[int]:
    out: list[int] = []
    for a in args:
        v = parse_scalar(a, option)
        if isinstance(v, bool) or not isinstance(v, int):
            raise SweepError(
                f"--vary {_q(option)}: {kind} needs integers, got {_q(a.strip(), 30)}"
                + (" (use linspace for floats)" if kind == "range" else "")
            )
        out.append(v)
    return out


def _range_length(r: range) -> int:
    """``len(r)`` for any bounds: ``len`` raises OverflowError past ``sys.maxsize``
    values (``range(0, 10**23)`` was an internal error, exit 3, not a refusal)."""
    return max(0, -((r.start - r.stop) // r.step))


def parse_vary(option: str) -> VarySpec:
    """Parse one ``NAME=SPEC`` option (see the module docstring for SPEC).

    Parameters
    ----------
    option : str
        The text after ``--vary``.

    Returns
    -------
    VarySpec

    Raises
    ------
    SweepError
        The option has no ``=``, a malformed or reserved name (:data:`RESERVED_NAMES`:
        ``seed``), an unknown function, a wrong number of arguments, an empty or invalid
        value, or more than :data:`MAX_ENUMERATED_VALUES` values; the message quotes
        the option.

    Examples
    --------
    >>> parse_vary("planner.c0=linspace(1,3,3)").values
    (1.0, 2.0, 3.0)
    >>> parse_vary("humans.*.departure_step=randint(0,4)").params
    (0, 4)
    """
    if "=" not in option:
        raise SweepError(f"--vary {_q(option)}: expected NAME=SPEC")
    name, spec = (s.strip() for s in option.split("=", 1))
    if name.count(".") + 1 > MAX_NAME_PARTS:
        raise SweepError(f"--vary {_q(option)}: the name has {name.count('.') + 1:,} "
                         f"dot-separated parts, more than {MAX_NAME_PARTS}")
    if not _NAME_RE.match(name):
        raise SweepError(
            f"--vary {_q(option)}: bad name {_q(name)} (a dotted path like planner.c0)")
    if name in RESERVED_NAMES:
        raise SweepError(f"--vary {_q(option)}: {name} cannot be varied: "
                         f"{RESERVED_NAMES[name]}")
    if not spec:
        raise SweepError(f"--vary {_q(option)}: empty SPEC")
    call = _CALL_RE.match(spec)
    if call is None:
        body = spec[1:-1] if spec.startswith("[") and spec.endswith("]") else spec
        if spec.startswith("[") != spec.endswith("]"):
            raise SweepError(f"--vary {_q(option)}: unbalanced brackets in {_q(spec)}")
        values = tuple(parse_scalar(a, option) for a in _split_args(body, option))
        return VarySpec(name, "list", values=values, text=option)
    func, body = call.group(1), call.group(2)
    args = _split_args(body, option) if body.strip() else []
    if func == "range":
        if len(args) not in (1, 2, 3):
            raise SweepError(f"--vary {_q(option)}: range takes 1 to 3 arguments, got {len(args)}")
        ints = _integers(args, option, "range")
        if len(ints) == 3 and ints[2] == 0:
            raise SweepError(f"--vary {_q(option)}: range step must not be 0")
        count = _range_length(range(*ints))
        if count > MAX_ENUMERATED_VALUES:
            raise SweepError(
                f"--vary {_q(option)}: range has {count:,} values, more than "
                f"{MAX_ENUMERATED_VALUES:,} (use uniform(a,b) or randint(a,b) to sample)"
            )
        rvalues = tuple(range(*ints))
        if not rvalues:
            raise SweepError(f"--vary {_q(option)}: range is empty")
        return VarySpec(name, "range", values=rvalues, text=option)
    if func == "linspace":
        if len(args) != 3:
            raise SweepError(f"--vary {_q(option)}: linspace takes 3 arguments, got {len(args)}")
        a, b = _numbers(args[:2], option, "linspace", 2)
        (n,) = _integers(args[2:], option, "linspace")
        if n < 1:
            raise SweepError(f"--vary {_q(option)}: linspace needs n >= 1, got {n}")
        if n > MAX_ENUMERATED_VALUES:
            raise SweepError(
                f"--vary {_q(option)}: linspace has {n:,} values, more than "
                f"{MAX_ENUMERATED_VALUES:,} (use uniform(a,b) to sample)"
            )
        lvalues = tuple(float(v) for v in np.linspace(a, b, n))
        return VarySpec(name, "linspace", values=lvalues, text=option)
    if func in ("uniform", "normal"):
        p = _numbers(args, option, func, 2)
        if func == "uniform" and not p[0] < p[1]:
            raise SweepError(f"--vary {_q(option)}: uniform needs a < b, got a={p[0]}, b={p[1]}")
        if func == "normal" and p[1] < 0:
            raise SweepError(f"--vary {_q(option)}: normal needs sigma >= 0, got {p[1]}")
        return VarySpec(name, func, params=(p[0], p[1]), text=option)
    if func == "randint":
        if len(args) != 2:
            raise SweepError(f"--vary {_q(option)}: randint takes 2 arguments, got {len(args)}")
        lo, hi = _integers(args, option, "randint")
        if lo > hi:
            raise SweepError(f"--vary {_q(option)}: randint needs a <= b, got a={lo}, b={hi}")
        if lo < -(2**63) or hi > 2**63 - 1:
            raise SweepError(f"--vary {_q(option)}: randint's bounds must be int64 "
                             f"(-2**63..2**63-1), got a={_q(lo, 30)}, b={_q(hi, 30)}")
        # kept as Python ints: a float would round bounds above 2**53
        return VarySpec(name, "randint", params=(lo, hi), text=option)
    if func == "choice":
        if not args:
            raise SweepError(f"--vary {_q(option)}: choice needs at least one value")
        return VarySpec(name, "choice", values=tuple(parse_scalar(a, option) for a in args),
                         text=option)
    raise SweepError(
        f"--vary {_q(option)}: unknown function {_q(func, 30)} "
        "(use a list, range, linspace, uniform, normal, choice or randint)"
    )


def parse_varies(options: Sequence[str]) -> tuple[VarySpec, ...]:
    """Parse every ``--vary`` option; a name given twice is an error."""
    specs = tuple(parse_vary(o) for o in options)
    seen: set[str] = set()
    for s in specs:
        if s.name in seen:
            raise SweepError(f"--vary {_q(s.name)} is given more than once")
        seen.add(s.name)
    return specs


def grid_size(specs: Sequence[VarySpec]) -> int:
    """Number of points of the factorial grid of the enumerated options (1 if none)."""
    return math.prod(len(s.values) for s in specs if s.enumerated)


def values_for_run(
    specs: Sequence[VarySpec], base_seed: int, run_index: int
) -> dict[str, Scalar]:
    """The value of every option for one run.

    Parameters
    ----------
    specs : sequence of VarySpec
    base_seed : int
        The sweep's ``--seed``, non-negative.
    run_index : int
        0-based run index.

    Returns
    -------
    dict
        ``{name: value}`` in the order of ``specs``. Enumerated options decode
        ``run_index mod grid_size(specs)`` in mixed radix, the last option fastest.
    """
    if base_seed < 0 or run_index < 0:
        raise SweepError(f"seed and run index must be >= 0, got {base_seed} and {run_index}")
    out: dict[str, Scalar] = {}
    rest = run_index % grid_size(specs)
    digits: dict[str, int] = {}
    for s in reversed([s for s in specs if s.enumerated]):
        rest, digits[s.name] = divmod(rest, len(s.values))
    for s in specs:
        out[s.name] = s.values[digits[s.name]] if s.enumerated else s.sample(base_seed, run_index)
    return out
