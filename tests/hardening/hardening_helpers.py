"""Shared pieces of the hardening and fuzzing tests: a tiny scenario, an in-process CLI
runner, and a snapshot of a folder tree to prove that no file was touched."""

from __future__ import annotations

import copy
import hashlib
import io
import json
import math
import os
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path
from typing import Any

import yaml
from hypothesis import HealthCheck, settings

from uascollab.cli import main

#: Hypothesis profiles of the fuzz tests, chosen with ``UASCOLLAB_FUZZ_PROFILE``:
#: ``fuzz-ci`` (default, a few hundred examples in total, about a minute) and
#: ``fuzz-long`` (thousands of examples per test, for a nightly job or by hand). The CI
#: profile is derandomized (the same examples on every run, so a CI result is
#: reproducible); the long profile draws new examples each time.
settings.register_profile(
    "fuzz-ci", max_examples=100, deadline=None, print_blob=True, derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow,
                           HealthCheck.data_too_large],
)
settings.register_profile(
    "fuzz-long", parent=settings.get_profile("fuzz-ci"), max_examples=5000, derandomize=False,
)


def fuzz_settings(ci_examples: int) -> settings:
    """Settings of one fuzz test: ``ci_examples`` examples in the CI profile, the long
    profile's count (at least 10 times as many) with ``UASCOLLAB_FUZZ_PROFILE=fuzz-long``."""
    name = os.environ.get("UASCOLLAB_FUZZ_PROFILE", "fuzz-ci")
    base = settings.get_profile(name)
    n = ci_examples if name == "fuzz-ci" else max(base.max_examples, 10 * ci_examples)
    return settings(base, max_examples=n)


def tiny_doc() -> dict[str, Any]:
    """A 6x6 scenario with one human that runs in a few tens of milliseconds."""
    return {
        "name": "tiny",
        "seed": 1,
        "grid": {"n_x": 6, "n_y": 6, "cell_size": 1.0},
        "obstacles": {"cells": [[3, 3]], "discs": [{"centre": [5, 2], "radius": 0.6}]},
        "workstations": [
            {"id": "a", "cell": [1, 1]},
            {"id": "b", "cell": [6, 6]},
            {"id": "c", "cell": [1, 6]},
            {"id": "d", "cell": [6, 1]},
        ],
        "petri": {
            "transitions": ["hcd", "hdc", "uab"],
            "human_arcs": [["c", "hcd"], ["hcd", "d"], ["d", "hdc"], ["hdc", "c"]],
            "uas_arcs": [["a", "uab"], ["uab", "b"]],
            "marking": {"human": {"c": 1}, "uas": {"a": 1}},
        },
        "humans": [{"name": "h1", "start": "c", "destination": "d",
                    "motion": {"distraction": 0.2}}],
        "uas": {"start": "a", "goal": "b", "z0": 1.0, "control_rate_hz": 50.0,
                "vehicle": {"mass": 0.03, "inertia": [1.43e-5, 1.43e-5, 2.89e-5]}},
        "clock": {"dt": 1.0, "max_steps": 16},
        "perception": {"d": 1, "N_p": 3, "n_p": 5},
        "planner": {"n_tau": 4, "c0": 50.0, "c_g": -100.0, "c_obs": 1000.0, "gamma": 0.9},
    }


def copy_doc(doc: Any) -> Any:
    """A deep copy of a document."""
    return copy.deepcopy(doc)


def write_yaml(path: Path, doc: Any) -> Path:
    """Write ``doc`` as YAML."""
    path.write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")
    return path


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v if x is not None) + "]"
    if isinstance(v, dict):
        items = [f"{json.dumps(str(k))} = {_toml_value(x)}" for k, x in v.items()
                 if x is not None]
        return "{" + ", ".join(items) + "}"
    raise TypeError(type(v))


def write_toml(path: Path, doc: dict[str, Any]) -> Path:
    """Write ``doc`` as TOML (one ``key = value`` line per top-level key; ``None``
    values, which TOML cannot hold, are left out)."""
    lines = [f"{json.dumps(str(k))} = {_toml_value(v)}" for k, v in doc.items() if v is not None]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def cli(argv: list[str]) -> tuple[int, str, str]:
    """Run the CLI in-process; returns ``(exit code, stdout, stderr)``.

    Any exception escaping :func:`uascollab.cli.main` propagates (and fails the test).
    """
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def snapshot(root: Path, exclude: Path | None = None) -> dict[str, str]:
    """``relative path -> sha256`` (or ``<dir>``) of every entry under ``root``,
    skipping ``exclude`` and everything below it."""
    out: dict[str, str] = {}
    ex = exclude.resolve() if exclude is not None else None
    for dirpath, dirnames, filenames in os.walk(root):
        d = Path(dirpath)
        if ex is not None and d.resolve().is_relative_to(ex):
            dirnames[:] = []
            continue
        for name in dirnames:
            p = d / name
            if ex is None or not p.resolve().is_relative_to(ex):
                out[str(p.relative_to(root))] = "<dir>"
        for name in filenames:
            p = d / name
            out[str(p.relative_to(root))] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out
