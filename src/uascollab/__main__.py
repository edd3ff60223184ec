"""``python -m uascollab``: the same command line as the ``uascollab`` script."""

import sys

from uascollab.cli import console_main

if __name__ == "__main__":
    sys.exit(console_main())
