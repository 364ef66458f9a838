"""Walker starts drawn from the Gaussian approximation of the posterior at the least-squares fit.

emcee's walkers need a start with a finite posterior. A tiny ball around the optimum
(:func:`twitchfit.fit.sampling.initial_ball`) makes the ensemble spend its first few autocorrelation
times spreading out, and the autocorrelation time estimated from those steps keeps changing, so the
convergence rule (tau stable between checks) is met late. Here the walkers are drawn instead from
``N(u*, H^-1)``, ``u*`` the least-squares optimum in fitting coordinates and ``H`` the curvature of
``-log posterior`` there: for residuals weighted by their spreads that is ``J^T J`` (the
least-squares covariance) plus the priors' curvature and that of the log transform, which is what
makes it a proper Gaussian where the data alone do not determine every direction (two twitch times,
three rates). ``H`` comes from central differences of :meth:`Problem.log_posterior`, all points in
one vectorised call. Draws outside the bounds or the order constraint are drawn again.

Where ``H`` is not positive definite (an optimum on a bound or a constraint, where some of the
differences fall outside) or too few draws land inside, there is no such start and the caller keeps
the small ball.
"""
from __future__ import annotations

import numpy as np

from .problem import Problem

#: Central-difference step in each fitting coordinate, relative to ``max(1, |u|)``.
RELATIVE_STEP = 1e-4
#: Draws per walker before giving up on the Gaussian start.
MAX_DRAWS_PER_WALKER = 50


def posterior_curvature(problem: Problem, centre) -> np.ndarray:
    """The Hessian of ``-log posterior`` at ``centre`` by central differences.

    Parameters
    ----------
    problem : Problem
    centre : ndarray, shape (ndim,)
        Fitting coordinates.

    Returns
    -------
    ndarray, shape (ndim, ndim)
        Symmetric; non-finite entries where a difference point has a zero posterior.
    """
    centre = np.asarray(centre, dtype=float)
    n = centre.size
    h = RELATIVE_STEP * np.maximum(1.0, np.abs(centre))
    eye = np.diag(h)
    points = [centre]
    for i in range(n):
        points += [centre + eye[i], centre - eye[i]]
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    for i, j in pairs:
        points += [centre + eye[i] + eye[j], centre + eye[i] - eye[j],
                   centre - eye[i] + eye[j], centre - eye[i] - eye[j]]
    values = -problem.log_posterior(np.array(points))
    f0 = values[0]
    hessian = np.empty((n, n))
    with np.errstate(invalid="ignore"):  # inf - inf where a point is outside: NaN, as documented
        for i in range(n):
            hessian[i, i] = (values[1 + 2 * i] - 2.0 * f0 + values[2 + 2 * i]) / h[i] ** 2
        for k, (i, j) in enumerate(pairs):
            pp, pm, mp, mm = values[1 + 2 * n + 4 * k: 5 + 2 * n + 4 * k]
            hessian[i, j] = hessian[j, i] = (pp - pm - mp + mm) / (4.0 * h[i] * h[j])
    return hessian


def gaussian_ball(problem: Problem, centre, nwalkers: int, rng) -> np.ndarray | None:
    """Walker starts drawn from ``N(centre, H^-1)`` (see the module docstring), or None.

    Parameters
    ----------
    problem : Problem
    centre : ndarray, shape (ndim,)
        The least-squares optimum, fitting coordinates.
    nwalkers : int
    rng : numpy.random.Generator
        Draws ``standard_normal`` blocks of shape (nwalkers, ndim).

    Returns
    -------
    ndarray, shape (nwalkers, ndim) or None
        Fitting coordinates, each with a finite log posterior; None where ``H`` is not positive
        definite or fewer than ``nwalkers`` of ``MAX_DRAWS_PER_WALKER * nwalkers`` draws are
        inside the bounds and constraints.
    """
    centre = np.asarray(centre, dtype=float)
    hessian = posterior_curvature(problem, centre)
    if not np.all(np.isfinite(hessian)):
        return None
    try:
        # H = L L^T; u = centre + L^-T z has covariance H^-1.
        factor = np.linalg.cholesky(hessian)
    except np.linalg.LinAlgError:
        return None
    starts = []
    for _ in range(MAX_DRAWS_PER_WALKER):
        z = rng.standard_normal((nwalkers, centre.size))
        candidates = centre + np.linalg.solve(factor.T, z.T).T
        good = np.isfinite(problem.log_posterior(candidates))
        starts.extend(candidates[good])
        if len(starts) >= nwalkers:
            return np.array(starts[:nwalkers])
    return None
