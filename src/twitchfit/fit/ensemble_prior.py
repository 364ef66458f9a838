"""The log prior of a whole emcee ensemble in one compiled pass.

:meth:`twitchfit.fit.problem.Problem.log_posterior` needs, for every walker, the natural values
from the fitting coordinates, the bounds and order checks, the sum of the priors' log densities and
the log-Jacobian of the log transform. Done one parameter at a time in NumPy that is some twenty
array operations per call, more than the trace likelihood itself costs for 32 walkers. Here the
varied parameters are one table (bounds, coordinate, prior family and constants) and one compiled
loop over walkers and parameters does it all, with the formulas of
:mod:`twitchfit.inputs.priors`, term by term in the same order, so the result equals the NumPy
path's to rounding.

Only the priors of :mod:`twitchfit.inputs.priors` have a compiled form; a problem with another
prior (or with an order constraint on a fixed parameter) has none, and keeps the NumPy path.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from ..inputs.priors import (
    LogNormalPrior,
    LogUniformPrior,
    NormalPrior,
    TruncNormalPrior,
    UniformPrior,
)

#: Prior families of the compiled pass (column ``_KIND`` of the table).
_NONE, _CONSTANT, _LOG_UNIFORM, _NORMAL, _LOG_NORMAL = 0.0, 1.0, 2.0, 3.0, 4.0
#: Columns of the parameter table.
_LOWER, _UPPER, _LOG, _KIND, _CONSTANT_TERM, _CENTRE, _SIGMA = range(7)


def _prior_row(prior) -> tuple[float, float, float, float] | None:
    """``(kind, constant, centre, sigma)`` of a prior, or None if it has no compiled form.

    The exact class is asked for: a subclass may change the density.
    """
    if prior is None:
        return (_NONE, 0.0, 0.0, 1.0)
    kind = type(prior)
    if kind is UniformPrior:
        return (_CONSTANT, prior._log_density, 0.0, 1.0)
    if kind is LogUniformPrior:
        return (_LOG_UNIFORM, math.log(prior._log_width), 0.0, 1.0)
    if kind in (NormalPrior, TruncNormalPrior):
        return (_NORMAL, prior._log_norm, prior.mu, prior.sigma)
    if kind is LogNormalPrior:
        return (_LOG_NORMAL, prior._log_norm, prior._log_median, prior.sigma)
    return None


@numba.njit(cache=True)
def ensemble_kernel(u, table, order, theta, prior, jacobian):
    walkers, ndim = u.shape
    for m in range(walkers):
        inside = True
        total = 0.0
        log_sum = 0.0
        for j in range(ndim):
            if table[j, _LOG] != 0.0:
                log_sum += u[m, j]
                x = math.exp(u[m, j])
            else:
                x = u[m, j]
            theta[m, j] = x
            if not (x >= table[j, _LOWER] and x <= table[j, _UPPER]):
                inside = False
        for pair in range(order.shape[0]):
            if not theta[m, order[pair, 0]] >= theta[m, order[pair, 1]]:
                inside = False
        jacobian[m] = log_sum
        if not inside:
            prior[m] = -np.inf
            continue
        for j in range(ndim):
            kind = table[j, _KIND]
            x = theta[m, j]
            if kind == _CONSTANT:
                total += table[j, _CONSTANT_TERM]
            elif kind == _LOG_UNIFORM:
                total += -math.log(x) - table[j, _CONSTANT_TERM]
            elif kind == _NORMAL:
                z = (x - table[j, _CENTRE]) / table[j, _SIGMA]
                total += table[j, _CONSTANT_TERM] - 0.5 * z * z
            elif kind == _LOG_NORMAL:
                if x > 0.0:
                    log_x = math.log(x)
                    z = (log_x - table[j, _CENTRE]) / table[j, _SIGMA]
                    total += table[j, _CONSTANT_TERM] - log_x - 0.5 * z * z
                else:
                    total = -np.inf
        prior[m] = total


@dataclass(frozen=True)
class EnsemblePrior:
    """The compiled log prior of a problem's varied parameters (see the module docstring).

    Attributes
    ----------
    table : ndarray, shape (ndim, 7)
        Per varied parameter: lower and upper bound (natural units), 1 if it is sampled in its
        logarithm, the prior family, and the family's constant, centre and sd.
    order : ndarray of int64, shape (n_pairs, 2)
        Columns ``(faster, slower)`` that must satisfy ``theta[faster] >= theta[slower]``.
    """

    table: np.ndarray
    order: np.ndarray

    @classmethod
    def build(cls, varied, order_columns, order_fixed) -> EnsemblePrior | None:
        """The compiled prior of ``varied`` (ParameterSpec, bounds already narrowed to the priors'
        support) under the order pairs between varied columns, or None where there is none
        (a prior without a compiled form, or an order pair with a fixed parameter)."""
        if order_fixed:
            return None
        rows = []
        for parameter in varied:
            prior = _prior_row(parameter.prior)
            if prior is None:
                return None
            rows.append((parameter.min, parameter.max, 1.0 if parameter.log_scale else 0.0,
                         *prior))
        table = np.array(rows, dtype=np.float64).reshape(len(rows), 7)
        pairs = np.array(order_columns, dtype=np.int64).reshape(-1, 2)
        return cls(table, pairs)

    def evaluate(self, u) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Natural values, log prior and log-Jacobian of fitting coordinates ``u``.

        Parameters
        ----------
        u : ndarray, shape (m, ndim)
            Fitting coordinates (:meth:`twitchfit.fit.problem.Problem.to_coordinates`).

        Returns
        -------
        theta : ndarray, shape (m, ndim)
            Natural values.
        log_prior : ndarray, shape (m,)
            Sum of the priors' log densities; -inf outside the bounds or the order.
        log_jacobian : ndarray, shape (m,)
            ``sum(u)`` over the parameters sampled in their logarithm.
        """
        u = np.ascontiguousarray(u, dtype=np.float64)
        walkers = u.shape[0]
        theta = np.empty_like(u)
        log_prior, log_jacobian = np.empty(walkers), np.empty(walkers)
        ensemble_kernel(u, self.table, self.order, theta, log_prior, log_jacobian)
        return theta, log_prior, log_jacobian
