"""uascollab.vehicle."""
