"""The compiled quadrature of ``stop_mass`` against the vectorised numpy form it replaced.

The reference below is the implementation ``voronoi.stop_mass`` had before the numba
kernel (kept here, not in the package: each rule is coded once there): every point of
every ray and direction at once, as a ``(1 + n_g, n, K, S)`` array.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from uascollab.errors import PerceptionError
from uascollab.perception.motion import MIN_STEP
from uascollab.perception.voronoi import _hermite_nodes, stop_mass
from uascollab.workplace import Grid


def _exit_prior(inside: NDArray[np.bool_], exit_weight: float) -> NDArray[np.float64]:
    count = np.sum(inside, axis=2)
    along = inside / np.maximum(count, 1)[..., None]
    last = inside.shape[2] - 1 - np.argmax(inside[..., ::-1], axis=2)
    at_exit = np.zeros(inside.shape)
    np.put_along_axis(at_exit, last[..., None], (count > 0)[..., None].astype(np.float64),
                      axis=2)  # fmt: skip
    return np.asarray((1.0 - exit_weight) * along + exit_weight * at_exit)


def reference_stop_mass(
    grid: Grid,
    position: NDArray[np.float64],
    heading: NDArray[np.float64],
    walked: NDArray[np.float64],
    centres: NDArray[np.float64],
    *,
    sigma: float = 0.15,
    remaining: tuple[str, ...] = ("uniform",),
    n_dir: int = 7,
    n_dist: int = 64,
    exit_weight: float = 0.5,
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    z, wz = _hermite_nodes(int(n_dir))
    diag = float(np.hypot(*grid.shape))
    rho = (np.arange(int(n_dist)) + 0.5) / int(n_dist) * diag
    moving = np.linalg.norm(heading, axis=1) > MIN_STEP
    theta = np.arctan2(heading[:, 1], heading[:, 0])
    ang = theta[:, None] + float(sigma) * z[None, :]
    px = position[:, 0, None, None] + rho * np.cos(ang)[:, :, None]
    py = position[:, 1, None, None] + rho * np.sin(ang)[:, :, None]
    ix, iy = np.rint(px).astype(np.int64), np.rint(py).astype(np.int64)
    inside = (ix >= 0) & (ix < grid.n_x) & (iy >= 0) & (iy < grid.n_y)
    if np.any(grid.obstacles):
        cx = np.clip(ix, 0, grid.n_x - 1)
        cy = np.clip(iy, 0, grid.n_y - 1)
        blocked = grid.obstacles[cx, cy] | ~inside
        inside &= np.cumsum(blocked, axis=2) == 0
    c = np.moveaxis(centres.astype(np.float64), 1, 0)[..., None, None]
    d2 = (px - c[:, :, 0]) ** 2 + (py - c[:, :, 1]) ** 2
    nearest = d2 <= np.min(d2, axis=0) * (1.0 + 1e-12) + 1e-12
    share = nearest / np.sum(nearest, axis=0)
    masses = []
    for prior in remaining:
        if prior == "uniform":
            weight = wz[None, :, None] * inside
        elif prior == "scale-free":
            a = walked[:, None] + 1.0
            weight = wz[None, :, None] * (a / (a + rho[None, :]) ** 2)[:, None, :] * inside
        else:
            weight = wz[None, :, None] * _exit_prior(inside, float(exit_weight))
        masses.append(np.einsum("tks,gtks->tg", weight, share[1:]))
    mass = np.stack(masses)
    informative = moving & (mass.sum(axis=2) > 0).all(axis=0)
    return mass, informative


PRIORS = ("uniform", "scale-free", "exit")


@st.composite
def problems(draw: st.DrawFn) -> dict[str, object]:
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    n_x, n_y = draw(st.integers(2, 40)), draw(st.integers(2, 40))
    walls = draw(st.sampled_from([0.0, 0.05, 0.3]))
    grid = Grid(n_x, n_y, obstacles=rng.random((n_x, n_y)) < walls)
    n, n_g = draw(st.integers(1, 12)), draw(st.integers(1, 6))
    on_cells = draw(st.booleans())  # integer cells and headings: exact bisector ties
    position = rng.uniform(-3, max(n_x, n_y) + 3, (n, 2))
    heading = rng.normal(size=(n, 2))
    centres = rng.uniform(0, max(n_x, n_y), (n, n_g + 1, 2))
    if on_cells:
        position, heading, centres = np.rint(position), np.rint(2 * heading), np.rint(centres)
    heading[rng.random(n) < 0.15] = 0.0  # standing still
    if draw(st.booleans()):
        centres[:, -1] = 1e9  # a padded candidate
    return {
        "grid": grid, "position": position, "heading": heading,
        "walked": rng.uniform(0, 40, n), "centres": centres,
        "sigma": draw(st.sampled_from([0.0, 0.15, 0.6])),
        "n_dir": draw(st.integers(1, 9)), "n_dist": draw(st.integers(1, 80)),
        "exit_weight": draw(st.sampled_from([0.0, 0.5, 1.0])),
        "remaining": tuple(draw(st.permutations(PRIORS))[: draw(st.integers(1, 3))]),
    }  # fmt: skip


@settings(max_examples=150, deadline=None)
@given(problems())
def test_kernel_equals_the_vectorised_form(problem: dict[str, object]) -> None:
    kwargs = dict(problem)
    args = [kwargs.pop(k) for k in ("grid", "position", "heading", "walked", "centres")]
    mass, informative = stop_mass(*args, **kwargs)  # type: ignore[arg-type]
    ref_mass, ref_informative = reference_stop_mass(*args, **kwargs)  # type: ignore[arg-type]
    assert mass.shape == ref_mass.shape
    np.testing.assert_allclose(mass, ref_mass, rtol=1e-12, atol=1e-13)
    np.testing.assert_array_equal(informative, ref_informative)


def test_mass_of_a_walk_along_an_axis_by_hand() -> None:
    """A walker at (1, 5) heading +x on a 20 x 11 grid, no heading error (sigma 0, one
    direction), candidates at (8, 5) and (16, 5), origin at (0, 5): the ray's nodes at
    rho_s = (s + 1/2) / S * diag that round onto the grid go to the nearest centre."""
    grid = Grid(20, 11)
    diag = float(np.hypot(20, 11))
    n_dist = 40
    rho = (np.arange(n_dist) + 0.5) / n_dist * diag
    x = 1.0 + rho
    on = np.rint(x) < 20
    # Voronoi along the line: origin below 4, first candidate [4, 12], second above 12.
    first = on & (x > 4) & (x < 12)
    second = on & (x > 12)
    mass, informative = stop_mass(
        grid, np.array([[1.0, 5.0]]), np.array([[1.0, 0.0]]), np.array([3.0]),
        np.array([[[0.0, 5.0], [8.0, 5.0], [16.0, 5.0]]]), sigma=0.0, n_dir=1,
        n_dist=n_dist, remaining=("uniform", "scale-free", "exit"),
    )  # fmt: skip
    assert informative.tolist() == [True]
    np.testing.assert_allclose(mass[0, 0], [first.sum(), second.sum()])
    a = 4.0
    prior = a / (a + rho) ** 2
    np.testing.assert_allclose(mass[1, 0], [prior[first].sum(), prior[second].sum()])
    m = on.sum()
    exit_mass = 0.5 / m * np.array([first.sum(), second.sum()])
    exit_mass[1] += 0.5  # the last node on the grid lies in the second candidate's cell
    np.testing.assert_allclose(mass[2, 0], exit_mass)


def test_unknown_prior_is_refused_by_name() -> None:
    with pytest.raises(PerceptionError, match="remaining must be one of"):
        stop_mass(Grid(5, 5), np.zeros((1, 2)), np.ones((1, 2)), np.zeros(1),
                  np.zeros((1, 2, 2)), remaining=("gott",))  # type: ignore[arg-type]


def test_one_row_is_used_for_every_row_as_numpy_broadcasting_did() -> None:
    rng = np.random.default_rng(5)
    grid = Grid(30, 20)
    n = 6
    position = rng.uniform(2, 18, (n, 2))
    heading = rng.normal(size=(n, 2))
    walked = rng.uniform(0, 10, n)
    centres = rng.uniform(0, 20, (n, 4, 2))
    full = stop_mass(grid, position, heading, walked, centres, remaining=PRIORS)[0]
    for one in range(4):
        args = [position, heading, walked, centres]
        args[one] = args[one][:1]
        ref = reference_stop_mass(grid, *args, remaining=PRIORS)[0]  # type: ignore[arg-type]
        got = stop_mass(grid, *args, remaining=PRIORS)[0]  # type: ignore[arg-type]
        assert got.shape == ref.shape == full.shape
        np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-13)


@pytest.mark.parametrize(("rows", "match"), [
    ((1, 5, 5, 5), None), ((5, 5, 5, 1), None), ((5, 3, 5, 5), "same number of rows"),
    ((2, 5, 5, 5), "same number of rows"),
])
def test_rows_that_do_not_fit_together_are_refused(
    rows: tuple[int, ...], match: str | None
) -> None:
    """Five centre rows with one position used to be read past the end of ``mass``
    (a segmentation fault) by the kernel."""
    n_p, n_h, n_w, n_c = rows
    call = lambda: stop_mass(Grid(10, 10), np.full((n_p, 2), 5.0), np.ones((n_h, 2)),  # noqa: E731
                             np.zeros(n_w), np.full((n_c, 3, 2), 2.0))
    if match is None:
        assert call()[0].shape == (1, 5, 2)
    else:
        with pytest.raises(PerceptionError, match=match):
            call()


@pytest.mark.parametrize("bad", [
    {"position": np.zeros((3,))}, {"heading": np.zeros((3, 3))}, {"walked": np.zeros((3, 1))},
    {"centres": np.zeros((3, 2))}, {"centres": np.zeros((3, 0, 2))},
])
def test_shapes_are_checked_by_name(bad: dict[str, np.ndarray]) -> None:
    kwargs = {"position": np.zeros((3, 2)), "heading": np.ones((3, 2)), "walked": np.zeros(3),
              "centres": np.zeros((3, 2, 2)), **bad}
    with pytest.raises(PerceptionError, match=next(iter(bad))):
        stop_mass(Grid(5, 5), **kwargs)


def test_nan_centres_give_an_uninformative_row_not_an_error() -> None:
    """All-NaN centres divided by a zero tie count (ZeroDivisionError through the online
    banks); one NaN candidate made the row informative. The numpy form gave NaN sums."""
    centres = np.array([[[0.0, 0.0], [8.0, 5.0], [np.nan, np.nan]],
                        [[np.nan, np.nan], [np.nan, np.nan], [np.nan, np.nan]],
                        [[0.0, 0.0], [8.0, 5.0], [3.0, 9.0]]])  # fmt: skip
    mass, informative = stop_mass(Grid(10, 10), np.full((3, 2), 5.0),
                                  np.array([[1.0, 0.0]] * 3), np.zeros(3), centres)  # fmt: skip
    with np.errstate(invalid="ignore"):  # the numpy form's 0 / 0
        ref = reference_stop_mass(Grid(10, 10), np.full((3, 2), 5.0),
                                  np.array([[1.0, 0.0]] * 3), np.zeros(3), centres)[1]
    assert informative.tolist() == ref.tolist() == [False, False, True]
    assert np.all(np.isfinite(mass))


@pytest.mark.parametrize("kwargs", [{"remaining": ()}, {"remaining": "uniform"},
                                    {"n_dist": 0}, {"n_dir": 0}])
def test_empty_priors_and_zero_nodes_are_refused(kwargs: dict[str, object]) -> None:
    with pytest.raises(PerceptionError):
        stop_mass(Grid(5, 5), np.zeros((1, 2)), np.ones((1, 2)), np.zeros(1),
                  np.zeros((1, 2, 2)), **kwargs)  # type: ignore[arg-type]


@settings(max_examples=60, deadline=None)
@given(problems(), st.lists(st.permutations(PRIORS), min_size=2, max_size=4))
def test_shared_rows_give_every_prior_what_its_own_call_gives(
    problem: dict[str, object], orders: list[list[str]]
) -> None:
    """``share``: calls one after the other on the same rows, each with other priors
    (and exit_weight 1, where a row can be informative for one prior and not another),
    give the vectorised form's mass and informative rows, and bit for bit what each
    call gives alone; changing a returned mass does not change the next call's."""
    kwargs = dict(problem)
    kwargs.pop("remaining")
    args = [kwargs.pop(k) for k in ("grid", "position", "heading", "walked", "centres")]
    for i, order in enumerate(orders):
        remaining = tuple(order[: 1 + i % 3])
        mass, informative = stop_mass(*args, remaining=remaining, share=True,  # type: ignore[arg-type]
                                      **kwargs)  # fmt: skip
        alone, alone_informative = stop_mass(*args, remaining=remaining, **kwargs)  # type: ignore[arg-type]
        ref, ref_informative = reference_stop_mass(*args, remaining=remaining, **kwargs)  # type: ignore[arg-type]
        assert mass.tobytes() == alone.tobytes() and mass.shape == alone.shape
        np.testing.assert_allclose(mass, ref, rtol=1e-12, atol=1e-13)
        np.testing.assert_array_equal(informative, alone_informative)
        np.testing.assert_array_equal(informative, ref_informative)
        mass[...] = -1.0  # the caller's copy


