"""Sweep throughput: plain loop vs local pool (1, 2 workers) vs 2-worker Dask LocalCluster.

Thin wrapper over :mod:`uascollab.bench.sweep` (also ``uascollab bench sweep``).
"""

from __future__ import annotations

import argparse
import sys

from uascollab.bench.sweep import add_arguments, main

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    add_arguments(parser)
    sys.exit(main(parser.parse_args()))
