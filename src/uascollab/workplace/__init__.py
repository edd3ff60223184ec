"""uascollab.workplace."""
