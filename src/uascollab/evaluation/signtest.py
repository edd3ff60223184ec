"""The exact two-sided sign test, as ``scipy.stats.binomtest(k, n).pvalue`` computes it.

:func:`uascollab.evaluation.intentions.best_vs_baselines` compares two scorers walker by
walker and tests the counts of walkers each did better on. ``scipy.stats`` took 0.5-1.3 s
to import (its docstrings are generated on import) for this one number, so it is computed
here from binomial coefficients.

Under the null hypothesis the count ``k`` of one side among ``n`` untied pairs is
Binomial(n, 1/2). SciPy's two-sided p-value [1]_ adds the probabilities of every outcome
at most as likely as ``k``, with a relative tolerance: the outcomes ``i`` on ``k``'s side
of the mode from ``k`` outwards, and those on the other side whose probability is at most
``P(k) (1 + 1e-7)``; the sum is capped at 1, and ``k = n/2`` gives 1. For ``p = 1/2`` the
other side holds the mirror image ``n - k`` and everything beyond it (a neighbour within
``1e-7`` of ``P(k)`` needs ``n`` above about ``2e7``), so the value is
``min(1, 2 P(X <= min(k, n - k)))``; the tolerance is kept for the same answer at any ``n``.

Up to :data:`EXACT_UP_TO` trials the sum is exact (integers, :func:`math.comb`), rounded
once to a float; above, ``P(k)`` is still exact (rounded once) and the other terms are
added in floating point as ratios to it (relative error about ``1e-12``).

References
----------
.. [1] SciPy, ``scipy.stats.binomtest``, ``alternative="two-sided"``.
"""

from __future__ import annotations

import math
from fractions import Fraction

#: Most trials for which the p-value is summed exactly in integers.
EXACT_UP_TO = 5000

#: SciPy's relative tolerance for "at most as likely as the observed count".
RELATIVE_TOLERANCE = 1e-7


def sign_test(k: int, n: int) -> float:
    """Two-sided exact sign test: the p-value of ``k`` successes in ``n`` fair trials.

    Parameters
    ----------
    k : int
        Successes (pairs one side won), ``0 <= k <= n``.
    n : int
        Trials (untied pairs), at least 1.

    Returns
    -------
    float
        In ``[0, 1]`` (0 only where the probability underflows, as in SciPy); equal to
        ``scipy.stats.binomtest(k, n, 0.5).pvalue``.

    Raises
    ------
    ValueError
        If ``n < 1`` or ``k`` is not in ``0 .. n``.
    """
    k, n = int(k), int(n)
    if n < 1 or not 0 <= k <= n:
        raise ValueError(f"the sign test needs 0 <= k <= n and n >= 1, got k = {k}, n = {n}")
    if 2 * k == n:
        return 1.0
    # work on the lower side: the distribution is symmetric
    low = min(k, n - k)
    if n <= EXACT_UP_TO:
        return _exact(low, n)
    return _large(low, n)


def _exact(low: int, n: int) -> float:
    """The p-value for ``low < n/2`` in integer arithmetic."""
    # P(i) = C(n, i) / 2^n; the other side's outcomes within the tolerance of P(low) are
    # i >= n - low and, were the tolerance to reach them, neighbours nearer the mode.
    # C(n, i) <= C(n, low) (1 + 1e-7) is tested as 10^7 C(n, i) <= (10^7 + 1) C(n, low)
    # (1e-7 being 1/10^7 closely enough for these whole numbers)
    d = math.comb(n, low)
    limit = (10**7 + 1) * d
    own = 0
    c = 1  # C(n, 0)
    for i in range(low + 1):
        own += c
        c = c * (n - i) // (i + 1)
    # other side: from the mirror n - low towards the mode while within the tolerance
    other = own  # the mirror image of low's tail
    j = n - low - 1
    half = -(-n // 2)  # ceil(n / 2): scipy's other side starts there
    while j >= half and 10**7 * math.comb(n, j) <= limit:
        other += math.comb(n, j)
        j -= 1
    return min(1.0, float(Fraction(own + other, 2**n)))


def _large(low: int, n: int) -> float:
    """The p-value for ``low < n/2`` and large ``n``, in floating point."""
    p_low = math.comb(n, low) / (1 << n)  # integer division, correctly rounded
    # own tail relative to P(low): P(i - 1) / P(i) = i / (n - i + 1), summed smallest last
    ratios = [1.0]
    r = 1.0
    for i in range(low, 0, -1):
        r *= i / (n - i + 1)
        if r < 1e-300:
            break
        ratios.append(r)
    own = math.fsum(ratios)
    # other side: the mirror, and neighbours nearer the mode within the tolerance
    extra = 0.0
    r = 1.0
    half = -(-n // 2)
    j = n - low
    while j - 1 >= half:
        r *= j / (n - j + 1)  # P(j - 1) / P(j), from P(n - low) = P(low)
        if r > 1.0 + RELATIVE_TOLERANCE:
            break
        extra += r
        j -= 1
    return min(1.0, p_low * (2.0 * own + extra))
