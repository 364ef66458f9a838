"""Model comparison: fits of the same data ranked by PSIS-LOO, with AIC and BIC beside.

:func:`compare_results` reads result folders (:mod:`.fits`: each folder's summary and, from
``posterior.nc``, the pointwise log-likelihood, the data and the mean prediction; fits of different
data are refused) and ranks them (:mod:`.ranking`: ``arviz.loo`` and ``arviz.compare``); the
result is a :class:`ModelComparison` whose :meth:`~ModelComparison.summary` is a plain-JSON list of
rows, best first. :mod:`.text` formats it as a table, :mod:`.figure` draws the fits over the data.
Used by ``twitchfit compare`` and by the reports (:mod:`twitchfit.results.report.comparison`).
"""
from __future__ import annotations

from .fits import ComparedFit, check_same_data, data_key, load_fit, load_fits
from .ranking import (
    PARETO_K_THRESHOLD,
    ComparisonRow,
    ModelComparison,
    compare_results,
    information_criteria,
    rank_fits,
)

__all__ = ["PARETO_K_THRESHOLD", "ComparedFit", "ComparisonRow", "ModelComparison",
           "check_same_data", "compare_results", "data_key", "information_criteria", "load_fit",
           "load_fits", "rank_fits"]
