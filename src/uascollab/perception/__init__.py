"""uascollab.perception."""