def test_shared_rows_are_those_of_the_same_grid_and_inputs() -> None:
    """Another grid object (here with a wall across the ray), other positions or another
    ``sigma`` are computed afresh, never served the previous call's mass."""
    position, heading = np.array([[2.0, 5.0]]), np.array([[1.0, 0.0]])
    walked, centres = np.array([2.0]), np.array([[[0.0, 5.0], [8.0, 5.0], [16.0, 5.0]]])
    wall = np.zeros((20, 11), dtype=bool)
    wall[10, :] = True
    open_mass = stop_mass(Grid(20, 11), position, heading, walked, centres, share=True)[0]
    walled = Grid(20, 11, obstacles=wall)
    got = stop_mass(walled, position, heading, walked, centres, share=True)[0]
    assert got[0, 0, 1] == 0.0 < open_mass[0, 0, 1]  # the wall stops the ray before 16
    np.testing.assert_allclose(got, reference_stop_mass(walled, position, heading, walked,
                                                        centres)[0], rtol=1e-12)  # fmt: skip
    for changed in ({"position": position + 0.5}, {"sigma": 0.4}, {"walked": walked + 1}):
        call = {"position": position, "heading": heading, "walked": walked,
                "centres": centres, **changed}
        sigma = float(call.pop("sigma", 0.15))  # type: ignore[arg-type]
        got = stop_mass(walled, **call, sigma=sigma, share=True,  # type: ignore[arg-type]
                        remaining=PRIORS)[0]  # fmt: skip
        ref = reference_stop_mass(walled, **call, sigma=sigma, remaining=PRIORS)[0]  # type: ignore[arg-type]
        np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-13)


