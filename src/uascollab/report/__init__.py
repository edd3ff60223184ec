"""uascollab.report."""
