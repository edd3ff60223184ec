"""Fleet benchmark (see ``uascollab bench fleet --help``)."""

import argparse
import sys

from uascollab.bench.fleet import add_arguments, main

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    add_arguments(parser)
    sys.exit(main(parser.parse_args()))
