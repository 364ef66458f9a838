"""Predictive checks of features targets: is each target value where the fitted model (posterior
predictive) and the model before the data (prior predictive) expect it?

For a target quantity ``y`` (t_c, t_half or f_peak) with spread ``s``, the predictive distribution
is that of ``q + e``: ``q`` the derived quantity of a draw (posterior draws, or draws from the prior
the posterior uses, :func:`twitchfit.fit.prior_draws.draws_from_prior`) and ``e`` Gaussian noise of
sd ``s``, the target's own noise model. The noise is integrated exactly: the predictive
distribution function at ``y`` is the mean over the draws of ``Phi((y - q) / s)``, so the only
random numbers are the prior draws, taken from a generator seeded by the spec's mcmc seed (the
result is reproducible byte for byte).

- **Posterior predictive** (:func:`posterior_predictive_checks`): fails when
  ``|z| > POSTERIOR_Z_LIMIT`` (``z`` the target's distance from the predictive mean in predictive
  sds) or the two-sided tail probability is below :data:`TAIL_PROBABILITY_LIMIT`: the fitted
  model does not reproduce its own target.
- **Prior predictive** (:func:`prior_predictive_checks`): fails when the two-sided tail
  probability is below :data:`TAIL_PROBABILITY_LIMIT`: the prior and the data disagree, and the
  posterior is a compromise between them (a prior-data conflict; Evans & Moshonov 2006).
"""
from __future__ import annotations

import math

import numpy as np

from ..errors import SpecError
from ..results.summary import CheckResult
from .heterogeneity import HETEROGENEITY, total_spreads
from .prior_draws import PRIOR_CHECK_STREAM, draws_from_prior, seeded_generator

#: A target further than this many predictive sds from its posterior predictive mean fails.
POSTERIOR_Z_LIMIT = 2.5
#: A two-sided predictive tail probability below this fails (posterior and prior predictive).
TAIL_PROBABILITY_LIMIT = 0.01
#: Draws from the prior behind the prior predictive check.
PRIOR_DRAWS = 4000


def _quantities(target) -> list[tuple[str, float, float]]:
    """(name, value, spread) of each quantity a features target states."""
    names = ("t_c", "t_half", "f_peak")
    return list(zip(names, (float(v) for v in target.values()),
                    (float(s) for s in target.spreads())))


def predictive_position(draws, value: float, spread: float) -> dict:
    """Where ``value`` lies in the distribution of ``draws + N(0, spread^2)``.

    Parameters
    ----------
    draws : array_like
        Draws of the predicted quantity; non-finite ones are left out (and counted).
    value : float
        The observed (target) value.
    spread : float or array_like
        Sd of the Gaussian noise of the observation (> 0): one for all draws, or one per draw
        (with between-study heterogeneity, :mod:`twitchfit.fit.heterogeneity`).

    Returns
    -------
    dict
        ``z`` (distance from the predictive mean in predictive sds), ``tail_probability``
        (two-sided: twice the smaller of the predictive probabilities below and above ``value``),
        ``cdf``, ``mean``, ``sd``, ``n_draws`` and ``n_non_finite``. Without finite draws every
        number is None.
    """
    from scipy.special import ndtr

    draws = np.ravel(np.asarray(draws, dtype=float))
    keep = np.isfinite(draws)
    finite = draws[keep]
    spread, noise_variance = _per_draw(spread, draws.shape, keep)
    out = {"n_draws": int(finite.size), "n_non_finite": int(draws.size - finite.size)}
    if finite.size == 0:
        return {**out, "z": None, "tail_probability": None, "cdf": None, "mean": None, "sd": None}
    mean = float(np.mean(finite))
    sd = math.sqrt(float(np.var(finite)) + noise_variance)
    cdf = float(np.mean(ndtr((value - finite) / spread)))
    tail = min(1.0, 2.0 * min(cdf, 1.0 - cdf))
    return {**out, "z": (value - mean) / sd, "tail_probability": tail, "cdf": cdf, "mean": mean,
            "sd": sd}


