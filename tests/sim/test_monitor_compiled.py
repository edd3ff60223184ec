"""The compiled continuous separation against the reference formula with ``np.interp``."""

from __future__ import annotations

import numpy as np

from uascollab.sim.monitor import continuous_separation_m


def _reference(t, r_xy, step_times, human_xy):  # type: ignore[no-untyped-def]
    n_h = human_xy.shape[1]
    tt = np.clip(t, step_times[0], step_times[-1])
    hx = np.empty((len(t), n_h, 2))
    for j in range(2):
        for h in range(n_h):
            hx[:, h, j] = np.interp(tt, step_times, human_xy[:, h, j])
    return np.sqrt(((hx - r_xy[:, None, :]) ** 2).sum(axis=2)).min(axis=1)


def test_same_bits_as_np_interp() -> None:
    rng = np.random.default_rng(0)
    for trial in range(120):
        n_steps = int(rng.integers(1, 30))
        dt = (5.0, 1.0, 0.4, 1 / 3)[trial % 4]
        st = np.arange(n_steps) * dt
        t = np.concatenate([rng.uniform(-1, n_steps * dt + 1, int(rng.integers(1, 500))), st,
                            np.arange(0, n_steps * dt, 0.01)])
        if trial % 2:
            t = np.sort(t)  # the flight's ticks are sorted; any order must work
        r = rng.uniform(0, 20, (len(t), 2))
        if trial % 5 == 0:
            r[rng.integers(len(t))] = np.nan  # a diverged flight: NaN must propagate
        h = (rng.integers(0, 20, (n_steps, int(rng.integers(1, 8)), 2)).astype(float)
             * rng.choice([1.0, 0.5, 0.37]))
        got = continuous_separation_m(t, r, st, h)
        want = _reference(t, r, st, h)
        assert np.array_equal(got, want, equal_nan=True), trial
        assert np.isnan(got).any() == (trial % 5 == 0)
