"""``uascollab bench perception``: online perception update and heat map vs loop baselines."""

from uascollab.perception.benchmark import add_arguments, main

__all__ = ["add_arguments", "main"]
