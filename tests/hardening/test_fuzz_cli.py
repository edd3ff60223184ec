"""Fuzzing the command line in-process: mutated scenario files (YAML and TOML), random
text, recording files, ``--vary`` specs and argument lists.

Every example asserts the CLI contract: the exit code is 0, 1 or 2 (never 3, an
internal error), no exception escapes :func:`uascollab.cli.main`, and no file outside
the example's output folder is created, changed or removed. The mutated-scenario test
also asserts the one-validation-path property: whatever ``validate`` accepts, ``run``
runs without an error.

Example counts: the ``fuzz-ci`` profile (default) runs each test's count below; set
``UASCOLLAB_FUZZ_PROFILE=fuzz-long`` for ten times as many or more (see
``hardening_helpers``). To keep examples fast, the memory limit is lowered to
:data:`FUZZ_MEMORY_MB` (a heavier run is refused by validation, which is part of the
contract), and a sweep's process pool is replaced by the same per-run function called in
this process (``run_one``, exactly what a pool worker calls; the pool itself is tested in
``tests/sweep``).
"""

from __future__ import annotations

import itertools
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pyarrow.parquet as pq
import pytest
from hardening_helpers import (
    cli,
    copy_doc,
    fuzz_settings,
    snapshot,
    tiny_doc,
    write_toml,
    write_yaml,
)
from hypothesis import event, given
from hypothesis import strategies as st

import uascollab.errors
from uascollab.sweep import runner
from uascollab.sweep.worker import run_one

#: Memory limit during fuzzing, MiB (keeps every accepted run short).
FUZZ_MEMORY_MB = "24"

ALLOWED_CODES = {0, 1, 2}

_counter = itertools.count()

#: Names of the project's error classes: a run recorded with one of these is a clean
#: refusal; any other exception type in a sweep row is an internal error.
PROJECT_ERRORS = {
    name for name, obj in vars(uascollab.errors).items()
    if isinstance(obj, type) and issubclass(obj, uascollab.errors.UascollabError)
}


@pytest.fixture
def sandbox(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    """The current folder of every example (HOME too), with a small memory limit."""
    box = tmp_path / "box"
    box.mkdir()
    monkeypatch.chdir(box)
    monkeypatch.setenv("HOME", str(box))
    monkeypatch.setenv("MPLCONFIGDIR", str(tmp_path / "mpl"))
    monkeypatch.setenv("UASCOLLAB_MAX_MEMORY_MB", FUZZ_MEMORY_MB)

    def serial(specs: Any, run_fn: Any, on_done: Any, *, workers: int,
               max_retries: int = 2) -> int:
        for spec in specs:
            on_done(spec, run_one(run_fn, spec), 1)
        return 0

    monkeypatch.setattr(runner, "run_local", serial)
    yield box


@contextmanager
def example(box: Path) -> Iterator[Path]:
    """A fresh folder for one example's inputs and outputs, removed afterwards (so that
    the snapshots stay small and a file name is never reused)."""
    d = box / f"ex-{next(_counter)}"
    d.mkdir()
    try:
        yield d
    finally:
        shutil.rmtree(d, ignore_errors=True)


def _fresh(box: Path, stem: str) -> Path:
    return box / f"{stem}-{next(_counter)}"


def _checked(
    box: Path, argv: list[str], out: Path | None, *, remove: bool = True
) -> tuple[int, str, str]:
    """Run the CLI; assert the contract; remove ``out`` afterwards (if ``remove``)."""
    before = snapshot(box, exclude=out)
    code, stdout, stderr = cli(argv)
    event(f"{argv[0] if argv else '<none>'}: exit {code}")
    assert code in ALLOWED_CODES, (argv, code, stderr)
    assert "Traceback" not in stdout + stderr, (argv, stderr)
    assert snapshot(box, exclude=out) == before, ("files outside --out touched", argv)
    if remove and out is not None and out.exists():
        shutil.rmtree(out)
    return code, stdout, stderr


# ----------------------------------------------------------------- value strategies

SPECIAL = [0, 1, -1, 2, 0.0, 0.5, -0.5, 1e-300, 1e300, 2**31, 2**63, 2**64, "", " ", "[/]",
           "[bold]x", "a", "1", "1e400", "nan", None, True, False, [], {}, [1], [1, 2],
           [1, 2, 3], {"a": 1}, ".inf"]
VALUES = st.one_of(
    st.integers(-3, 40),
    st.floats(-50, 50, allow_nan=False),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(2**70), 2**70),
    st.sampled_from(SPECIAL),
    st.text(max_size=6),
).map(copy_doc)  # a fresh copy: a later edit must never change SPECIAL's lists


