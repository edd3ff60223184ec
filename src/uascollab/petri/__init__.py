"""uascollab.petri."""
