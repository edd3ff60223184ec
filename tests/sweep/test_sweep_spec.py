"""SPEC parsing and per-run values of ``--vary`` options."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uascollab.errors import SweepError, UascollabError
from uascollab.sweep.spec import grid_size, parse_scalar, parse_varies, parse_vary, values_for_run


def test_list_forms_agree_and_parse_literals() -> None:
    a = parse_vary("humans.0.destination=[11, 12, 13]")
    b = parse_vary("humans.0.destination=11,12,13")
    assert a.values == b.values == (11, 12, 13)
    assert a.kind == "list" and a.enumerated
    c = parse_vary("x=[1.5, true, null, 'a,b', text]")
    assert c.values == (1.5, True, None, "a,b", "text")


def test_range_and_linspace_match_python_and_numpy() -> None:
    assert parse_vary("humans.*.departure_step=range(0,10,3)").values == tuple(range(0, 10, 3))
    assert parse_vary("k=range(4)").values == (0, 1, 2, 3)
    lin = parse_vary("planner.c0=linspace(0.5, 2, 7)").values
    np.testing.assert_allclose(lin, np.linspace(0.5, 2, 7))
    assert all(isinstance(v, float) for v in lin)


@pytest.mark.parametrize(
    ("option", "fragment"),
    [
        ("planner.c0", "expected NAME=SPEC"),
        ("=1,2", "bad name"),
        ("a..b=1", "bad name"),
        ("x=", "empty SPEC"),
        ("x=uniform(1)", "uniform takes 2 arguments"),
        ("x=uniform(2,1)", "a < b"),
        ("x=uniform(a,1)", "finite numbers"),
        ("x=normal(0,-1)", "sigma >= 0"),
        ("x=randint(3,1)", "a <= b"),
        ("x=randint(0.5,2)", "integers"),
        ("x=randint(0,9223372036854775808)", "int64"),  # numpy raised: exit 3
        ("x=randint(-9223372036854775809,0)", "int64"),
        ("x=range(0,1.5)", "linspace"),
        ("x=range(0,5,0)", "step must not be 0"),
        ("x=range(5,0)", "empty"),
        # past sys.maxsize values len(range) raised OverflowError: exit 3, not 2
        ("x=range(0,99999999999999999999999)", "more than 100,000"),
        ("x=range(-9223372036854775808,9223372036854775807)", "more than 100,000"),
        ("x=range(10**30,0,-1)", "needs integers"),
        ("x=linspace(0,1,0)", "n >= 1"),
        ("x=gamma(1,2)", "unknown function 'gamma'"),
        ("x=[1,2", "unbalanced"),
        ("x=1,,2", "empty value"),
        ("x='abc", "unterminated quote"),
        ("x=choice()", "at least one value"),
    ],
)
def test_bad_specs_name_the_option(option: str, fragment: str) -> None:
    with pytest.raises(SweepError) as info:
        parse_vary(option)
    assert fragment in str(info.value)
    assert repr(option) in str(info.value) or option.split("=")[0] in str(info.value)
    assert isinstance(info.value, UascollabError)


def test_duplicate_names_refused() -> None:
    with pytest.raises(SweepError, match="more than once"):
        parse_varies(["a=1,2", "a=uniform(0,1)"])


def test_factorial_grid_covers_every_combination_once() -> None:
    specs = parse_varies(["a=[1,2,3]", "u=uniform(0,1)", "b=range(2)"])
    assert grid_size(specs) == 6
    seen = [(v["a"], v["b"]) for v in (values_for_run(specs, 5, i) for i in range(6))]
    assert sorted(seen) == sorted(itertools.product([1, 2, 3], [0, 1]))
    # the last enumerated option changes fastest; the grid repeats with period 6
    assert seen[:2] == [(1, 0), (1, 1)]
    assert values_for_run(specs, 5, 7)["a"] == values_for_run(specs, 5, 1)["a"]


def test_sampled_values_depend_only_on_seed_index_and_name() -> None:
    one = parse_varies(["humans.*.motion.distraction=uniform(0,0.5)"])
    two = parse_varies(["z=normal(0,1)", "humans.*.motion.distraction=uniform(0,0.5)", "q=1,2"])
    for i in range(20):
        v1 = values_for_run(one, 3, i)["humans.*.motion.distraction"]
        v2 = values_for_run(two, 3, i)["humans.*.motion.distraction"]
        assert v1 == v2
        assert 0.0 <= v1 < 0.5
    a = [values_for_run(one, 3, i) for i in range(10)]
    b = [values_for_run(one, 4, i) for i in range(10)]
    assert a != b


def test_distributions_have_their_laws() -> None:
    n = 2000
    specs = parse_varies(["u=uniform(2,4)", "g=normal(1,0.5)", "r=randint(1,3)", "c=choice(x,y)"])
    rows = [values_for_run(specs, 11, i) for i in range(n)]
    u = np.array([r["u"] for r in rows])
    g = np.array([r["g"] for r in rows])
    r = np.array([r["r"] for r in rows])
    assert u.min() >= 2 and u.max() < 4
    assert abs(u.mean() - 3.0) < 4 * (2 / np.sqrt(12)) / np.sqrt(n)
    assert abs(g.mean() - 1.0) < 4 * 0.5 / np.sqrt(n)
    assert abs(g.std() - 0.5) < 0.05
    assert set(r.tolist()) == {1, 2, 3}  # both ends included
    assert {row["c"] for row in rows} == {"x", "y"}


@settings(max_examples=60, deadline=None)
@given(st.lists(st.integers(-10**6, 10**6) | st.floats(-1e6, 1e6, allow_nan=False), min_size=1,
                max_size=8))
def test_number_lists_round_trip(values: list[float]) -> None:
    text = "v=[" + ",".join(repr(v) for v in values) + "]"
    parsed = parse_vary(text).values
    assert list(parsed) == values
    assert [type(p) for p in parsed] == [type(v) for v in values]


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31), st.integers(0, 10**6))
def test_values_are_reproducible(seed: int, index: int) -> None:
    specs = parse_varies(["a=uniform(-1,1)", "b=randint(0,9)", "c=[1,2,3]"])
    assert values_for_run(specs, seed, index) == values_for_run(specs, seed, index)
    assert values_for_run(specs, seed, index)["c"] == [1, 2, 3][index % 3]


def test_canonical_form_identifies_equal_options() -> None:
    assert parse_vary("a=[1, 2]").canonical() == parse_vary("a=1,2").canonical()
    assert parse_vary("a=uniform(0,1)").canonical() != parse_vary("a=uniform(0,2)").canonical()


def test_parse_scalar() -> None:
    assert parse_scalar(" 3 ") == 3
    assert parse_scalar("-2.5e1") == -25.0
    assert parse_scalar('"7"') == "7"
    assert parse_scalar("False") is False


def test_randint_keeps_bounds_past_2_53_exact() -> None:
    """Bounds were stored as floats: randint(2**53+1, 2**53+1) drew 2**53, outside it."""
    big = 2**53 + 1
    spec = parse_vary(f"x=randint({big},{big})")
    assert spec.canonical() == f"x=randint({big},{big})"
    assert {spec.sample(0, i) for i in range(3)} == {big}
    edge = parse_vary(f"x=randint({-(2**63)},{2**63 - 1})")
    assert all(isinstance(edge.sample(1, i), int) for i in range(5))
