"""uascollab.humans."""
