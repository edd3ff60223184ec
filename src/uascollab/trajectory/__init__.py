"""uascollab.trajectory."""