def _per_draw(spread, shape, keep):
    """``spread`` (a float, or one sd per draw) at the finite draws ``keep``, and the mean noise
    variance (``spread^2`` itself for a float, so that a fixed spread gives the numbers it always
    gave)."""
    if np.ndim(spread) == 0:
        spread = float(spread)
        return spread, spread * spread
    spread = np.ravel(np.broadcast_to(np.asarray(spread, dtype=float), shape))[keep]
    return spread, float(np.mean(spread * spread)) if spread.size else math.nan


def predictive_quantiles(draws, spread: float, probabilities=(0.05, 0.5, 0.95)) -> np.ndarray:
    """Quantiles of the predictive distribution of ``draws + N(0, spread^2)``, exactly.

    The distribution function is the mean over the draws of ``Phi((y - q) / spread)`` (as in
    :func:`predictive_position`); each quantile is its root, found by bracketed root finding, so
    no random numbers are involved.

    Parameters
    ----------
    draws : array_like
        Draws of the predicted quantity (e.g. posterior draws of t_c, ms); non-finite ones are left
        out.
    spread : float or array_like
        Sd of the observation noise (> 0), in the unit of the draws: one, or one per draw.
    probabilities : sequence of float
        Probabilities in (0, 1).

    Returns
    -------
    ndarray, shape (len(probabilities),)
        The quantiles, in the unit of the draws; NaN without finite draws.
    """
    from scipy.optimize import brentq
    from scipy.special import ndtr

    finite = np.ravel(np.asarray(draws, dtype=float))
    keep = np.isfinite(finite)
    finite = finite[keep]
    spread, _ = _per_draw(spread, keep.shape, keep)
    if finite.size == 0:
        return np.full(len(probabilities), np.nan)
    widest = float(np.max(spread))
    low, high = finite.min() - 10.0 * widest, finite.max() + 10.0 * widest

    def quantile(probability):
        return brentq(lambda y: float(np.mean(ndtr((y - finite) / spread))) - probability, low,
                      high, xtol=1e-10 * max(1.0, abs(high)))

    return np.array([quantile(float(probability)) for probability in probabilities])


def _predictive_checks(problem, predicted: dict, name: str, full: dict) -> list[CheckResult]:
    """One check per stated quantity of every features target, from draws of the features
    (``predicted``: one dict of draws per target, :meth:`Problem.features_per_target`); ``full``
    (the draws' full parameter sets, :meth:`Problem.full_parameters`) gives each draw its own
    noise sd where the spec declares between-study heterogeneity (varied or fixed)."""
    h = full.get(HETEROGENEITY)
    out = []
    for target, drawn in zip(problem.features, predicted):
        for quantity, value, spread in _quantities(target):
            if h is not None:
                spread = total_spreads([spread], np.reshape(drawn[quantity], (-1, 1)), h)[:, 0]
            position = predictive_position(drawn[quantity], value, spread)
            subject = f"{target.label}.{quantity}"
            tail, z = position["tail_probability"], position["z"]
            details = {key: position[key] for key in ("z", "mean", "sd", "n_draws", "n_non_finite")}
            if name == "posterior_predictive":
                passed = tail is not None and (abs(z) <= POSTERIOR_Z_LIMIT
                                               and tail >= TAIL_PROBABILITY_LIMIT)
                sentence = _posterior_sentence(subject, value, _typical(spread), position,
                                               passed)
            else:
                passed = tail is not None and tail >= TAIL_PROBABILITY_LIMIT
                sentence = _prior_sentence(subject, value, _typical(spread), position, passed)
            out.append(CheckResult(name, subject, bool(passed), tail, TAIL_PROBABILITY_LIMIT,
                                   sentence, details))
    return out


def _typical(spread) -> float:
    """A spread to quote: itself, or the median of per-draw spreads (non-finite left out)."""
    if np.ndim(spread) == 0:
        return float(spread)
    finite = np.asarray(spread)[np.isfinite(spread)]
    return float(np.median(finite)) if finite.size else math.nan


