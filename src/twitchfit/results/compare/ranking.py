"""Fits of the same data ranked by PSIS-LOO (ArviZ), with AIC and BIC of their least-squares
stage beside.

PSIS-LOO. Each fit's pointwise log-likelihood (``posterior.nc``; the terms follow its noise
model, so fits with white, AR(1) or AR(p) noise compare: every term is a density of the same data
point, for AR noise conditional on the samples before it) gives ``arviz.loo`` its expected log
pointwise predictive density ``elpd_loo`` with standard error, the effective number of parameters
``p_loo`` and the Pareto shape ``k`` of every point; ``arviz.compare`` ranks the fits, gives each
its difference in elpd to the best with the standard error of that difference (paired over the
data points) and stacking weights. The relative efficiency of the draws comes from the varied
parameters at the draws of the log-likelihood (``posterior.nc`` thins those). A point with ``k >
0.7`` makes the estimate unreliable there (Vehtari, Gelman & Gabry 2017): their number is reported
per fit (a point whose log-likelihood is the same in every draw counts as k = 0: its
leave-one-out density is exact). For AR noise the terms are conditional densities, so "leave one
out" holds the sample's predecessors as data: an approximation of leave-future-out that ranks
noise and signal models fairly but is not exact cross-validation of a time series.

AIC and BIC. From the least-squares stage's full log-likelihood ``log L`` (at the optimum, under the
noise model; ``least_squares.log_likelihood`` of the summary), ``k`` the varied parameters
(``least_squares.n_varied``: model, nuisance and noise parameters, the noise level included) and
``n`` the data points: ``AIC = 2 k - 2 log L``, ``BIC = k log(n) - 2 log L``. Lower is better.
Fixed AR(p) coefficients (estimated from the pre-stimulus segment, not from the fitted points) are
not counted. A summary written before ``log_likelihood`` was recorded gives None.

Fits without a posterior rank after those with one, by AIC.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from ...files import finite_or_none
from .fits import data_sha256, load_fits

#: A Pareto k above this marks a point whose PSIS estimate is unreliable.
PARETO_K_THRESHOLD = 0.7
#: A point whose pointwise log-likelihood varies less than this over the draws is predicted exactly
#: by every draw: its Pareto k counts as 0 (ArviZ reports inf for constant weights).
CONSTANT_SPREAD = 1e-9


def information_criteria(log_likelihood, n_parameters, n_data) -> tuple:
    """AIC and BIC from a maximised log-likelihood.

    Parameters
    ----------
    log_likelihood : float or None
        The log-likelihood at the optimum (natural log).
    n_parameters : int or None
        Number of fitted parameters ``k``.
    n_data : int or None
        Number of data points ``n``.

    Returns
    -------
    (float or None, float or None)
        ``2 k - 2 log L`` and ``k log(n) - 2 log L``; None where an input is missing.
    """
    if log_likelihood is None or n_parameters is None or not n_data:
        return None, None
    return (2.0 * n_parameters - 2.0 * log_likelihood,
            n_parameters * math.log(n_data) - 2.0 * log_likelihood)


@dataclass(frozen=True)
class ComparisonRow:
    """One fit of a comparison.

    Attributes
    ----------
    rank : int
        1 for the best (highest elpd_loo).
    result : str
        The result folder.
    name, model : str
        The fit's name and model.
    noise : tuple of str
        Per trace target, its noise model (``white``, ``ar1``, ``ar``); empty for times-only
        fits.
    status : str
        The fit's status.
    n_data, n_parameters : int
        Data points and varied parameters.
    elpd_loo, elpd_loo_se, p_loo : float or None
        PSIS-LOO expected log pointwise predictive density (natural log), its standard error and
        the effective number of parameters; None without a posterior.
    elpd_diff, elpd_diff_se : float or None
        The best fit's elpd_loo minus this one's (0 for the best) and its standard error.
    weight : float or None
        Stacking weight (``arviz.compare``).
    pareto_k_max : float or None
        Largest Pareto k.
    n_pareto_k_high : int or None
        Points with Pareto k above :data:`PARETO_K_THRESHOLD`.
    n_draws : int or None
        Posterior draws of the pointwise log-likelihood.
    log_likelihood, aic, bic : float or None
        Least-squares stage: its log-likelihood and :func:`information_criteria`.
    """

    rank: int
    result: str
    name: str
    model: str
    noise: tuple
    status: str
    n_data: int
    n_parameters: int | None
    elpd_loo: float | None
    elpd_loo_se: float | None
    p_loo: float | None
    elpd_diff: float | None
    elpd_diff_se: float | None
    weight: float | None
    pareto_k_max: float | None
    n_pareto_k_high: int | None
    n_draws: int | None
    log_likelihood: float | None
    aic: float | None
    bic: float | None

    def summary(self) -> dict:
        """Plain-JSON form (non-finite numbers as None)."""
        out = {}
        for name in self.__dataclass_fields__:
            value = getattr(self, name)
            out[name] = list(value) if isinstance(value, tuple) else (
                finite_or_none(value) if isinstance(value, float) else value)
        return out


@dataclass(frozen=True)
class ModelComparison:
    """Fits of the same data, best first.

    Attributes
    ----------
    rows : tuple of ComparisonRow
        Best first.
    data_sha256 : str or None
        The combined data hash the fits share.
    n_data : int
        Data points.
    """

    rows: tuple
    data_sha256: str | None
    n_data: int

    def summary(self) -> list:
        """Plain JSON: the rows, best first."""
        return [row.summary() for row in self.rows]


def _loo(fit):
    """``arviz.loo`` of one fit's pointwise log-likelihood (all targets as one variable)."""
    from ..posterior import _arviz

    az = _arviz()
    chains, draws, n = fit.log_likelihood.shape
    coords = {"chain": np.arange(chains), "draw": np.arange(draws),
              "observation": np.arange(n)}
    with warnings.catch_warnings():
        # many walkers and few kept draws are normal for emcee (ArviZ suspects swapped axes); high
        # Pareto k: counted and reported, not warned of
        warnings.simplefilter("ignore")
        log_likelihood = az.dict_to_dataset({"data": fit.log_likelihood}, coords=coords,
                                            dims={"data": ["observation"]})
        posterior = az.dict_to_dataset(fit.parameters, coords=coords)
        return az.loo(az.InferenceData(posterior=posterior, log_likelihood=log_likelihood),
                      pointwise=True)


