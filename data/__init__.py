"""Datasets shipped with twitchfit (installed as the package ``twitchfit.data``)."""