def _posterior_sentence(subject, value, spread, position, passed) -> str:
    if position["tail_probability"] is None:
        return f"{subject}: no posterior draw predicts a finite value; the check cannot pass"
    where = (f"target {value:.4g} +- {spread:.3g} against the posterior predictive "
             f"{position['mean']:.4g} +- {position['sd']:.3g} (z {position['z']:+.2f}, two-sided "
             f"tail probability {position['tail_probability']:.3g})")
    if passed:
        return f"{subject}: the fitted model reproduces its target: {where}"
    return (f"{subject}: the fitted model does not reproduce its own target: {where}; "
            f"|z| > {POSTERIOR_Z_LIMIT:g} or tail probability < {TAIL_PROBABILITY_LIMIT:g}")


def _prior_sentence(subject, value, spread, position, passed) -> str:
    if position["tail_probability"] is None:
        return f"{subject}: no prior draw predicts a finite value; the check cannot pass"
    where = (f"target {value:.4g} +- {spread:.3g} has two-sided tail probability "
             f"{position['tail_probability']:.3g} in the prior predictive distribution (mean "
             f"{position['mean']:.4g}, sd {position['sd']:.3g})")
    if passed:
        return f"{subject}: the prior allows the target: {where}"
    return (f"{subject}: the prior and the data disagree: {where}, below "
            f"{TAIL_PROBABILITY_LIMIT:g}; the posterior is a compromise between them, so widen or "
            "move the prior if the target is right")


def posterior_predictive_checks(problem, posterior) -> list[CheckResult]:
    """The posterior predictive check of every stated quantity of every features target.

    Parameters
    ----------
    problem : twitchfit.fit.problem.Problem
    posterior : twitchfit.fit.sampling.PosteriorResult or None
        Its ``derived`` draws are used; None (no posterior sampled) gives no checks.

    Returns
    -------
    list of CheckResult
        ``name`` ``posterior_predictive``, ``value`` the two-sided tail probability, ``threshold``
        :data:`TAIL_PROBABILITY_LIMIT`, ``details`` with ``z``.
    """
    if posterior is None or not problem.features:
        return []
    declares_heterogeneity = any(p.name == HETEROGENEITY for p in problem.parameters)
    full = (problem.full_parameters(posterior.flat_samples())
            if problem.multi_condition or declares_heterogeneity else {})
    if not problem.multi_condition:
        predicted = [posterior.derived] * len(problem.features)  # the draws' own features
    else:  # each target at its own condition
        with np.errstate(all="ignore"):
            predicted = problem.features_per_target(full)
    return _predictive_checks(problem, predicted, "posterior_predictive", full)


def prior_predictive_checks(problem, mcmc_seed, n_draws: int = PRIOR_DRAWS) -> list[CheckResult]:
    """The prior-data conflict check of every stated quantity of every features target.

    Parameters
    ----------
    problem : twitchfit.fit.problem.Problem
    mcmc_seed : int
        The spec's mcmc seed; the prior draws come from its stream
        :data:`~twitchfit.fit.prior_draws.PRIOR_CHECK_STREAM`.
    n_draws : int
        Draws from the prior.

    Returns
    -------
    list of CheckResult
        ``name`` ``prior_predictive``, ``value`` the two-sided tail probability, ``threshold``
        :data:`TAIL_PROBABILITY_LIMIT`. Empty without features targets; one failed check
        (subject ``parameters``) where the prior restricted to the bounds and the order constraint
        has (nearly) no mass.
    """
    if not problem.features:
        return []
    rng = seeded_generator(mcmc_seed, PRIOR_CHECK_STREAM)
    try:
        draws = draws_from_prior(problem, rng, n_draws)
    except SpecError as error:
        return [CheckResult("prior_predictive", "parameters", False, None, TAIL_PROBABILITY_LIMIT,
                            f"parameters: the prior predictive distribution cannot be drawn: "
                            f"{error.message}")]
    full = problem.full_parameters(draws)
    with np.errstate(all="ignore"):
        predicted = problem.features_per_target(full)
    predicted = [{key: np.broadcast_to(np.asarray(values, dtype=float), (draws.shape[0],))
                  for key, values in drawn.items()} for drawn in predicted]
    return _predictive_checks(problem, predicted, "prior_predictive", full)
