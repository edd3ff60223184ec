"""Planner replan benchmark; thin script over :mod:`uascollab.bench.planner`.

Run ``python benchmarks/bench_planner.py [--json] [--sizes 50x50x50 ...] [--repeats N]``
(the same as ``uascollab bench planner``).
"""

import argparse

from uascollab.bench.planner import add_arguments, main

if __name__ == "__main__":
    parser = argparse.ArgumentParser(prog="bench_planner", description=__doc__)
    add_arguments(parser)
    raise SystemExit(main(parser.parse_args()))
