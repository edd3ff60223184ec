"""argparse value types shared by the sub-commands (a bad value exits 2 with a message)."""

from __future__ import annotations

import argparse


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
