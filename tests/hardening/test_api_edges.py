"""The low-level public helpers, called as a notebook user would: a bad argument (wrong
shape, NaN, a boolean or a string for a number, ``None``, an empty array) raises the
documented :mod:`uascollab.errors` class naming the argument; before, most gave a raw
``IndexError`` / numpy broadcast ``ValueError`` or silently returned NaN or a wrong value.
Valid inputs are checked against hand computations."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from uascollab.control import (
    b3_jacobian,
    b3_quadratic,
    closed_loop_poles,
    is_hurwitz,
    pole_placement_gains,
)
from uascollab.errors import (
    ControlError,
    DataError,
    PerceptionError,
    PetriNetError,
    PlanningError,
    TrajectoryError,
    UascollabError,
    WorkplaceError,
)
from uascollab.evaluation import (
    best_uniform_mixture,
    brier_scores,
    expected_calibration_error,
    nll_scores,
    reliability,
    top1_score,
    top1_scores,
)
from uascollab.perception import normalise_log, prior_histogram, speed_class
from uascollab.petri import rule5_mask
from uascollab.planning import (
    allowed_moves,
    backward_induction,
    greedy_policy,
    q_values,
    slip_matrix,
    stochastic_backward_induction,
    value_iteration,
)
from uascollab.trajectory import beta_closed_form
from uascollab.vehicle import (
    body_rates,
    euler_from_rotation,
    euler_rates,
    gamma_dot,
    gamma_matrix,
    rotation_matrix,
    thrust_direction,
)
from uascollab.workplace import octile_distance, path_length

Z3 = np.zeros(3)

#: Bad values of a (..., 3) float argument and what the message must say of each.
BAD_VEC3: list[tuple[str, Any, str]] = [
    ("short", [0.0, 1.0], r"must have shape \(\.\.\., 3\), got shape \(2,\)"),
    ("empty", [], r"must have shape \(\.\.\., 3\), got shape \(0,\)"),
    ("scalar", 1.0, r"must have shape \(\.\.\., 3\), got shape \(\)"),
    ("nan", [0.0, float("nan"), 0.0], r"\[1\] is NaN"),
    ("inf", [[0.0, 0.0, 0.0], [0.0, 0.0, -np.inf]], r"\[1, 2\] is -inf"),
    ("bool", [True, False, True], "must hold real numbers, got booleans"),
    ("str", "abc", "must be an array of numbers, got 'abc'"),
    ("strings", ["a", "b", "c"], "must hold real numbers, got dtype <U1"),
    ("none", None, "must be an array of numbers, got None"),
    ("complex", [1j, 0, 0], "must hold real numbers, got dtype complex128"),
]

#: (function, argument name, how to call it with the bad value, error class)
VEC3_CALLS: list[tuple[str, str, Callable[[Any], object], type[UascollabError]]] = [
    ("rotation_matrix", "angles", lambda v: rotation_matrix(v), ControlError),
    ("gamma_matrix", "angles", lambda v: gamma_matrix(v), ControlError),
    ("gamma_dot", "angles", lambda v: gamma_dot(v, Z3), ControlError),
    ("gamma_dot", "rates", lambda v: gamma_dot(Z3, v), ControlError),
    ("body_rates", "angles", lambda v: body_rates(v, Z3), ControlError),
    ("body_rates", "rates", lambda v: body_rates(Z3, v), ControlError),
    ("euler_rates", "omega", lambda v: euler_rates(Z3, v), ControlError),
    ("thrust_direction", "angles", lambda v: thrust_direction(v), ControlError),
    ("b3_jacobian", "angles", lambda v: b3_jacobian(v), ControlError),
    ("b3_quadratic", "rates", lambda v: b3_quadratic(Z3, v), ControlError),
]


@pytest.mark.parametrize(("func", "arg", "call", "error"), VEC3_CALLS,
                         ids=[f"{c[0]}-{c[1]}" for c in VEC3_CALLS])
@pytest.mark.parametrize(("case", "value", "says"), BAD_VEC3, ids=[b[0] for b in BAD_VEC3])
def test_attitude_helpers_name_a_bad_vector(func: str, arg: str, call: Callable[[Any], object],
                                            error: type[UascollabError], case: str,
                                            value: Any, says: str) -> None:
    with pytest.raises(error, match=rf"^{arg}{says}" if says.startswith(r"\[")
                       else rf"^{arg} {says}"):
        call(value)


def test_two_vectors_that_do_not_broadcast_are_named() -> None:
    with pytest.raises(ControlError, match=r"angles and rates must broadcast, got shapes "
                                           r"\(2, 3\) and \(4, 3\)"):
        body_rates(np.zeros((2, 3)), np.zeros((4, 3)))  # was numpy's broadcast ValueError


def test_euler_from_rotation_needs_3x3_matrices() -> None:
    with pytest.raises(ControlError,
                       match=r"rot must have shape \(\.\.\., 3, 3\), got shape \(3,\)"):
        euler_from_rotation(np.zeros(3))  # was IndexError: too many indices
    with pytest.raises(ControlError, match=r"rot\[0, 0\] is NaN"):
        euler_from_rotation(np.full((3, 3), np.nan))


def test_attitude_values_by_hand() -> None:
    # yaw 90°: body x is world y, body y is world -x
    np.testing.assert_allclose(rotation_matrix([0.0, 0.0, math.pi / 2]),
                               [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-15)
    # roll 90°, pitch rate 1: Ω = Γ Λ = [0, cos φ · 1, -sin φ · 1] = [0, 0, -1]
    np.testing.assert_allclose(body_rates([math.pi / 2, 0.0, 0.0], [0.0, 1.0, 0.0]),
                               [0.0, 0.0, -1.0], atol=1e-15)
    np.testing.assert_allclose(euler_rates([math.pi / 2, 0.0, 0.0], [0.0, 0.0, -1.0]),
                               [0.0, 1.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(thrust_direction([0.0, math.pi / 2, 0.0]), [1, 0, 0], atol=1e-15)
    # integer angles are numbers: 0 rad is level
    np.testing.assert_array_equal(rotation_matrix([0, 0, 0]), np.eye(3))


@settings(max_examples=60, deadline=None)
@given(hnp.arrays(np.float64, hnp.array_shapes(min_dims=1, max_dims=3, max_side=4),
                  elements=st.floats(-10.0, 10.0)))
def test_rotation_matrix_is_a_rotation_or_refused(angles: np.ndarray) -> None:
    if angles.shape[-1] != 3:
        with pytest.raises(ControlError, match=r"^angles must have shape \(\.\.\., 3\)"):
            rotation_matrix(angles)
        return
    r = rotation_matrix(angles)
    eye = np.broadcast_to(np.eye(3), r.shape)
    np.testing.assert_allclose(np.swapaxes(r, -1, -2) @ r, eye, atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(r), 1.0, atol=1e-12)


def test_gains_helpers_need_a_4x14_gain() -> None:
    for bad, says in ((np.zeros(14), r"k must have shape \(4, 14\), got shape \(14,\)"),
                      (np.full((4, 14), np.nan), r"k\[0, 0\] is NaN"),
                      (None, "k must be an array of numbers, got None")):
        with pytest.raises(ControlError, match=says):
            closed_loop_poles(bad)  # was numpy's matmul ValueError
        with pytest.raises(ControlError, match=says):
            is_hurwitz(bad)
    # K = 0: A_U is a chain of integrators, every pole at 0 (not Hurwitz)
    np.testing.assert_array_equal(closed_loop_poles(np.zeros((4, 14))), np.zeros(14))
    assert not is_hurwitz(np.zeros((4, 14)))
    assert is_hurwitz(pole_placement_gains())


# --- planning -------------------------------------------------------------------------

def _small_mdp() -> tuple[np.ndarray, np.ndarray]:
    """A 1 x 2 grid, two layers: cost [3, 1] then [4, 2]; both cells free."""
    cost = np.array([[[3.0, 1.0]], [[4.0, 2.0]]])
    allowed = allowed_moves(np.ones((1, 2), dtype=bool), np.zeros((1, 2), dtype=bool))
    return cost, allowed


def test_backward_induction_values_by_hand() -> None:
    cost, allowed = _small_mdp()
    v = backward_induction(cost, allowed, 0.5, backend="numpy")
    # last layer: C / (1 - γ) = [8, 4]; first: C + γ min(V_next over both cells) = C + 2
    np.testing.assert_allclose(v, [[[5.0, 3.0]], [[8.0, 4.0]]])
    q = q_values(cost, v, allowed, 0.5, (0, 0))
    # from (0, 0): the move to (0, 1) costs 3 + 0.5 * 4, staying (or a refused move) 3 + 0.5 * 8
    assert sorted(set(q.tolist())) == [5.0, 7.0] and q.tolist().count(5.0) == 1
    cost[0, 0, 1] = np.inf  # a cell never to be entered stays allowed
    assert np.isinf(backward_induction(cost, allowed, 0.5, backend="numpy")[0, 0, 1])


@pytest.mark.parametrize(("cost", "says"), [
    ([[[1.0, 2.0]], [[1.0, 2.0]]], "cost must be a float32 or float64 ndarray .* got list"),
    (np.ones((2, 1, 2), dtype=np.int64), "cost must be a float32 or float64 ndarray .* int64"),
    (None, "cost must be a float32 or float64 ndarray .* got NoneType"),
    (np.array([[[1.0, np.nan]], [[1.0, 2.0]]]), r"cost\[0, 0, 1\] is NaN"),
    (np.array([[[1.0, 1.0]], [[-np.inf, 2.0]]]), r"cost\[1, 0, 0\] is -inf"),
])
def test_backward_induction_names_a_bad_cost(cost: Any, says: str) -> None:
    _, allowed = _small_mdp()
    with pytest.raises(PlanningError, match=says):  # was AttributeError / NaN values
        backward_induction(cost, allowed, 0.5, backend="numpy")
    with pytest.raises(PlanningError, match=says):
        value_iteration(cost, allowed, 0.5)


def test_planning_helpers_name_bad_arrays_and_numbers() -> None:
    cost, allowed = _small_mdp()
    v = backward_induction(cost, allowed, 0.5, backend="numpy")
    with pytest.raises(PlanningError, match=r"allowed must be a bool ndarray .* int64"):
        backward_induction(cost, allowed.astype(np.int64), 0.5)
    for gamma in ("0.5", None, np.array([0.5, 0.5]), float("nan"), True):
        with pytest.raises(PlanningError, match="gamma must be a finite real number"):
            backward_induction(cost, allowed, gamma)  # type: ignore[arg-type]
        with pytest.raises(PlanningError, match="gamma must be a finite real number"):
            greedy_policy(cost, v, allowed, gamma)  # type: ignore[arg-type]
        with pytest.raises(PlanningError, match="gamma must be a finite real number"):
            q_values(cost, v, allowed, gamma, (0, 0))  # type: ignore[arg-type]
    with pytest.raises(PlanningError, match=r"gamma must lie in \[0, 1\)"):
        q_values(cost, v, allowed, 1.5, (0, 0))  # was a silent value
    for cell, says in (((0, 5), r"cell\[1\] must lie in \[0, 1\], got 5"),
                       ((0, -1), r"cell\[1\] must lie in \[0, 1\], got -1"),
                       ((0.5, 0), r"cell\[0\] must be an integer, got 0.5"),
                       ((True, 0), r"cell\[0\] must be an integer, got True"),
                       ((0,), r"cell must be two integers")):
        with pytest.raises(PlanningError, match=says):
            q_values(cost, v, allowed, 0.5, cell)  # type: ignore[arg-type]
    with pytest.raises(PlanningError, match=r"layer must lie in \[0, 1\], got 2"):
        q_values(cost, v, allowed, 0.5, (0, 0), layer=2)  # was IndexError
    with pytest.raises(PlanningError, match=r"values must be a float array of the cost's shape"):
        q_values(cost, v[:1], allowed, 0.5, (0, 0))
    with pytest.raises(PlanningError, match=r"values must be a float array of the cost's shape"):
        greedy_policy(cost, None, allowed, 0.5)  # type: ignore[arg-type]
    with pytest.raises(PlanningError, match=r"tol must lie in \(0, inf\), got -1"):
        value_iteration(cost, allowed, 0.5, tol=-1.0, max_iter=5)  # was "did not converge"
    with pytest.raises(PlanningError, match=r"max_iter must be an integer, got 2\.5"):
        value_iteration(cost, allowed, 0.5, max_iter=2.5)  # type: ignore[arg-type]
    with pytest.raises(PlanningError, match="value_iteration needs gamma in"):
        value_iteration(cost, allowed, 0.0)  # was ZeroDivisionError
    with pytest.raises(PlanningError, match="slip must be a finite real number, got True"):
        slip_matrix(True)  # type: ignore[arg-type]  # was the matrix of slip 1.0
    with pytest.raises(PlanningError, match=r"slip must be a finite real number, got '0\.1'"):
        slip_matrix("0.1")  # type: ignore[arg-type]
    with pytest.raises(PlanningError, match="cost must be a float32 or float64 ndarray"):
        stochastic_backward_induction([[[1.0]]], allowed, 0.5, 0.1)  # type: ignore[arg-type]
    with pytest.raises(PlanningError, match=r"mask must be a 2-D array of booleans, got "
                                            r"bool array of shape \(4,\)"):
        allowed_moves(np.ones(4, dtype=bool), np.zeros(4, dtype=bool))  # was unpack error
    with pytest.raises(PlanningError, match="mask and obstacles must have the same shape"):
        allowed_moves(np.ones((2, 2), dtype=bool), np.zeros((3, 3), dtype=bool))


# --- perception -----------------------------------------------------------------------

def test_normalise_log_values_by_hand_and_bad_input() -> None:
    np.testing.assert_allclose(normalise_log([0.0, math.log(3.0)]), [0.25, 0.75])
    np.testing.assert_array_equal(normalise_log([-np.inf, -np.inf]), [0.5, 0.5])
    np.testing.assert_array_equal(normalise_log([np.inf, 0.0, np.inf]), [0.5, 0.0, 0.5])
    for bad, says in (([0.0, np.nan], r"logw\[1\] is NaN"),  # was a silent NaN
                      ([], r"logw must not be empty, got shape \(0,\)"),  # was numpy's
                      ([True, False], "logw must hold real numbers, got booleans"),
                      (None, "logw must be an array of numbers, got None"),
                      (2.0, "logw must have at least one dimension")):
        with pytest.raises(PerceptionError, match=says):
            normalise_log(bad)
    with pytest.raises(PerceptionError, match=r"axis must lie in \[-1, 0\], got 1"):
        normalise_log([0.0, 1.0], axis=1)  # was AxisError
    with pytest.raises(PerceptionError, match=r"axis must be an integer, got 0\.0"):
        normalise_log([0.0, 1.0], axis=0.0)  # type: ignore[arg-type]


@settings(max_examples=60, deadline=None)
@given(hnp.arrays(np.float64, st.integers(1, 6), elements=st.floats(-50.0, 50.0)))
def test_normalise_log_is_the_softmax(logw: np.ndarray) -> None:
    e = np.exp(logw - logw.max())
    np.testing.assert_allclose(normalise_log(logw), e / e.sum(), rtol=1e-12, atol=1e-300)


def test_speed_class_values_by_hand_and_bad_input() -> None:
    np.testing.assert_array_equal(speed_class([[1, 0], [1, -1], [0, 0], [0, -1]]), [1, 2, 0, 1])
    with pytest.raises(PerceptionError, match=r"velocity\[1, 0\] = 0.5 is not -1, 0 or 1"):
        speed_class([[1, 0], [0.5, 0]])  # was class 1, as if it were a step
    with pytest.raises(PerceptionError, match=r"velocity\[0\] = nan is not -1, 0 or 1"):
        speed_class([np.nan, 0.0])
    with pytest.raises(PerceptionError, match=r"velocity must have shape \(\.\.\., 2\), got "
                                              r"shape \(3,\)"):
        speed_class([1, 0, 0])  # was IndexError or a wrong class
    with pytest.raises(PerceptionError, match="velocity must hold real numbers, got booleans"):
        speed_class([True, False])


def test_prior_histogram_sigma_is_a_positive_finite_number() -> None:
    for bad in (float("inf"), True, "1.0", None):
        with pytest.raises(PerceptionError, match="prior_sigma must be a finite real number"):
            prior_histogram(1, "gaussian", bad)  # type: ignore[arg-type]
    # d = 1, σ = 1: weights e^0 at the centre, e^-1/2 on the 4 sides, e^-1 on the corners
    w = np.array([[math.e ** -1, math.e ** -0.5, math.e ** -1],
                  [math.e ** -0.5, 1.0, math.e ** -0.5],
                  [math.e ** -1, math.e ** -0.5, math.e ** -1]])
    np.testing.assert_allclose(prior_histogram(1, "gaussian", 1), w / w.sum())


# --- evaluation -----------------------------------------------------------------------

def test_calibration_values_by_hand_and_bad_input() -> None:
    # two predictions in bins 2 and 8: ECE = ½ |0.2 - 0| + ½ |0.8 - 1| = 0.2
    assert expected_calibration_error([0.2, 0.8], [0, 1]) == pytest.approx(0.2)
    assert expected_calibration_error([0.2, 0.8], np.array([False, True])) == pytest.approx(0.2)
    for p, hit, says in (([np.nan, 0.5], [0, 1], r"p\[0\] is NaN"),  # was bincount's error
                         ([1.5, 0.5], [0, 1], r"p\[0\] = 1.5 is not a probability in"),
                         ([0.2, 0.5], [0, 2], r"hit\[1\] = 2.0 is not 0 or 1"),
                         ([0.2, 0.5], [0, np.nan], r"hit\[1\] is NaN"),
                         ("ab", [0, 1], "p must be an array of numbers, got 'ab'")):
        with pytest.raises(DataError, match=says):
            expected_calibration_error(p, hit)
        with pytest.raises(DataError, match=says):
            reliability(p, hit)
    for n_bins in (2.5, True, "10", None):
        with pytest.raises(DataError, match="n_bins must be an integer"):
            expected_calibration_error([0.5], [1], n_bins)  # type: ignore[arg-type]
    with pytest.raises(DataError, match=r"floor must lie in \(0, 1\], got 0"):
        best_uniform_mixture([0.5], [2], 0.0)  # was accepted: -ln 0 = inf
    with pytest.raises(DataError, match="floor must be a finite real number, got nan"):
        best_uniform_mixture([0.5], [2], float("nan"))


def test_scores_by_hand_and_bad_input() -> None:
    p = np.array([[0.25, 0.75], [0.5, 0.5]])
    np.testing.assert_allclose(brier_scores(p, 1), [0.125, 0.5])  # 0.25² + 0.25², 2 · 0.5²
    np.testing.assert_allclose(nll_scores(p, 1), [-math.log(0.75), math.log(2.0)])
    np.testing.assert_array_equal(top1_scores(p, 1), [1.0, 0.5])  # a tie shares the point
    assert top1_score([0.25, 0.75], 0) == 0.0
    for func in (top1_scores, brier_scores, nll_scores):
        with pytest.raises(DataError, match=r"true_index must lie in \[0, 1\], got 2"):
            func(p, 2)  # was IndexError
        with pytest.raises(DataError, match="true_index must be an integer, got True"):
            func(p, True)  # type: ignore[arg-type]
        with pytest.raises(DataError, match=r"probabilities must have shape \(n, n\), got "
                                            r"shape \(2,\)"):
            func(p[0], 0)  # was AxisError / IndexError
        with pytest.raises(DataError, match=r"probabilities\[1, 0\] is NaN"):
            func(np.array([[0.5, 0.5], [np.nan, 1.0]]), 0)
    with pytest.raises(DataError, match=r"probabilities must not be empty"):
        top1_score([], 0)  # was numpy's zero-size reduction ValueError


# --- workplace, petri, trajectory ---------------------------------------------------

def test_octile_distance_and_path_length_by_hand_and_bad_input() -> None:
    assert octile_distance((0, 0), (3, 1)) == pytest.approx(2.0 + math.sqrt(2.0))
    np.testing.assert_allclose(octile_distance([[0, 0], [1, 1]], [2, 0]), [2.0, math.sqrt(2.0)])
    assert path_length(np.array([[0, 0], [1, 1], [1, 2]])) == pytest.approx(math.sqrt(2.0) + 1)
    assert path_length(np.zeros((0, 2))) == 0.0
    assert path_length([]) == 0.0  # an empty list, as before the checks (not an error)
    for bad, says in (([0, 0, 0], r"a must have shape \(\.\.\., 2\), got shape \(3,\)"),
                      ([np.nan, 0], r"a\[0\] is NaN"),  # was a silent NaN
                      (None, "a must be an array of numbers, got None")):
        with pytest.raises(WorkplaceError, match=says):
            octile_distance(bad, (0, 0))
    with pytest.raises(WorkplaceError, match="a and b must broadcast"):
        octile_distance(np.zeros((2, 2)), np.zeros((3, 2)))
    with pytest.raises(WorkplaceError, match=r"path must be integer cells of shape \(L, 2\), "
                                             r"got float64 array of shape \(2, 2\)"):
        path_length(np.array([[0.0, 0.0], [0.5, 0.5]]))  # was √2: a diagonal
    with pytest.raises(WorkplaceError, match=r"path must be integer cells of shape \(L, 2\)"):
        path_length(np.array([1, 2, 3]))  # type: ignore[arg-type]  # was IndexError


def test_rule5_mask_by_hand_and_bad_input() -> None:
    # place 0: 1 UAS + 2 humans (3 > 2, broken); 1: 2 UAS alone; 2: humans only
    np.testing.assert_array_equal(rule5_mask(np.array([2, 0, 5]), np.array([1, 2, 0])),
                                  [True, False, False])
    with pytest.raises(PetriNetError, match=r"human must be integer token counts, got float64"):
        rule5_mask(np.array([0.5, 0.0]), np.array([1, 0]))  # was a silent answer
    with pytest.raises(PetriNetError, match=r"uas must be integer token counts, got bool"):
        rule5_mask(np.array([1, 0]), np.array([True, False]))
    with pytest.raises(PetriNetError, match=r"human and uas must broadcast over places"):
        rule5_mask(np.array([1, 0, 0]), np.array([1, 0]))  # was numpy's broadcast error


def test_beta_segment_duration_is_one_number() -> None:
    np.testing.assert_allclose(beta_closed_form([0.0, 2.5, 5.0], 5)[:, 0], [0.0, 0.5, 1.0])
    for bad in (True, "5", None):
        with pytest.raises(TrajectoryError, match="segment duration dt must be a finite real"):
            beta_closed_form(0.0, bad)  # type: ignore[arg-type]  # True was dt = 1
    with pytest.raises(TrajectoryError, match=r"segment time t\[1\] is NaN"):
        beta_closed_form([0.0, np.nan], 5.0)
    with pytest.raises(TrajectoryError, match="segment time t must be an array of numbers"):
        beta_closed_form(None, 5.0)  # type: ignore[arg-type]


def test_build_cost_names_bad_numbers_and_goal() -> None:
    from uascollab.planning import build_cost
    from uascollab.workplace import Grid

    g = Grid(3, 2)
    # Eq. 23 by hand at (2, 1): ‖(2, 1) - (0, 0)‖ = √5 (no heat); the goal cell holds c_g
    c = build_cost(g, (0, 0), None, 2, c0=1.0, c_g=-10.0, c_obs=100.0)
    assert c.shape == (2, 3, 2) and c[0, 2, 1] == pytest.approx(math.sqrt(5.0))
    assert c[1, 0, 0] == -10.0
    for kwargs, says in (({"n_tau": 2.5}, "n_tau must be an integer, got 2.5"),  # was 2
                         ({"n_tau": 0}, r"n_tau must lie in \[1, inf\], got 0"),
                         ({"c0": float("nan")}, "c0 must be a finite real number, got nan"),
                         ({"c_g": "-10"}, "c_g must be a finite real number, got '-10'"),
                         ({"goal": (0.5, 0)}, r"goal\[0\] must be an integer, got 0\.5"),
                         ({"goal": (9, 9)}, r"goal \(9, 9\) is not a cell of the 3 x 2 grid"),
                         ({"dtype": np.int64}, "dtype must be float32 or float64")):
        args: dict[str, Any] = {"goal": (0, 0), "n_tau": 2, "c0": 1.0, "c_g": -10.0,
                                "c_obs": 100.0, **kwargs}
        with pytest.raises(PlanningError, match=says):  # each was accepted silently
            build_cost(g, args.pop("goal"), None, args.pop("n_tau"), **args)


def test_lqr_weights_and_stacked_paths_name_the_argument() -> None:
    from uascollab.control import lqr_gains
    from uascollab.perception import DesiredPath, stack_paths

    with pytest.raises(ControlError, match="r must be an array of numbers, got 'abc'"):
        lqr_gains(None, "abc")  # was numpy's "could not convert string to float"
    with pytest.raises(ControlError, match="r must hold real numbers, got booleans"):
        lqr_gains(None, np.eye(4, dtype=bool))  # was the identity weight
    with pytest.raises(ControlError, match=r"q\[0, 0\] is NaN"):
        lqr_gains(np.full((14, 14), np.nan))
    with pytest.raises(ControlError, match=r"q must have shape \(14, 14\), got shape \(3, 3\)"):
        lqr_gains(np.eye(3))
    with pytest.raises(PerceptionError, match=r"paths must be a non-empty list of DesiredPath"):
        stack_paths([])  # was "max() arg is an empty sequence"
    with pytest.raises(PerceptionError, match=r"paths\[0\] must be a DesiredPath, got ndarray"):
        stack_paths([np.zeros((2, 2), dtype=np.int64)])  # type: ignore[list-item]
    with pytest.raises(PerceptionError, match=r"length must be an integer, got 2\.5"):
        stack_paths([DesiredPath(np.array([[0, 0], [1, 1]]))], 2.5)  # type: ignore[arg-type]
    # hand: a 2-cell path padded to 4 holds its goal
    out = stack_paths([DesiredPath(np.array([[0, 0], [1, 1]]))], 4)
    assert out.tolist() == [[[0, 0], [1, 1], [1, 1], [1, 1]]]


def _refuse(*args: object, **kwargs: object) -> object:
    raise AssertionError("a per-step path called a checked public helper")


#: Modules whose per-firing or per-step code tests Rule 5 on the net's own markings.
RULE5_HOT_PATHS = ("uascollab.petri.net", "uascollab.petri.reachability",
                   "uascollab.petri.messages", "uascollab.sim.guards", "uascollab.sim.fleet_loop")


def test_rule5_per_firing_and_per_step_skips_the_argument_checks(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """The supervisor's Rule-5 test of every mode, the simulation's per-step test and the
    reachability search use the unchecked twin: ``rule5_mask``'s checks cost about 9 µs
    a call (8 times the test itself), on the paper net 45 modes a marking."""
    import importlib

    from uascollab.petri import explore
    from uascollab.scenario import load_any
    from uascollab.sim.guards import rule5_broken
    from uascollab.sim.loop import scenario_parts

    for name in RULE5_HOT_PATHS:
        monkeypatch.setattr(importlib.import_module(name), "rule5_mask", _refuse, raising=False)
    _, net = scenario_parts(load_any("paper"))
    m = net.initial_marking
    assert net.enabled(m, supervised=True) == net.enabled(m)  # no firing disabled at M0
    assert net.rule5_ok(m) and not rule5_broken(net, m, None)
    assert len(explore(net, supervised=True).states) > 1


def test_the_mdp_planner_step_skips_the_q_values_checks(monkeypatch: pytest.MonkeyPatch
                                                        ) -> None:
    """``MDPPlanner.plan`` takes the Q-values of its own arrays unchecked (``q_values``'
    checks cost about 20 µs a step, some 5-10 % of a paper-scenario replan); the action
    is the argmin of the checked ``q_values`` (ties: first)."""
    import uascollab.planning.planner as planner_module
    from uascollab.planning import MDPPlanner, PlannerParams
    from uascollab.workplace import Grid

    monkeypatch.setattr(planner_module, "q_values", _refuse, raising=False)
    grid = Grid(6, 5)
    p = MDPPlanner(grid, (0, 0), (5, 4), PlannerParams(n_tau=4, region="full"))
    step = p.plan(0, (0, 0), None)
    q = q_values(p.cost, p.values, p.allowed, p.params.gamma, p.region.to_box((0, 0)), 0)
    assert step.action == int(np.argmin(q))
    assert step.next_cell == (1, 1)  # the diagonal towards the goal, by hand
