"""``python -m uascollab``: the same command line as the ``uascollab`` script."""

import sys

from uascollab.cli import main

if __name__ == "__main__":
    sys.exit(main())
