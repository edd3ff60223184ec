"""uascollab.control."""
