"""Stationary AR(p) noise with fixed coefficients: estimation, exact likelihood, simulation.

The richer noise model of a trace (``noise = "ar"``), for recordings whose noise AR(1) does not
describe (a fast and a slow component, mains lines). Pure functions on residual arrays, vectorised
over an ensemble of ``m`` parameter sets: residuals ``e`` have shape (m, n), ``n`` evenly spaced
samples per row. Nothing here knows about twitch models.

Model. ``e_t = a_1 e_{t-1} + ... + a_p e_{t-p} + sigma eps_t`` with ``eps_t`` independent standard
normal, started in the stationary distribution. ``a`` (dimensionless, per sample of the fitted
grid) are held fixed (estimated from the pre-stimulus segment by :func:`burg`); ``sigma`` is the
innovation sd (signal units, the spec's ``noise_sd``).

Exact likelihood in O(n p) (the prediction-error decomposition). With the reflection coefficients
(partial autocorrelations) ``kappa_1 .. kappa_p`` of ``a``, the Durbin-Levinson recursion gives the
best linear predictor of ``e_t`` from ``e_1 .. e_{t-1}``, ``sum_j phi_{t-1,j} e_{t-j}``, and its
error variance ``sigma^2 v_{t-1}`` for ``t <= p``, with ``v_0 = 1 / prod_k (1 - kappa_k^2)`` and
``v_k = v_{k-1} (1 - kappa_k^2)``; from ``t = p + 1`` on the predictor is the AR recursion itself
and ``v = 1``. The whitened residuals ``w_t = (e_t - prediction) / sqrt(v)`` are independent
``N(0, sigma^2)``, and::

    log L = -1/2 sum_t (w_t / sigma)^2 - n log sigma - 1/2 sum_{k<p} log v_k - n/2 log(2 pi)

The pointwise terms (for LOO) are the conditional densities of each sample given all before it.
For ``p = 1`` this is :func:`twitchfit.fit.noise.ar1_log_likelihood` with ``phi = a_1``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..model.vocabulary import AR_MAX_ORDER

_LOG_2PI = math.log(2.0 * math.pi)
#: The order search stops at ``n // AR_SAMPLES_PER_ORDER`` (at least 10 samples per coefficient).
AR_SAMPLES_PER_ORDER = 10


def reflection_from_coefficients(coefficients) -> np.ndarray:
    """The reflection coefficients (partial autocorrelations) of AR coefficients (step-down).

    Parameters
    ----------
    coefficients : array_like, shape (p,)
        ``a_1 .. a_p`` of ``e_t = sum_j a_j e_{t-j} + sigma eps_t``.

    Returns
    -------
    ndarray, shape (p,)
        ``kappa_1 .. kappa_p``; the process is stationary exactly when every ``|kappa_k| < 1``.
    """
    phi = np.array(coefficients, dtype=float)
    p = phi.size
    kappa = np.empty(p)
    for k in range(p, 0, -1):
        kappa[k - 1] = phi[k - 1]
        if k > 1:
            if abs(kappa[k - 1]) >= 1.0:
                kappa[:k - 1] = math.nan
                break
            phi = (phi[:k - 1] + kappa[k - 1] * phi[k - 2::-1]) / (1.0 - kappa[k - 1] ** 2)
    return kappa


def _levinson(reflection) -> tuple[list[np.ndarray], np.ndarray]:
    """Predictor coefficients ``phi_{k, 1..k}`` for k = 0..p and relative error variances
    ``v_0 .. v_p`` (``v_p = 1``) from reflection coefficients."""
    kappa = np.asarray(reflection, dtype=float)
    p = kappa.size
    predictors = [np.zeros(0)]
    v = np.empty(p + 1)
    v[0] = 1.0 / float(np.prod(1.0 - kappa * kappa))
    for k in range(1, p + 1):
        previous = predictors[-1]
        predictors.append(np.concatenate([previous - kappa[k - 1] * previous[::-1],
                                          [kappa[k - 1]]]))
        v[k] = v[k - 1] * (1.0 - kappa[k - 1] ** 2)
    return predictors, v


@dataclass(frozen=True)
class ARProcess:
    """A stationary AR(p) process with fixed coefficients (innovation sd given per call).

    Attributes
    ----------
    coefficients : tuple of float
        ``a_1 .. a_p``, per sample, dimensionless; stationary (checked).
    """

    coefficients: tuple
    _start: np.ndarray = field(init=False, repr=False, compare=False)
    _log_v: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        a = np.asarray(self.coefficients, dtype=float)
        if a.ndim != 1 or a.size == 0 or not np.all(np.isfinite(a)):
            raise ValueError(f"AR coefficients must be a non-empty finite list, got {a!r}")
        kappa = reflection_from_coefficients(a)
        if not np.all(np.abs(kappa) < 1.0):
            raise ValueError(f"AR coefficients {a.tolist()} are not stationary (reflection "
                             f"coefficients {kappa.tolist()} must lie in (-1, 1))")
        object.__setattr__(self, "coefficients", tuple(float(x) for x in a))
        predictors, v = _levinson(kappa)
        p = a.size
        start = np.zeros((p, p))
        for t in range(p):
            start[t, t] = 1.0
            start[t, :t] = -predictors[t][::-1]
            start[t] /= math.sqrt(v[t])
        object.__setattr__(self, "_start", start)
        object.__setattr__(self, "_log_v", np.log(v[:p]))

    @property
    def order(self) -> int:
        """p."""
        return len(self.coefficients)

    @property
    def reflection(self) -> np.ndarray:
        """The reflection coefficients ``kappa_1 .. kappa_p``."""
        return reflection_from_coefficients(self.coefficients)

    @property
    def marginal_variance_ratio(self) -> float:
        """Variance of the noise over the innovation variance, ``v_0`` (dimensionless)."""
        return float(math.exp(self._log_v[0]))

    def start_matrix(self) -> np.ndarray:
        """The whitening of the first ``p`` samples, shape (p, p): ``w[:p] = start @ e[:p]``
        (lower triangular; the Durbin-Levinson predictors over ``sqrt(v_t)``)."""
        return self._start

    def _filter(self) -> np.ndarray:
        return np.concatenate([[1.0], -np.asarray(self.coefficients)])

    def whiten(self, residuals) -> np.ndarray:
        """Whitened residuals ``w`` (see the module docstring), same units as ``residuals``.

        Parameters
        ----------
        residuals : array_like, shape (m, n) or (n,)

        Returns
        -------
        ndarray, shape (m, n)
            Independent ``N(0, sigma^2)`` under the model.
        """
        from scipy.signal import lfilter

        e = np.atleast_2d(np.asarray(residuals, dtype=float))
        w = lfilter(self._filter(), [1.0], e, axis=1)
        p = min(self.order, e.shape[1])
        w[:, :p] = e[:, :p] @ self._start[:p, :p].T
        return w

    def pointwise_log_likelihood(self, residuals, sigma) -> np.ndarray:
        """Conditional log densities, one per sample: of ``e_t`` given ``e_1 .. e_{t-1}``.

        Parameters
        ----------
        residuals : array_like, shape (m, n) or (n,), signal units
        sigma : float or array_like, shape (m,)
            Innovation sds, signal units, > 0.

        Returns
        -------
        ndarray, shape (m, n)
            They sum to :meth:`log_likelihood`.
        """
        e = np.atleast_2d(np.asarray(residuals, dtype=float))
        sigma = np.broadcast_to(np.asarray(sigma, dtype=float), (e.shape[0],))[:, None]
        z = self.whiten(e) / sigma
        out = -0.5 * z * z - np.log(sigma) - 0.5 * _LOG_2PI
        p = min(self.order, e.shape[1])
        out[:, :p] -= 0.5 * self._log_v[:p]
        return out

    def log_determinant_term(self, n: int) -> float:
        """``1/2 sum_{k < min(p, n)} log v_k``: the likelihood's term in the coefficients alone."""
        return 0.5 * float(np.sum(self._log_v[:min(self.order, n)]))

    def log_likelihood(self, residuals, sigma) -> np.ndarray:
        """The exact log-likelihood, shape (m,) (see the module docstring)."""
        return np.sum(self.pointwise_log_likelihood(residuals, sigma), axis=1)

    def simulate(self, standard_normal, sigma) -> np.ndarray:
        """Stationary AR(p) noise from standard-normal draws, the inverse of :meth:`whiten`.

        Parameters
        ----------
        standard_normal : array_like, shape (m, n) or (n,)
            Independent standard-normal draws from the caller's generator.
        sigma : float or array_like, shape (m,)
            Innovation sds, signal units.

        Returns
        -------
        ndarray, shape (m, n), signal units
        """
        from scipy.linalg import solve_triangular
        from scipy.signal import lfilter

        eps = np.atleast_2d(np.asarray(standard_normal, dtype=float))
        sigma = np.broadcast_to(np.asarray(sigma, dtype=float), (eps.shape[0],))[:, None]
        u = sigma * eps
        p = min(self.order, u.shape[1])
        head = solve_triangular(self._start[:p, :p], u[:, :p].T, lower=True).T
        drive = u.copy()
        drive[:, :p] = lfilter(self._filter(), [1.0], head, axis=1)
        return lfilter([1.0], self._filter(), drive, axis=1)


