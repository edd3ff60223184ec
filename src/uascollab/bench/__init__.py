"""Benchmarks runnable from the command line as ``uascollab bench NAME``.

Each module has ``add_arguments(parser)`` and ``main(args) -> int`` and measures its
baseline in the same run.
"""
