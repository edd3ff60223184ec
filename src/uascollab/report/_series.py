"""Time-series and curve figures of the paper: Figs. 4, 5, 9, 10 and 12.

Pure functions over plain arrays; each returns a :class:`~matplotlib.figure.Figure` and
optionally saves it as a PNG.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from numpy.typing import ArrayLike

from uascollab.errors import ReportError
from uascollab.labels import figure_labels
from uascollab.report._style import (
    CANDIDATE_COLOURS,
    UAS_COLOUR,
    as_array,
    finish,
    new_figure,
    style,
)
from uascollab.workplace.grid import ACTIONS

#: y-axis labels of Fig. 5 for β and its first four time derivatives (units of 1/s^i).
BETA_LABELS = (r"$\beta$", r"$\dot\beta$ (1/s)", r"$\ddot\beta$ (1/s$^2$)",
               r"$\dddot\beta$ (1/s$^3$)", r"$\ddddot\beta$ (1/s$^4$)")


def ws_label(name: str) -> str:
    """``"WS 6"`` for a numeric workstation name, the name itself otherwise."""
    return f"WS {name}" if str(name).isdigit() else str(name)


def state_count_figure(n_x_values: ArrayLike, n_tau_values: ArrayLike, counts: ArrayLike, *,
                       path: Path | str | None = None) -> Figure:
    """Fig. 4: the size of the state set ``|S|`` against ``n_x`` for each ``n_τ`` (log y).

    Parameters
    ----------
    n_x_values : ndarray, shape (a,)
        Grid sizes ``n_x = n_y`` (cells).
    n_tau_values : ndarray, shape (b,)
        Horizon lengths ``n_τ`` (steps), one line each.
    counts : ndarray, shape (b, a)
        ``|S|`` for each ``(n_τ, n_x)``; for the full set of Eq. 18 this is
        ``(n_x² − |O|) n_τ`` (docs/paper-readings.md). Must be positive (log axis).
    path : path-like, optional
        Where to save the PNG.

    Returns
    -------
    Figure
        One axes with ``b`` lines.
    """
    nx = as_array(n_x_values, "n_x_values", ndim=1)
    nt = as_array(n_tau_values, "n_tau_values", ndim=1)
    c = as_array(counts, "counts", ndim=2, shape=(nt.size, nx.size))
    if np.any(c <= 0):
        raise ReportError("counts must be positive for the logarithmic |S| axis")
    with style():
        fig, axes = new_figure(1, 1, width=5.0, height=3.6)
        ax = axes[0, 0]
        for i, tau in enumerate(nt):
            ax.plot(nx, c[i], marker="o", ms=3.5, label=rf"$n_\tau$ = {tau:g}")
        ax.set_yscale("log")
        ax.set_xlabel(r"$n_x = n_y$ (cells)")
        ax.set_ylabel(r"$|\mathcal{S}|$ (states)")
        ax.set_title(r"Fig. 4: state-set size (Eq. 18)")
        ax.legend(loc="upper left")
    return finish(fig, path)


def beta_figure(t: ArrayLike, beta_derivs: ArrayLike, dt: float, *,
                path: Path | str | None = None) -> Figure:
    """Fig. 5: the minimum-snap blend ``β`` and its time derivatives against ``t``.

    Parameters
    ----------
    t : ndarray, shape (N,)
        Time, seconds, increasing.
    beta_derivs : ndarray, shape (4, N) or (5, N)
        Rows ``β, β̇, β̈, β⃛`` and optionally ``β⁗`` (units 1, 1/s, ..., 1/s⁴) of the
        rest-to-rest solution (Appendix; ``β(s) = 35s⁴ − 84s⁵ + 70s⁶ − 20s⁷``).
    dt : float
        Segment duration ``Δt``, seconds; segment boundaries ``t_0 + jΔt`` inside the
        time span are marked by dotted vertical lines.
    path : path-like, optional
        Where to save the PNG.

    Returns
    -------
    Figure
        One axes per row of ``beta_derivs``, sharing the time axis.
    """
    tt = as_array(t, "t", ndim=1)
    b = as_array(beta_derivs, "beta_derivs", ndim=2)
    if b.shape[0] not in (4, 5) or b.shape[1] != tt.size:
        raise ReportError(f"beta_derivs must have shape (4 or 5, {tt.size}), got {b.shape}")
    if tt.size < 2 or np.any(np.diff(tt) <= 0):
        raise ReportError("t must hold at least two strictly increasing times")
    if not (np.isfinite(dt) and dt > 0):
        raise ReportError(f"dt must be a positive number of seconds, got {dt!r}")
    n_seg = int(np.floor((tt[-1] - tt[0]) / dt + 1e-9))
    bounds = tt[0] + dt * np.arange(1, n_seg + 1)
    bounds = bounds[bounds < tt[-1] - 1e-9 * dt]
    with style():
        fig, axes = new_figure(b.shape[0], 1, width=5.0, height=1.35 * b.shape[0] + 0.6,
                               sharex=True)
        for i in range(b.shape[0]):
            ax = axes[i, 0]
            ax.plot(tt, b[i], color=CANDIDATE_COLOURS[i % len(CANDIDATE_COLOURS)])
            for x in bounds:
                ax.axvline(x, color="grey", lw=0.8, ls=":", label="_segment")
            ax.set_ylabel(BETA_LABELS[i])
        axes[-1, 0].set_xlabel("t (s)")
        axes[-1, 0].set_xlim(tt[0], tt[-1])
        axes[0, 0].set_title(rf"Fig. 5: $\beta$ and its derivatives, $\Delta t$ = {dt:g} s")
    return finish(fig, path)


def intention_figure(k: ArrayLike, probabilities: Sequence[tuple[str, Sequence[str], ArrayLike]],
                     *, colours: Sequence[str] | None = None,
                     path: Path | str | None = None) -> Figure:
    """Fig. 9: each human's intention probabilities ``Pr(p'|p)`` (Eq. 17) against ``k``.

    Parameters
    ----------
    k : ndarray, shape (T,)
        Discrete time steps.
    probabilities : list of (str, list of str, ndarray of shape (T, n_c))
        Per human: its name, the names of its ``n_c`` candidate next workstations and
        the probability of each candidate at each step (rows in ``[0, 1]``).
    colours : list of str, optional
        Each human's colour (``report._style.human_colour``): the subplot's title and
        frame are drawn in it, as the human is in the other figures.
    path : path-like, optional
        Where to save the PNG.

    Returns
    -------
    Figure
        One axes per human, with one line per candidate workstation.
    """
    kk = as_array(k, "k", ndim=1)
    if not probabilities:
        raise ReportError("probabilities must list at least one human")
    checked = []
    for i, (name, cands, pr) in enumerate(probabilities):
        cands = [str(c) for c in cands]
        p = as_array(pr, f"probabilities[{i}] ({name})", ndim=2, shape=(kk.size, len(cands)))
        if np.any(p < -1e-9) or np.any(p > 1 + 1e-9):
            raise ReportError(f"probabilities[{i}] ({name}) must lie in [0, 1]")
        checked.append((str(name), cands, p))
    n = len(checked)
    ncols = min(n, 3)
    nrows = -(-n // ncols)
    with style():
        fig, axes = new_figure(nrows, ncols, width=3.4 * ncols, height=2.5 * nrows + 0.3)
        shown = figure_labels([name for name, _, _ in checked])
        for i, (_, cands, p) in enumerate(checked):
            ax = axes[i // ncols, i % ncols]
            for j, c in enumerate(cands):
                ax.plot(kk, p[:, j], color=CANDIDATE_COLOURS[j % len(CANDIDATE_COLOURS)],
                        marker=".", ms=3, label=ws_label(c))
            ax.set_ylim(-0.03, 1.03)
            ax.set_xlabel("k (step)")
            ax.set_ylabel(r"$\Pr(p'\,|\,p)$")
            title = ax.set_title(f"({chr(ord('a') + i)}) {shown[i]}" if i < 26
                                 else shown[i])
            if colours is not None and i < len(colours):
                title.set_color(colours[i])
                for spine in ax.spines.values():
                    spine.set_edgecolor(colours[i])
                    spine.set_linewidth(1.4)
            ax.legend(loc="best")
        for j in range(n, nrows * ncols):
            axes[j // ncols, j % ncols].set_visible(False)
        fig.suptitle("Fig. 9: intention prediction (Eq. 17)")
    return finish(fig, path)


def actions_figure(k: ArrayLike, actions: ArrayLike, *,
                   path: Path | str | None = None) -> Figure:
    """Fig. 10: the UAS's optimal action number (1..9, Eq. 19) against ``k``.

    Parameters
    ----------
    k : ndarray, shape (T,)
        Discrete time steps.
    actions : ndarray of int, shape (T,)
        0-based indices into :data:`uascollab.workplace.ACTIONS`; drawn as the paper's
        numbers ``1..9`` with the names ``E, NE, ..., O`` as tick labels.
    path : path-like, optional
        Where to save the PNG.

    Returns
    -------
    Figure
        One axes with one stepped line (markers at each step).
    """
    kk = as_array(k, "k", ndim=1)
    a = np.asarray(actions)
    if a.ndim != 1 or a.size != kk.size:
        raise ReportError(f"actions must have shape ({kk.size},), got {a.shape}")
    if a.size and (not np.issubdtype(a.dtype, np.integer) or a.min() < 0
                   or a.max() >= len(ACTIONS)):
        raise ReportError(f"actions must be integers in 0..{len(ACTIONS) - 1}")
    with style():
        fig, axes = new_figure(1, 1, width=5.5, height=3.2)
        ax = axes[0, 0]
        ax.plot(kk, a.astype(np.int64) + 1, drawstyle="steps-post", marker="o", ms=3.5,
                color=UAS_COLOUR)
        ax.set_yticks(np.arange(1, len(ACTIONS) + 1))
        ax.set_yticklabels([f"{i + 1} {n}" for i, n in enumerate(ACTIONS)])
        ax.set_ylim(0.5, len(ACTIONS) + 0.5)
        ax.set_xlabel("k (step)")
        ax.set_ylabel("action (Eq. 19)")
        ax.set_title("Fig. 10: optimal UAS actions")
    return finish(fig, path)


def xy_tracking_figure(t: ArrayLike, r: ArrayLike, r_d: ArrayLike, *,
                       path: Path | str | None = None) -> Figure:
    """Fig. 12: the UAS's ``x`` and ``y`` against ``t``, desired (dashed) and actual; and
    its altitude ``z`` with the floor.

    The paper's Fig. 12 has ``x`` and ``y``; the third panel shows what they cannot: a
    flight that sinks below the floor (``z < 0``, the ``ground_contact`` of
    :func:`uascollab.sim.outcome.flight_status`) is seen crossing the red dotted line.

    Parameters
    ----------
    t : ndarray, shape (N,)
        Time, seconds.
    r : ndarray, shape (N, 3)
        Actual position, metres.
    r_d : ndarray, shape (N, 3)
        Desired position (minimum-snap reference), metres.
    path : path-like, optional
        Where to save the PNG.

    Returns
    -------
    Figure
        Three axes (x, y, z), each with a dashed desired line and a solid actual line;
        the z axis also has the floor ``z = 0`` (dotted).
    """
    tt = as_array(t, "t", ndim=1)
    rr = as_array(r, "r", ndim=2, shape=(tt.size, 3))
    rd = as_array(r_d, "r_d", ndim=2, shape=(tt.size, 3))
    with style():
        fig, axes = new_figure(3, 1, width=5.5, height=6.2, sharex=True)
        for i, comp in enumerate(("x", "y", "z")):
            ax = axes[i, 0]
            ax.plot(tt, rd[:, i], ls="--", color="black", label=f"desired ${comp}_d$")
            ax.plot(tt, rr[:, i], color=UAS_COLOUR, label=f"actual ${comp}$")
            ax.set_ylabel(f"{comp} (m)")
        axes[2, 0].axhline(0.0, ls=":", color="red", label="floor ($z = 0$)")
        for i in range(3):
            axes[i, 0].legend(loc="best")
        axes[2, 0].set_xlabel("t (s)")
        axes[0, 0].set_title("Fig. 12: UAS position, desired and actual")
    return finish(fig, path)


def separation_figure(t_steps: ArrayLike, human_separation: ArrayLike,
                      collision_distance: float, *, names: Sequence[str] | None = None,
                      t_ticks: ArrayLike | None = None, separation_ticks: ArrayLike | None = None,
                      path: Path | str | None = None) -> Figure:
    """UAS-to-human separation over time, with the collision distance drawn.

    Parameters
    ----------
    t_steps : ndarray, shape (T,)
        Times of the discrete steps, seconds.
    human_separation : ndarray, shape (T, n_h)
        Distance from the UAS's cell to each human's cell at each step, metres; one line
        per human in their colour (:func:`~uascollab.report._style.human_colour`).
    collision_distance : float
        Metres, drawn as a red dashed line (the ``sweep-report`` default is 0.5 m).
    names : list of str, optional
        The humans' names (legend), default ``human 1..n_h``.
    t_ticks, separation_ticks : ndarray, shape (N,), optional
        Control-tick times (s) and the distance to the nearest human along the flown
        trajectory (m), drawn as a thin black line.
    path : path-like, optional
        Where to save the PNG.

    Returns
    -------
    Figure
        One axes; line labels are the human names, ``"nearest human, flown"`` and
        ``"collision distance"``.
    """
    from uascollab.report._style import human_colour

    ts = as_array(t_steps, "t_steps", ndim=1)
    sep = as_array(human_separation, "human_separation", ndim=2, shape=(ts.size, None))
    if not collision_distance > 0:
        raise ReportError(f"collision_distance must be > 0 m, got {collision_distance!r}")
    labels = list(names) if names is not None else [f"human {i + 1}" for i in range(sep.shape[1])]
    if len(labels) != sep.shape[1]:
        raise ReportError(f"names has {len(labels)} entries for {sep.shape[1]} humans")
    with style():
        fig, axes = new_figure(1, 1, width=6.0, height=3.4)
        ax = axes[0, 0]
        for i, label in enumerate(figure_labels(labels)):
            ax.plot(ts, sep[:, i], color=human_colour(i), marker="o", ms=2.5, lw=1.1,
                    label=label)
        if t_ticks is not None and separation_ticks is not None:
            tt = as_array(t_ticks, "t_ticks", ndim=1)
            st = np.asarray(separation_ticks, dtype=float)
            if st.shape != tt.shape:
                raise ReportError(f"separation_ticks must have shape {tt.shape}, got {st.shape}")
            ax.plot(tt, st, color="black", lw=0.8, label="nearest human, flown")
        ax.axhline(collision_distance, color="#d62728", ls="--", lw=1.2,
                   label=f"collision distance {collision_distance:g} m")
        ax.set_ylim(bottom=0.0)
        ax.set_xlabel("t (s)")
        ax.set_ylabel("separation (m)")
        ax.set_title("UAS-human separation over time")
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7)
    return finish(fig, path)