def _noise(summary) -> tuple:
    return tuple((target.get("noise") or {}).get("model", "white") for target in summary.targets
                 if target.get("kind") == "trace")


def rank_fits(fits) -> ModelComparison:
    """Rank loaded fits of the same data (:func:`.fits.load_fits`); see the module docstring."""
    from ..posterior import _arviz

    loo = {fit.label: _loo(fit) for fit in fits if fit.log_likelihood is not None}
    table = None
    if loo:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            table = _arviz().compare(loo, ic="loo")
    order = list(table.index) if table is not None else []

    def criteria(fit):
        least = fit.summary.least_squares
        return information_criteria(least.get("log_likelihood"), least.get("n_varied"),
                                    least.get("n_data"))

    rest = sorted((fit for fit in fits if fit.label not in loo),
                  key=lambda fit: (criteria(fit)[0] is None, criteria(fit)[0] or 0.0))
    by_label = {fit.label: fit for fit in fits}
    rows = []
    for rank, fit in enumerate([by_label[label] for label in order] + rest, start=1):
        least = fit.summary.least_squares
        aic, bic = criteria(fit)
        entry = {key: None for key in ("elpd_loo", "elpd_loo_se", "p_loo", "elpd_diff",
                                       "elpd_diff_se", "weight", "pareto_k_max",
                                       "n_pareto_k_high", "n_draws")}
        if fit.label in loo:
            result, line = loo[fit.label], table.loc[fit.label]
            k = np.asarray(result.pareto_k, dtype=float).copy()
            # A point whose log-likelihood is the same in every draw (a trace sample before the
            # model's fixed onset, with a fixed noise level) has its leave-one-out density
            # exactly; ArviZ's Pareto fit of its constant weights says k = inf.
            constant = np.ptp(fit.log_likelihood.reshape(-1, k.size), axis=0) <= CONSTANT_SPREAD
            k[constant] = 0.0
            entry.update(elpd_loo=float(result.elpd_loo), elpd_loo_se=float(result.se),
                         p_loo=float(result.p_loo), elpd_diff=float(line["elpd_diff"]),
                         elpd_diff_se=float(line["dse"]), weight=float(line["weight"]),
                         pareto_k_max=float(np.max(k)),
                         n_pareto_k_high=int(np.sum(k > PARETO_K_THRESHOLD)),
                         n_draws=int(result.n_samples))
        rows.append(ComparisonRow(
            rank=rank, result=fit.label, name=fit.summary.name, model=fit.summary.model,
            noise=_noise(fit.summary), status=fit.summary.status, n_data=fit.n_data,
            n_parameters=least.get("n_varied"), log_likelihood=least.get("log_likelihood"),
            aic=aic, bic=bic, **entry))
    return ModelComparison(tuple(rows), data_sha256(fits[0].summary), fits[0].n_data)


def compare_results(folders) -> ModelComparison:
    """Rank the fits in ``folders`` (result folders of the same data) by PSIS-LOO.

    Parameters
    ----------
    folders : sequence of path
        At least two result folders.

    Returns
    -------
    ModelComparison

    Raises
    ------
    DataError
        If a folder is not a result folder, is given twice, its ``posterior.nc`` cannot be read,
        or the fits are of different data (:func:`.fits.load_fits`).
    """
    return rank_fits(load_fits(folders))
