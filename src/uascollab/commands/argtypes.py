"""argparse value types shared by the sub-commands (a bad value exits 2 with a message)."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable


def int_at_least(minimum: int, text: str) -> int:
    """``text`` as an integer >= ``minimum``, else :class:`argparse.ArgumentTypeError`."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if value < minimum:
        raise argparse.ArgumentTypeError(f"expected an integer >= {minimum}, got {value}")
    return value


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    return int_at_least(1, text)


def non_negative_int(text: str) -> int:
    """argparse type: an integer >= 0."""
    return int_at_least(0, text)


def bounded_int(minimum: int, maximum: int) -> Callable[[str], int]:
    """argparse type factory: an integer in ``[minimum, maximum]``."""

    def parse(text: str) -> int:
        value = int_at_least(minimum, text)
        if value > maximum:
            raise argparse.ArgumentTypeError(f"expected an integer <= {maximum}, got {value}")
        return value

    parse.__name__ = f"int in [{minimum}, {maximum}]"
    return parse


def positive_float(text: str) -> float:
    """argparse type: a finite number > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, got {text!r}")
    return value


def frame_rate(text: str) -> float:
    """argparse type: a recording's frame rate, frames/s, in
    :data:`~uascollab.humans.recordings.FPS_RANGE`."""
    from uascollab.humans.recordings import FPS_RANGE

    value = positive_float(text)
    if not FPS_RANGE[0] <= value <= FPS_RANGE[1]:
        raise argparse.ArgumentTypeError(
            f"expected a frame rate in {FPS_RANGE[0]:g}..{FPS_RANGE[1]:g} frames/s, got {text!r}")
    return value
