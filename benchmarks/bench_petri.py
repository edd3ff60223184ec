"""Petri-net reachability benchmark: ``python benchmarks/bench_petri.py [--json] ...``.

A thin script over :mod:`uascollab.bench.petri` (also ``uascollab bench petri``).
"""

from __future__ import annotations

import argparse
import sys

from uascollab.bench import petri

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    petri.add_arguments(parser)
    sys.exit(petri.main(parser.parse_args()))