def _paths(node: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    out = [prefix] if prefix else []
    if isinstance(node, dict):
        for k, v in node.items():
            out.extend(_paths(v, (*prefix, k)))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out.extend(_paths(v, (*prefix, i)))
    return out


def _parent(doc: Any, path: tuple[Any, ...]) -> Any:
    node = doc
    for part in path[:-1]:
        node = node[part]
    return node


@st.composite
def mutated_docs(draw: st.DrawFn) -> dict[str, Any]:
    """The tiny scenario with one or two random edits (set to a random value, change a
    number by a factor, delete, add a key, duplicate a list item)."""
    doc = copy_doc(tiny_doc())
    for _ in range(draw(st.integers(1, 2))):
        paths = _paths(doc)
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent, key = _parent(doc, path), path[-1]
        op = draw(st.sampled_from(["set", "set", "near", "near", "near", "delete", "add",
                                   "dup"]))
        old = parent[key]
        if op == "near" and isinstance(old, int | float) and not isinstance(old, bool):
            # a plausible change of a number: scaled or shifted, often still valid
            factor = draw(st.sampled_from([0.5, 0.5, 2, 2, 3, 10, 0, -1, 1e-3, 1e3]))
            new = old * factor + draw(st.sampled_from([0, 0, 1, -1, 2]))
            parent[key] = type(old)(new) if isinstance(old, int) else float(new)
        elif op in ("set", "near"):
            parent[key] = draw(VALUES)
        elif op == "delete":
            del parent[key]
        elif op == "add" and isinstance(parent, dict):
            parent[draw(st.sampled_from(["extra", "planner", "seed", "x y", "[/]"]))] = \
                draw(VALUES)
        elif op == "dup" and isinstance(parent, list):
            parent.append(copy_doc(parent[key]))
    return doc


# ------------------------------------------------------------------------ the tests

@fuzz_settings(ci_examples=300)
@given(doc=mutated_docs(), toml=st.booleans(),
       planner=st.sampled_from(["mdp", "astar", "tdastar", "stochastic-mdp"]))
def test_mutated_scenarios_validate_accepts_run_runs(
    sandbox: Path, doc: dict[str, Any], toml: bool, planner: str
) -> None:
    """One validation path: a scenario ``validate`` accepts is run without an error."""
    with example(sandbox) as ex:
        path = _fresh(ex, "scenario").with_suffix(".toml" if toml else ".yaml")
        try:
            (write_toml if toml else write_yaml)(path, doc)
        except (TypeError, ValueError, OverflowError):
            return  # a value this writer cannot express in TOML
        code, _, err = _checked(sandbox, ["validate", str(path)], None)
        if code == 0:
            out = _fresh(ex, "out")
            code, _, err = _checked(sandbox, ["run", str(path), "--no-plots", "--quiet",
                                              "--planner", planner, "--out", str(out)], out)
            assert code == 0, ("validate accepted it but run failed", err)
        else:
            assert code == 2 and path.name in err


@fuzz_settings(ci_examples=300)
@given(text=st.one_of(
    st.text(max_size=300),
    st.binary(max_size=300).map(lambda b: b.decode("latin-1")),
    st.lists(st.sampled_from(["grid:", "  n_x: 3", "- a", "{", "}", "[", "]", ":", "&a x",
                              "*a", "!!python/object:os.system", "? x", "%YAML 1.1", "---",
                              "'", '"', "\t", "planner: {n_tau: 1e9}", "seed: -1", "=",
                              "[grid]", "n_x = 5", "a = {b = ["]),
             max_size=20).map("\n".join),
), suffix=st.sampled_from([".yaml", ".toml", ".yml", ".txt"]))
def test_random_text_as_a_scenario(sandbox: Path, text: str, suffix: str) -> None:
    with example(sandbox) as ex:
        path = _fresh(ex, "junk").with_suffix(suffix)
        path.write_text(text, encoding="utf-8", errors="surrogatepass")
        code, _, err = _checked(sandbox, ["validate", str(path)], None)
        assert code == 2 and err.startswith(f"{path}")


TOKENS = st.one_of(
    st.integers(-5, 50).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.sampled_from(["0", "10", "1.5", "nan", "inf", "-inf", "1e308", "1e400", "x", "", "#",
                     "0x10", "1_000", "9" * 30, "-0", "+3"]),
)


@st.composite
def recordings(draw: st.DrawFn) -> str:
    """Well-formed ``frame id x y`` files (half of them), or ones with random damage."""
    damaged = draw(st.booleans())
    lines = []
    corners = [(0.0, 0.0), (12.0, 0.0), (0.0, 12.0), (12.0, 12.0)]
    n_ped = draw(st.integers(0 if damaged else 6, 12))
    for pid in range(1, n_ped + 1):  # walks between corners (goal regions), with noise
        i, j = draw(st.sampled_from([(a, b) for a in range(4) for b in range(4) if a != b]))
        n = draw(st.integers(1 if damaged else 4, 10))
        noise = draw(st.floats(0, 0.5))
        for f in range(n):
            u = f / max(n - 1, 1)
            x = corners[i][0] + u * (corners[j][0] - corners[i][0]) + noise * ((-1) ** f)
            y = corners[i][1] + u * (corners[j][1] - corners[i][1]) - noise * ((-1) ** pid)
            lines.append(f"{10 * f} {pid} {x:.3f} {y:.3f}")
    if damaged:
        for _ in range(draw(st.integers(1, 4))):
            kind = draw(st.sampled_from(["tokens", "blank", "comment", "dup"]))
            at = draw(st.integers(0, len(lines)))
            if kind == "tokens":
                new = " ".join(draw(st.lists(TOKENS, max_size=6)))
            elif kind == "dup" and lines:
                new = lines[min(at, len(lines) - 1)]
            else:
                new = "" if kind == "blank" else "# comment"
            lines.insert(at, new)
    return "\n".join(lines) + "\n"


@fuzz_settings(ci_examples=80)
@given(text=recordings(), k_min=st.sampled_from([3, 3, 3, -1, 0, 5]),
       cell=st.sampled_from(["0.5", "1", "2", "0", "1e-9"]),
       offset=st.lists(st.one_of(st.floats(-3, 3), st.floats(allow_nan=True,
                                                             allow_infinity=True)),
                       min_size=2, max_size=2),
       evaluate=st.integers(0, 3).map(lambda i: i == 0))
def test_recording_files(
    sandbox: Path, text: str, k_min: int, cell: str, offset: list[float], evaluate: bool
) -> None:
    with example(sandbox) as ex:
        rec = _fresh(ex, "rec").with_suffix(".txt")
        rec.write_text(text)
        if evaluate:  # intent-eval writes figures (slow): on a quarter of the examples
            out = _fresh(ex, "eval")
            _checked(sandbox, ["intent-eval", str(rec), "--out", str(out), "--k-min",
                               str(k_min), "--k-max", "4", "--cell-size", cell, "--models",
                               "nearest"], out)
        # the same file replayed by a scenario's human
        doc = copy_doc(tiny_doc())
        doc["humans"][0]["motion"] = {"model": "recorded", "file": str(rec),
                                      "pedestrian": 1, "offset": offset}
        doc["humans"][0].pop("destination")
        path = write_yaml(_fresh(ex, "replay").with_suffix(".yaml"), doc)
        code, _, err = _checked(sandbox, ["validate", str(path)], None)
        if code == 0:
            out = _fresh(ex, "out")
            code, _, err = _checked(sandbox, ["run", str(path), "--no-plots", "--quiet",
                                              "--out", str(out)], out)
            assert code == 0, ("validate accepted it but run failed", err)


NAMES = st.sampled_from([
    "planner.c0", "planner.gamma", "planner.n_tau", "planner.d", "planner.slip", "uas.z0",
    "grid.cell_size", "humans.0.motion.distraction", "humans.*.departure_step",
    "humans.0.destination", "humans.5.start", "planner.intention_model", "seed", "bogus.path",
    "planner", "uas.vehicle.inertia.0", "", "a..b", "planner.c0.x",
])
NUMBERS = st.one_of(st.integers(-3, 30).map(str), st.sampled_from(
    ["0", "1", "-1", "0.5", "1e9", "1e300", "inf", "nan", "x", "'a,b'", "true", "null",
     "100000000000"]))


@st.composite
def vary_specs(draw: st.DrawFn) -> str:
    name = draw(NAMES)
    kind = draw(st.sampled_from(["list", "brackets", "range", "linspace", "uniform", "normal",
                                 "choice", "randint", "unknown", "raw"]))
    args = draw(st.lists(NUMBERS, min_size=0, max_size=4))
    body = ",".join(args)
    spec = {
        "list": body, "brackets": f"[{body}]", "raw": draw(st.text(max_size=12)),
        "unknown": f"poisson({body})",
    }.get(kind, f"{kind}({body})")
    return f"{name}={spec}"


@fuzz_settings(ci_examples=150)
@given(specs=st.lists(vary_specs(), min_size=1, max_size=2), runs=st.integers(1, 2),
       planner=st.sampled_from(["mdp", "astar"]))
def test_vary_specs(sandbox: Path, specs: list[str], runs: int, planner: str) -> None:
    with example(sandbox) as ex:
        scenario = write_yaml(_fresh(ex, "base").with_suffix(".yaml"), tiny_doc())
        out = _fresh(ex, "sweep")
        argv = ["sweep", str(scenario), "--runs", str(runs), "--planner", planner, "--out",
                str(out), "--no-progress", "--workers", "1"]
        for s in specs:
            argv += ["--vary", s]
        code, _, _ = _checked(sandbox, argv, out, remove=False)
        if code == 0:
            table = pq.read_table(out / "results").to_pylist()
            assert len(table) == runs
            for row in table:
                error = row.get("error")
                if error:  # a run that failed must have failed cleanly
                    assert error.split(":", 1)[0] in PROJECT_ERRORS, (argv, error)
        if out.exists():
            shutil.rmtree(out)


def _argv_tokens(out: str) -> st.SearchStrategy[list[str]]:
    option = st.sampled_from([
        ["--out", out], ["--force"], ["--no-plots"], ["--quiet"], ["-q"], ["-v"], ["-vv"],
        ["--planner", "mdp"], ["--planner", "astar"], ["--planner", "nope"],
        ["--seed", "3"], ["--seed", "-1"], ["--seed", "x"], ["--seeds", "1"], ["--seeds", "0"],
        ["--first-seed", "2"], ["--planners", "astar,mdp"], ["--planners", ",,"],
        ["--runs", "1"], ["--runs", "0"], ["--vary", "planner.c0=[5]"], ["--track"],
        ["--help"], ["--version"], ["--k-min", "3"], ["--cell-size", "-1"], ["--dt", "nan"],
        ["--batch-size", "0"], ["--max-retries", "-2"], ["--models", "paper,paper"],
        ["--"], ["-x"], ["list"], ["export"], ["paper"], ["check"], ["perception"],
    ])
    return st.lists(option, max_size=5).map(lambda xs: [t for x in xs for t in x])


@fuzz_settings(ci_examples=120)
@given(data=st.data())
def test_argument_lists(sandbox: Path, data: st.DataObject) -> None:
    """Random argument lists: commands, their options and stray words, in any order."""
    with example(sandbox) as ex:
        scenario = write_yaml(ex / "base.yaml", tiny_doc())
        rec = ex / "rec.txt"
        if not rec.exists():
            rec.write_text("".join(f"{10 * f} {p} {p + f * 0.3:.2f} {p * 2 - f * 0.2:.2f}\n"
                                   for p in range(1, 7) for f in range(8)))
        out = _fresh(ex, "out")
        command = data.draw(st.sampled_from([
            ["run", str(scenario)], ["validate", str(scenario)], ["validate"], ["scenario"],
            ["scenario", "list"], ["scenario", "export"], ["compare", str(scenario)],
            ["intent-eval", str(rec)], ["sweep", str(scenario)], ["sweep-report", str(out)],
            ["bench"], ["bench", "perception", "--humans", "0"], ["run", "nonexistent.yaml"],
            [], ["--version"], ["-v"],
        ]))
        extra = data.draw(_argv_tokens(str(out)))
        argv = command + extra
        if argv[:1] == ["compare"] and "--seeds" not in argv:
            argv += ["--seeds", "1"]
        if argv[:1] == ["run"]:
            argv += ["--no-plots"]  # figures are the report's tests' business
        if argv[:1] == ["sweep"]:
            argv += ["--no-progress", "--workers", "1"]
        if argv[:1] == ["bench"] and len(argv) > 1 and "--help" not in argv \
                and argv[1:4] != ["perception", "--humans", "0"]:
            return  # benchmarks are slow; their option parsing is covered above
        if argv[:1] in (["run"], ["compare"], ["intent-eval"], ["sweep"]) and "--out" not in argv:
            argv += ["--out", str(out)]
        _checked(sandbox, argv, out)
