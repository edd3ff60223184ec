"""One validation path: every non-finite number is refused by ``validate`` (and so by
``run``, which loads through the same function) with the file, the line and the field."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from hardening_helpers import cli, tiny_doc, write_toml, write_yaml

#: (path into the document, the field as the message names it)
FLOAT_FIELDS: list[tuple[tuple[Any, ...], str]] = [
    (("clock", "dt"), "clock.dt"),
    (("planner", "c0"), "planner.c0"),
    (("planner", "c_obs"), "planner.c_obs"),
    (("planner", "c_g"), "planner.c_g"),
    (("planner", "gamma"), "planner.gamma"),
    (("grid", "cell_size"), "grid.cell_size"),
    (("uas", "z0"), "uas.z0"),
    (("uas", "control_rate_hz"), "uas.control_rate_hz"),
    # The old {mass, inertia} vehicle block is read as the built-in model's params
    # (uascollab.vehicle.config); the message names the field as the file spells it
    # (not uas.vehicle.params.mass), on the line the user wrote. A union's tag
    # (motion.paper.distraction) is left out the same way.
    (("uas", "vehicle", "mass"), "uas.vehicle.mass"),
    (("uas", "vehicle", "inertia", 1), "uas.vehicle.inertia[1]"),
    (("obstacles", "discs", 0, "centre", 0), "obstacles.discs[0].centre[0]"),
    (("obstacles", "discs", 0, "radius"), "obstacles.discs[0].radius"),
    (("humans", 0, "motion", "distraction"), "humans[0].motion.distraction"),
]


def _set(doc: dict[str, Any], path: tuple[Any, ...], value: Any) -> None:
    node: Any = doc
    for part in path[:-1]:
        node = node[part]
    node[path[-1]] = value


@pytest.mark.parametrize(("path", "field"), FLOAT_FIELDS, ids=[f for _, f in FLOAT_FIELDS])
@pytest.mark.parametrize("value", [float("inf"), float("nan"), float("-inf")])
def test_non_finite_refused_with_file_line_field(
    tmp_path: Path, path: tuple[Any, ...], field: str, value: float
) -> None:
    doc = tiny_doc()
    _set(doc, path, value)
    p = write_yaml(tmp_path / "s.yaml", doc)
    line = next(i for i, text in enumerate(p.read_text().splitlines(), 1)
                if (".inf" in text or ".nan" in text or ".NaN" in text))
    for argv in (["validate", str(p)], ["run", str(p), "--no-plots", "--quiet", "--out",
                                        str(tmp_path / "out")]):
        code, _, err = cli(argv)
        assert code == 2, err
        assert f"{p}:{line}: {field}: Input should be a finite number" in err, err
    assert not (tmp_path / "out").exists()


def test_toml_inf_refused_with_field(tmp_path: Path) -> None:
    doc = tiny_doc()
    doc["clock"]["dt"] = float("inf")
    p = write_toml(tmp_path / "s.toml", doc)
    code, _, err = cli(["validate", str(p)])
    assert code == 2 and f"{p}: clock.dt: Input should be a finite number" in err


def test_huge_integers_refused_at_their_field(tmp_path: Path) -> None:
    doc = tiny_doc()
    doc["obstacles"]["cells"] = [[10**30, 1]]
    doc["humans"][0]["dwell_steps"] = 2**63
    p = write_yaml(tmp_path / "s.yaml", doc)
    code, _, err = cli(["validate", str(p)])
    assert code == 2
    assert "obstacles.cells[0][0]: Input should be less than or equal to 1000000000" in err
    assert "humans[0].dwell_steps: Input should be less than or equal to 2147483647" in err


def test_long_values_are_cut_in_messages(tmp_path: Path) -> None:
    doc = tiny_doc()
    doc["clock"]["dt"] = "x" * 5000
    p = write_yaml(tmp_path / "s.yaml", doc)
    code, _, err = cli(["validate", str(p)])
    assert code == 2 and "xxx…" in err and len(err) < 400


@pytest.mark.parametrize(("path", "field"), [(("grid", "cell_size"), "grid.cell_size"),
                                             (("uas", "z0"), "uas.z0")])
def test_absurd_lengths_refused_before_the_run(tmp_path: Path, path: tuple[Any, ...],
                                               field: str) -> None:
    # Found by the --vary fuzzer: grid.cell_size=1e300 passed validation and overflowed
    # inside the run (OverflowError in the monitor's squared distances).
    doc = tiny_doc()
    _set(doc, path, 1e300)
    p = write_yaml(tmp_path / "s.yaml", doc)
    code, _, err = cli(["validate", str(p)])
    assert code == 2
    assert field in err and "1000" in err


def test_file_loc_drops_only_parts_the_file_does_not_spell() -> None:
    import yaml

    from uascollab.scenario.loader import file_loc

    root = yaml.compose("motion:\n  model: speed\n  distraction: 0.2\n")
    assert file_loc(root, ("motion", "paper", "distraction")) == ("motion", "distraction")
    # a missing key is kept even when some field's value spells it
    assert file_loc(root, ("motion", "speed")) == ("motion", "speed")
    assert file_loc(None, ("a", 1, "b")) == ("a", 1, "b")
