"""uascollab.sweep."""