def burg(values, order: int) -> dict:
    """Burg's estimates of AR models of orders 0..``order`` of one series (mean removed).

    Burg's method minimises the forward and backward prediction errors at each order; its
    reflection coefficients always lie in (-1, 1), so every estimate is stationary.

    Parameters
    ----------
    values : array_like, shape (n,)
    order : int
        Largest order, ``0 <= order < n``.

    Returns
    -------
    dict
        ``reflection`` (kappa_1..kappa_order), ``variance`` (innovation variance of orders
        0..order, squared units of ``values``), ``coefficients`` (list over orders of the ``a``
        arrays, order 0 empty).
    """
    x = np.asarray(values, dtype=float)
    x = x - x.mean()
    forward, backward = x[1:].copy(), x[:-1].copy()
    variance = [float(np.dot(x, x) / x.size)]
    coefficients = [np.zeros(0)]
    reflection = []
    for _ in range(order):
        denominator = float(np.dot(forward, forward) + np.dot(backward, backward))
        kappa = 2.0 * float(np.dot(forward, backward)) / denominator if denominator > 0 else 0.0
        reflection.append(kappa)
        previous = coefficients[-1]
        coefficients.append(np.concatenate([previous - kappa * previous[::-1], [kappa]]))
        variance.append(variance[-1] * (1.0 - kappa * kappa))
        forward, backward = (forward - kappa * backward)[1:], (backward - kappa * forward)[:-1]
    return {"reflection": np.array(reflection), "variance": np.array(variance),
            "coefficients": coefficients}


