"""Draws from the prior a fit's posterior uses: the product of the parameters' priors restricted to
the bounds and the order constraint (or a hierarchical prior a problem draws itself,
:meth:`twitchfit.fit.pooling.PooledProblem.draw_prior`).

Each parameter is drawn from its own prior; candidates outside the bounds or the order constraint
are rejected, which gives exactly the product prior restricted to the allowed region. Used by
simulation-based calibration (:mod:`twitchfit.fit.calibration`) and for the ``prior`` group of
``posterior.nc`` (:mod:`twitchfit.results.posterior`).
"""
from __future__ import annotations

import numpy as np

from ..errors import SpecError

#: Attempts per parameter draw before the prior restricted to bounds and constraints is called
#: empty.
MAX_PRIOR_TRIES = 100000
#: Candidates drawn at once.
_BATCH = 256


#: The streams of random numbers a fit derives from its mcmc seed, one each so that none repeats
#: another: posterior.nc's prior group and posterior predictive, and the prior predictive checks.
PRIOR_GROUP_STREAM = 1
PREDICTIVE_GROUP_STREAM = 2
PRIOR_CHECK_STREAM = 0x7072696F72  # "prior" in ASCII


def seeded_generator(seed: int, stream: int) -> np.random.Generator:
    """The random generator of one stream derived from a fit's mcmc seed."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(stream)]))


def draw_from_prior(problem, rng, max_tries: int = MAX_PRIOR_TRIES) -> np.ndarray:
    """One draw of the varied parameters from the prior the posterior uses.

    Parameters
    ----------
    problem : twitchfit.fit.problem.Problem
    rng : numpy.random.Generator
    max_tries : int
        Largest number of candidate draws.

    Returns
    -------
    ndarray, shape (ndim,)
        Natural values (rates 1/ms), in the order of ``problem.varied_names``.

    Raises
    ------
    SpecError
        If no candidate falls in the allowed region (the region has almost no prior mass).
    """
    for _ in range(max(1, max_tries // _BATCH)):
        candidates = _candidates(problem, rng)
        good = np.flatnonzero(problem.inside(candidates))
        if good.size:
            return candidates[good[0]]
    raise _empty(max_tries)


def draws_from_prior(problem, rng, n: int, max_tries: int = MAX_PRIOR_TRIES) -> np.ndarray:
    """``n`` independent draws from the prior the posterior uses (every accepted candidate is kept).

    Parameters
    ----------
    problem : twitchfit.fit.problem.Problem
    rng : numpy.random.Generator
    n : int
        Number of draws.
    max_tries : int
        Largest number of candidate draws per accepted draw.

    Returns
    -------
    ndarray, shape (n, ndim)
        Natural values (rates 1/ms), columns in the order of ``problem.varied_names``.

    Raises
    ------
    SpecError
        If the allowed region has (nearly) no prior mass.
    """
    accepted = []
    count = 0
    for _ in range(max(1, (max_tries * n) // _BATCH)):
        candidates = _candidates(problem, rng)
        good = candidates[problem.inside(candidates)]
        accepted.append(good)
        count += good.shape[0]
        if count >= n:
            return np.concatenate(accepted)[:n]
    raise _empty(max_tries)


def _candidates(problem, rng) -> np.ndarray:
    """A batch of candidates, each parameter from its own prior, shape (_BATCH, ndim); a problem
    whose prior is not a product (centred partial pooling) draws them with its ``draw_prior``."""
    draw = getattr(problem, "draw_prior", None)
    if draw is not None:
        return draw(rng, _BATCH)
    return np.stack([parameter.prior.sample(rng, size=_BATCH) for parameter in problem.varied],
                    axis=1)


def _empty(max_tries: int) -> SpecError:
    return SpecError(f"no draw from the priors in {max_tries} falls inside the bounds and the "
                     "order constraint: the prior restricted to them is (nearly) empty",
                     field="parameters", value=None)
