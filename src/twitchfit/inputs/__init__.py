"""Reading what a fit is made from: specs, priors, the literature table, recordings."""
