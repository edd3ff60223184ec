"""uascollab.scenario."""
