"""The exact sign test against scipy.stats.binomtest (two-sided, p = 1/2), its reference."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest

from uascollab.evaluation.signtest import EXACT_UP_TO, sign_test

scipy_stats = pytest.importorskip("scipy.stats")


def _binomtest_two_sided(k: np.ndarray, n: np.ndarray) -> np.ndarray:
    """binomtest's two-sided p-value for p = 1/2, vectorised: its own formula (``cdf`` of
    the lower tail + ``sf`` of the upper one, capped at 1; 1 at k = n/2), whose tie
    tolerance adds no outcome for n this small."""
    low = np.minimum(k, n - k)
    p = scipy_stats.binom.cdf(low, n, 0.5) + scipy_stats.binom.sf(n - low - 1, n, 0.5)
    return np.asarray(np.where(2 * k == n, 1.0, np.minimum(1.0, p)))


def test_vectorised_reference_is_binomtest() -> None:
    """The vectorised reference gives binomtest's values (every k of n <= 60 and of a few
    larger n: 3,700 calls)."""
    cases = [(k, n) for n in [*range(1, 61), 99, 100, 101, 199, 200, 255, 256, 299, 300]
             for k in range(n + 1)]  # fmt: skip
    k, n = np.array(cases).T
    ref = np.array([scipy_stats.binomtest(int(a), int(b), 0.5).pvalue for a, b in cases])
    np.testing.assert_allclose(_binomtest_two_sided(k, n), ref, rtol=1e-14, atol=0)


def test_equals_binomtest_for_every_n_up_to_300() -> None:
    """Every k of every n <= 300: 45,450 cases."""
    k, n = np.array([(k, n) for n in range(1, 301) for k in range(n + 1)]).T
    ref = _binomtest_two_sided(k, n)
    ours = np.array([sign_test(int(a), int(b)) for a, b in zip(k, n, strict=True)])
    assert len(ours) == 45_450 and np.all(ref > 0)
    rel = np.abs(ours - ref) / ref
    assert rel.max() < 1e-12, (k[rel.argmax()], n[rel.argmax()], rel.max())


@pytest.mark.parametrize(("k", "n"), [(2400, 5001), (2500, 5001), (3001, 6000), (3300, 7000),
                                      (9900, 20000), (10000, 20001), (49700, 100000),
                                      (100, 5001)])  # fmt: skip
def test_large_n_beyond_the_exact_sum(k: int, n: int) -> None:
    assert n > EXACT_UP_TO
    ref = float(scipy_stats.binomtest(k, n, 0.5).pvalue)
    assert sign_test(k, n) == pytest.approx(ref, rel=1e-10, abs=0)


def test_exact_value_and_rounding() -> None:
    """The p-value is 2 P(X <= min(k, n-k)) rounded once: checked in rational arithmetic."""
    for k, n in [(33, 107), (14, 54), (0, 1), (0, 300), (149, 300)]:
        lo = min(k, n - k)
        exact = Fraction(2 * sum(math.comb(n, i) for i in range(lo + 1)), 2**n)
        assert sign_test(k, n) == min(1.0, float(exact))
        assert sign_test(n - k, n) == sign_test(k, n)
    assert sign_test(5, 10) == 1.0


@pytest.mark.parametrize(("k", "n"), [(-1, 3), (4, 3), (0, 0)])
def test_refuses_impossible_counts(k: int, n: int) -> None:
    with pytest.raises(ValueError, match="sign test"):
        sign_test(k, n)
