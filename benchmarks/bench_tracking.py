"""Thin script over :mod:`uascollab.bench.tracking` (same as ``uascollab bench tracking``)."""

from __future__ import annotations

import argparse
import sys

from uascollab.bench import tracking


def _main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="bench_tracking", description=tracking.__doc__)
    tracking.add_arguments(parser)
    return tracking.main(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(_main())