def select_order(values, max_order: int | None = None, criterion: str = "aic") -> dict:
    """An AR order for a noise series by an information criterion, with Burg's coefficients.

    Parameters
    ----------
    values : array_like, shape (n,)
        Pure noise (the pre-stimulus segment at the fit's resolution), signal units.
    max_order : int, optional
        Largest order considered; default ``min(AR_MAX_ORDER, n // AR_SAMPLES_PER_ORDER)``.
    criterion : {"aic", "bic"}
        ``n log s2_k + 2 k`` (AIC) or ``n log s2_k + k log n`` (BIC), ``s2_k`` Burg's innovation
        variance at order ``k``.

    Returns
    -------
    dict
        ``order`` (0 means white), ``coefficients`` (list), ``innovation_sd`` (signal units),
        ``max_order``, ``criterion``.
    """
    x = np.asarray(values, dtype=float)
    n = x.size
    cap = min(AR_MAX_ORDER, n // AR_SAMPLES_PER_ORDER) if max_order is None else int(max_order)
    cap = max(0, min(cap, n - 1))
    estimate = burg(x, cap)
    k = np.arange(cap + 1)
    penalty = 2.0 * k if criterion == "aic" else k * math.log(n)
    scores = n * np.log(np.maximum(estimate["variance"], np.finfo(float).tiny)) + penalty
    order = int(np.argmin(scores))
    return {"order": order, "coefficients": [float(v) for v in estimate["coefficients"][order]],
            "innovation_sd": float(math.sqrt(estimate["variance"][order])), "max_order": cap,
            "criterion": criterion}
