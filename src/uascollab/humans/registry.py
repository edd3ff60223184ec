"""The human-motion registry: a scenario's ``humans[i].motion.model`` -> walkers.

A factory builds the walkers of every human whose motion block names it, at once (a
social-force crowd is one simulation shared by its members)::

    factory(context, specs, rngs) -> list of HumanMotion

``context`` is a :class:`MotionContext` (the grid, the start cells, Δt, a cache shared
by the factories), ``specs`` the humans' motion blocks (one
per human, in scenario order) and ``rngs`` one seeded generator per human. Built in:
``"paper"`` (:class:`~uascollab.humans.PaperWalker`), ``"recorded"``
(:class:`~uascollab.humans.RecordedWalker`) and ``"social_force"``
(:class:`~uascollab.humans.social_force.SocialForceWalkers`). Third parties register
through the entry-point group ``uascollab.human_motions``.

>>> "paper" in human_motion_names()
True
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uascollab.errors import HumanMotionError, UascollabError, short_text
from uascollab.humans.protocol import HumanMotion
from uascollab.registry import Factory, Registry
from uascollab.workplace import Grid


@dataclass
class MotionContext:
    """What a motion factory may need to place its walkers.

    Attributes
    ----------
    grid : Grid
        The workplace.
    starts : list of tuple of int
        Each human's 0-based start cell, in the order of ``specs``.
    dt : float
        Δt, seconds per discrete step.
    cell_size : float
        Metres per cell.
    cache : dict
        Shared between factories of one run (loaded recordings, ...).
    names : list of str
        Each human's name, in the order of ``specs``, for error messages (empty: not
        known).
    """

    grid: Grid
    starts: list[tuple[int, int]]
    dt: float
    cell_size: float = 1.0
    cache: dict[str, Any] = field(default_factory=dict)
    names: list[str] = field(default_factory=list)


def _paper(ctx: MotionContext, specs: Sequence[Any],
           rngs: Sequence[np.random.Generator]) -> list[HumanMotion]:
    from uascollab.humans.paper_walker import PaperWalker

    return [PaperWalker(ctx.grid, rng, distraction=s.distraction, d=s.mns_degree)
            for s, rng in zip(specs, rngs, strict=True)]


def _recorded(ctx: MotionContext, specs: Sequence[Any],
              rngs: Sequence[np.random.Generator]) -> list[HumanMotion]:
    from uascollab.humans.recordings import load_eth_ucy
    from uascollab.humans.replay import RecordedWalker

    out: list[HumanMotion] = []
    for s, start in zip(specs, ctx.starts, strict=True):
        key = f"recording:{s.fps!r}:{s.file}"
        if key not in ctx.cache:
            ctx.cache[key] = load_eth_ucy(s.file, fps=s.fps)
        out.append(RecordedWalker.placed_at(ctx.cache[key], s.pedestrian, ctx.grid, start,
                                            ctx.dt, s.offset))
    return out


def _social_force(ctx: MotionContext, specs: Sequence[Any],
                  rngs: Sequence[np.random.Generator]) -> list[HumanMotion]:
    from uascollab.humans.social_force import SocialForceWalkers, desired_speed

    # One joint simulation (the humans interact), each human at its own speed and spread;
    # the group's generators are spawned from the first human's (as before per-human
    # speeds, so a crowd of equal humans walks as it did).
    crowd = SocialForceWalkers(
        ctx.grid, len(specs), rngs[0], ctx.dt,
        speed=[desired_speed(s.speed, ctx.cell_size, ctx.dt) for s in specs],
        speed_std=[s.speed_std for s in specs],
        names=[f"human {n!r}" for n in ctx.names] or None,
    )
    return [crowd[i] for i in range(len(specs))]


#: Every human motion model by name (entry-point group ``uascollab.human_motions``).
HUMAN_MOTIONS: Registry[Any] = Registry(
    "human motion model", "uascollab.human_motions", error=HumanMotionError
)
HUMAN_MOTIONS.builtin("paper", _paper)
HUMAN_MOTIONS.builtin("recorded", _recorded)
HUMAN_MOTIONS.builtin("social_force", _social_force)


def checked_cell(raw: object, grid: Grid, who: str) -> NDArray[np.int64]:
    """A walker's :meth:`~uascollab.humans.HumanMotion.step` result as a cell, checked.

    Two whole numbers, on the grid and on a free cell; anything else is the walker's
    error, named (a third-party walker's float cell was truncated, one stepping onto an
    obstacle went unnoticed, a wrong shape crashed the loop).

    Parameters
    ----------
    raw : array_like
        What ``step()`` returned.
    grid : Grid
    who : str
        The human and model, for the message.

    Returns
    -------
    ndarray of int64, shape (2,)
        The 0-based cell.

    Raises
    ------
    HumanMotionError
    """
    try:  # numbers only: numpy would read ['1', '2'] or [True, False] as a cell
        kind = np.asarray(raw).dtype.kind
        a = np.asarray(raw, dtype=np.float64) if kind in "iuf" else np.zeros(0)
    except (TypeError, ValueError):
        a = np.zeros(0)
    if a.shape != (2,) or not np.all(np.isfinite(a)) or not np.all(a == np.round(a)):
        raise HumanMotionError(f"{who}: step() returned {short_text(repr(raw), 80)}; a "
                               "cell is two whole numbers, shape (2,)")
    cell = a.astype(np.int64)
    one_based = f"[{cell[0] + 1}, {cell[1] + 1}]"
    if not bool(grid.in_bounds(cell)):
        raise HumanMotionError(f"{who}: step() put the human in cell {one_based}, off the "
                               f"{grid.n_x}x{grid.n_y} grid (1-based)")
    if not bool(grid.is_free(cell)):
        raise HumanMotionError(f"{who}: step() put the human in cell {one_based}, on an "
                               "obstacle (1-based)")
    return cell


def _has(obj: object, name: str) -> bool:
    """Whether ``obj.name`` can be read (a property that raises cannot)."""
    try:
        getattr(obj, name)
    except Exception:
        return False
    return True


def register_human_motion(name: str, factory: Factory, *, replace: bool = False) -> None:
    """Make ``factory(context, specs, rngs)`` available as motion model ``name``."""
    HUMAN_MOTIONS.register(name, factory, replace=replace)


def human_motion_names() -> tuple[str, ...]:
    """The registered human motion model names, built-in first."""
    return HUMAN_MOTIONS.names()


def make_walkers(ctx: MotionContext, specs: Sequence[Any],
                 rngs: Sequence[np.random.Generator]) -> list[HumanMotion]:
    """One walker per motion block, grouping the humans by model name.

    Parameters
    ----------
    ctx : MotionContext
    specs : sequence of motion blocks
        Each has a ``model`` attribute naming a registered factory.
    rngs : sequence of numpy.random.Generator
        One per human.

    Returns
    -------
    list of HumanMotion
        In the order of ``specs``.
    """
    out: list[HumanMotion | None] = [None] * len(specs)
    groups: dict[str, list[int]] = {}
    for i, s in enumerate(specs):
        groups.setdefault(str(s.model), []).append(i)
    for name, idx in groups.items():
        factory = HUMAN_MOTIONS.get(name)
        sub = MotionContext(ctx.grid, [ctx.starts[i] for i in idx], ctx.dt, ctx.cell_size,
                            ctx.cache, [ctx.names[i] for i in idx] if ctx.names else [])
        builtin = name in HUMAN_MOTIONS._builtin
        try:
            walkers = factory(sub, [specs[i] for i in idx], [rngs[i] for i in idx])
        except UascollabError:
            raise
        except Exception as exc:
            if builtin:
                raise
            raise HumanMotionError(  # a plug-in's failure, not uascollab's
                f"motion model {name!r} (registered from outside uascollab) raised "
                f"{type(exc).__name__}: {exc}") from exc
        if not isinstance(walkers, Sequence) or isinstance(walkers, str | bytes):
            raise HumanMotionError(
                f"motion model {name!r} returned {type(walkers).__name__}, not a list of "
                f"walkers (one per human)")
        if len(walkers) != len(idx):
            raise HumanMotionError(
                f"motion model {name!r} built {len(walkers)} walkers for {len(idx)} humans"
            )
        for i, w in zip(idx, walkers, strict=True):
            if not isinstance(w, HumanMotion):
                missing = [a for a in ("start_leg", "step", "arrived")
                           if not _has(w, a)]  # fmt: skip
                raise HumanMotionError(
                    f"motion model {name!r} built {w!r}, which is not a HumanMotion "
                    f"(start_leg, step, arrived): it lacks {', '.join(missing)}"
                    + (" (reading `arrived` raised before start_leg: it must work on a "
                       "new walker)" if "arrived" in missing and hasattr(type(w), "arrived")
                       else "")
                )
            out[i] = w
    return [w for w in out if w is not None]
