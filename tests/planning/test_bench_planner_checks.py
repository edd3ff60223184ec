"""``uascollab bench planner`` checks its baselines' values against the timed solve (an
audit: it timed value iteration and the numpy backend without comparing their answers)."""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest

from uascollab.bench import planner as bench


def _args(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    bench.add_arguments(parser)
    return parser.parse_args(list(argv))


def test_the_baselines_agree_and_a_wrong_one_is_reported(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    args = ("--sizes", "12x10x6", "--repeats", "1", "--dtypes", "float64")
    assert bench.main(_args(*args, "--json")) == 0
    (row,) = json.loads(capsys.readouterr().out)
    assert row["agrees"]["value_iteration"] is True
    real = bench.value_iteration

    def off_by_one(*a: object, **k: object) -> tuple[np.ndarray, int]:
        v, n = real(*a, **k)  # type: ignore[arg-type]
        return v + 1.0, n

    monkeypatch.setattr(bench, "value_iteration", off_by_one)
    assert bench.main(_args(*args)) == 1
    assert "VALUES DISAGREE with the timed solve: 12x10x6 float64: value_iteration" in \
        capsys.readouterr().out
