"""uascollab.sim."""
