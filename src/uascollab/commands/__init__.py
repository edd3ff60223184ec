"""Sub-commands of the ``uascollab`` command line, one module per command group.

Each module defines ``register(subparsers)``; :mod:`uascollab.cli` imports them.
"""