def test_ray_models_and_logit_walk_a_walkers_rays_once(monkeypatch: pytest.MonkeyPatch) -> None:
    """``ray-voronoi``, ``ray-voronoi-near``, ``ray-exit`` and ``logit`` on one walker's
    prefixes, as intent-eval scores them: one pass of the quadrature (four before), each
    model's posterior equal to the one computed with nothing shared."""
    from uascollab.evaluation.intentions import prefix_probabilities
    from uascollab.perception import logit, make_intention_model, voronoi

    grid = Grid(40, 30)
    t = np.arange(25.0)
    track = np.stack([3.0 + 1.1 * t, 4.0 + 0.6 * t + 0.3 * np.sin(t)], axis=1)
    origin = np.array([3, 4])
    goals = np.array([[37, 20], [20, 28], [36, 3]])
    names = ("ray-voronoi", "ray-voronoi-near", "ray-exit", "logit")
    models = [make_intention_model(n, grid) for n in names]
    alone = []
    for m in models:
        voronoi._LAST_STOPS[0] = None  # nothing to share
        alone.append(prefix_probabilities(m, track, origin, goals))
    kernel = voronoi._stop_mass_kernel()
    calls: list[int] = []

    def counted(*args: object) -> None:
        calls.append(1)
        kernel(*args)

    monkeypatch.setattr(voronoi, "_stop_mass_kernel", lambda: counted)
    voronoi._LAST_STOPS[0] = None
    logit._LAST_FEATURES[0] = None  # computed afresh: its stop masses are the rays'
    for m, want in zip(models, alone, strict=True):
        got = prefix_probabilities(m, track, origin, goals)
        assert got.tobytes() == want.tobytes()
    assert len(calls) == 1


def test_one_compiled_kernel_serves_every_layout_of_the_inputs() -> None:
    """Rows given whole (read-only views of them reach the kernel) or as one row to
    repeat (a copy), writeable or not: numba compiles, or loads from its cache (0.1-0.2
    s), one kernel per combination of read-only and writeable arguments, and the ray
    models' and the logit features' calls used to need two."""
    from uascollab.perception import voronoi

    grid = Grid(12, 9)
    position, heading = np.array([[2.0, 3.0], [4.0, 4.0]]), np.array([[1.0, 0.2], [0.5, 1.0]])
    walked, centres = np.array([1.0, 2.0]), np.array([[0.0, 3.0], [10.0, 8.0], [11.0, 1.0]])
    frozen = np.broadcast_to(centres, (2, 3, 2)).copy()
    frozen.flags.writeable = False
    for c in (centres[None], np.broadcast_to(centres, (2, 3, 2)), frozen,
              np.ascontiguousarray(np.broadcast_to(centres, (2, 3, 2)))):
        for p in (position, position[:1]):
            stop_mass(grid, p, heading, walked, c, remaining=PRIORS)
    assert len(voronoi._stop_mass_kernel().signatures) == 1
