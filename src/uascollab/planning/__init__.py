"""uascollab.planning."""
