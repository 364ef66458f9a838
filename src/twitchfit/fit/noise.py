"""Noise models of a trace target: independent (white) Gaussian noise and stationary AR(1) noise,
and the automatic choice among them and AR(p) (:mod:`twitchfit.fit.autoregressive`).

Pure functions on residual arrays, vectorised over an ensemble of ``m`` parameter sets (emcee
walkers): residuals ``e`` have shape (m, n), one row per parameter set, ``n`` evenly spaced samples
per row. Nothing here knows about twitch models.

AR(1) noise. ``e_t = phi e_{t-1} + sigma eps_t`` with ``eps_t`` independent standard normal,
``|phi| < 1``, started in the stationary distribution ``e_1 ~ N(0, sigma^2 / (1 - phi^2))``. Here
``sigma`` is the *innovation* standard deviation (signal units; the spec's ``noise_sd`` parameter
for a trace with ``noise = "ar1"``), ``phi`` the lag-1 coefficient (dimensionless, the spec's
``noise_ar1``); the marginal sd of the noise is ``sigma / sqrt(1 - phi^2)``. The covariance of the
noise is ``sigma^2 / (1 - phi^2) phi^|i - j|`` and its exact log-likelihood, in O(n), is::

    log L = -1/2 [log(2 pi sigma^2 / (1 - phi^2)) + (1 - phi^2) e_1^2 / sigma^2]
            - 1/2 sum_{t >= 2} [log(2 pi sigma^2) + (e_t - phi e_{t-1})^2 / sigma^2]

The whitened residuals ``w_1 = sqrt(1 - phi^2) e_1``, ``w_t = e_t - phi e_{t-1}`` are independent
``N(0, sigma^2)`` under the model, so ``log L = -1/2 sum (w / sigma)^2 - n log sigma
+ 1/2 log(1 - phi^2) - n/2 log(2 pi)``: least squares on ``w / sigma`` minimises ``-2 log L`` up to
terms in ``sigma`` and ``phi`` alone. With ``phi = 0`` everything reduces to white noise.

The samples are assumed evenly spaced (as a recording's are); the coefficient is per sample, so it
depends on the sampling rate and on down-sampling.

Choice of model (``noise = "auto"``): :func:`choose_noise_model` tests the pre-stimulus segment's
lag-1 autocorrelation ``r1`` against zero with its standard error ``1 / sqrt(n)``; where it is not
zero and the segment is long enough, the Ljung-Box test of its AR(1)-whitened samples decides
between AR(1) and AR(p). Residual checks: :func:`autocorrelation` and :func:`ljung_box`.
"""
from __future__ import annotations

import math

import numpy as np

from ..model.vocabulary import NOISE_MODELS  # noqa: F401  (the names, re-exported here)
from .autoregressive import AR_MAX_ORDER, ARProcess, burg, select_order

_LOG_2PI = math.log(2.0 * math.pi)
#: ``auto`` picks AR(1) when ``|r1| >= AUTO_THRESHOLD_SE / sqrt(n)`` (r1 the pre-stimulus lag-1
#: autocorrelation, ``1/sqrt(n)`` its standard error under white noise): about a 1 % two-sided test.
AUTO_THRESHOLD_SE = 2.5
#: Fewer pre-stimulus samples than this cannot tell the models apart: ``auto`` then assumes white
#: noise, says so, and leaves the check to the residual diagnostic.
AUTO_MIN_SAMPLES = 10
#: ``auto`` considers AR(p) only with at least this many pre-stimulus samples (an order chosen by
#: AIC from fewer is unreliable); below it, a correlated segment gets AR(1) as before.
AUTO_AR_MIN_SAMPLES = 200
#: ``noise = "ar"`` needs at least this many pre-stimulus samples per coefficient.
AR_MIN_SAMPLES_PER_ORDER = 10
#: Default prior bounds of an undeclared ``noise_ar1``: uniform on (-0.99, 0.99).
AR1_DEFAULT_BOUNDS = (-0.99, 0.99)
#: A Ljung-Box p-value below this is reported as residual structure the noise model misses.
LJUNG_BOX_ALPHA = 0.01


def _rows(residuals) -> np.ndarray:
    return np.atleast_2d(np.asarray(residuals, dtype=float))


def _column(values, m: int) -> np.ndarray:
    """A per-set value (scalar or (m,)) as a column (m, 1)."""
    return np.broadcast_to(np.asarray(values, dtype=float), (m,))[:, None]


def whiten(residuals, phi) -> np.ndarray:
    """Whitened AR(1) residuals ``w`` (see the module docstring), same units as ``residuals``.

    Parameters
    ----------
    residuals : array_like, shape (m, n) or (n,)
        Residuals ``e`` (data minus model, or model minus data: the sign does not matter).
    phi : float or array_like, shape (m,)
        Lag-1 coefficients, ``|phi| < 1``.

    Returns
    -------
    ndarray, shape (m, n)
        ``w_1 = sqrt(1 - phi^2) e_1`` and ``w_t = e_t - phi e_{t-1}``; independent ``N(0,
        sigma^2)`` under the model. Equal to ``residuals`` where ``phi = 0``.
    """
    e = _rows(residuals)
    phi = _column(phi, e.shape[0])
    w = np.empty_like(e)
    w[:, :1] = np.sqrt(1.0 - phi * phi) * e[:, :1]
    w[:, 1:] = e[:, 1:] - phi * e[:, :-1]
    return w


def ar1_pointwise_log_likelihood(residuals, sigma, phi) -> np.ndarray:
    """The conditional log densities of AR(1) noise, one per sample.

    Parameters
    ----------
    residuals : array_like, shape (m, n) or (n,)
        Residuals, signal units.
    sigma : float or array_like, shape (m,)
        Innovation standard deviations, signal units, > 0.
    phi : float or array_like, shape (m,)
        Lag-1 coefficients, ``|phi| < 1``.

    Returns
    -------
    ndarray, shape (m, n)
        Column 0: the stationary log density of ``e_1``; column t: the log density of ``e_t`` given
        ``e_{t-1}``. They sum to :func:`ar1_log_likelihood`.
    """
    e = _rows(residuals)
    m = e.shape[0]
    sigma = _column(sigma, m)
    phi_column = _column(phi, m)
    z = whiten(e, phi_column[:, 0]) / sigma
    out = -0.5 * z * z - np.log(sigma) - 0.5 * _LOG_2PI
    out[:, 0] += 0.5 * np.log(1.0 - phi_column[:, 0] ** 2)
    return out


def ar1_log_likelihood(residuals, sigma, phi) -> np.ndarray:
    """The exact log-likelihood of stationary AR(1) noise, O(n) per parameter set.

    Parameters
    ----------
    residuals : array_like, shape (m, n) or (n,)
        Residuals, signal units.
    sigma : float or array_like, shape (m,)
        Innovation standard deviations, signal units, > 0.
    phi : float or array_like, shape (m,)
        Lag-1 coefficients, ``|phi| < 1``.

    Returns
    -------
    ndarray, shape (m,)
        ``log L`` of the module docstring.
    """
    e = _rows(residuals)
    m, n = e.shape
    sigma = np.broadcast_to(np.asarray(sigma, dtype=float), (m,))
    phi = np.broadcast_to(np.asarray(phi, dtype=float), (m,))
    z = whiten(e, phi) / sigma[:, None]
    return (-0.5 * np.sum(z * z, axis=1) - n * np.log(sigma) + 0.5 * np.log(1.0 - phi * phi)
            - 0.5 * n * _LOG_2PI)


def simulate_ar1(standard_normal, sigma, phi) -> np.ndarray:
    """Stationary AR(1) noise from standard-normal draws (one per sample).

    Parameters
    ----------
    standard_normal : array_like, shape (m, n) or (n,)
        Independent standard-normal draws; the caller's random generator makes them, so white and
        AR(1) noise use the same stream.
    sigma : float or array_like, shape (m,)
        Innovation standard deviations, signal units.
    phi : float or array_like, shape (m,)
        Lag-1 coefficients, ``|phi| < 1``.

    Returns
    -------
    ndarray, shape (m, n)
        ``e_1 = sigma eps_1 / sqrt(1 - phi^2)``, ``e_t = phi e_{t-1} + sigma eps_t`` (the inverse of
        :func:`whiten`); ``sigma * standard_normal`` where ``phi = 0``.
    """
    eps = _rows(standard_normal)
    m, n = eps.shape
    sigma = np.broadcast_to(np.asarray(sigma, dtype=float), (m,))
    phi = np.broadcast_to(np.asarray(phi, dtype=float), (m,))
    out = np.empty_like(eps)
    out[:, 0] = sigma * eps[:, 0] / np.sqrt(1.0 - phi * phi)
    for t in range(1, n):
        out[:, t] = phi * out[:, t - 1] + sigma * eps[:, t]
    return out


def autocorrelation(values, max_lag: int) -> np.ndarray:
    """Sample autocorrelations ``r_1 .. r_max_lag`` of one series (mean removed).

    ``r_k = sum_t (x_t - xbar)(x_{t+k} - xbar) / sum_t (x_t - xbar)^2``, the estimator Ljung-Box
    uses. Under white noise each is about ``N(0, 1/n)``.

    Parameters
    ----------
    values : array_like, shape (n,)
    max_lag : int
        Largest lag, ``1 <= max_lag < n``.

    Returns
    -------
    ndarray, shape (max_lag,)
        NaN where the series is constant.
    """
    x = np.asarray(values, dtype=float)
    x = x - x.mean()
    denominator = float(np.dot(x, x))
    if denominator <= 0.0:
        return np.full(max_lag, math.nan)
    return np.array([np.dot(x[:-k], x[k:]) / denominator for k in range(1, max_lag + 1)])


def ljung_box(values, max_lag: int, n_fitted: int = 0) -> dict:
    """The Ljung-Box test of no autocorrelation up to ``max_lag``.

    ``Q = n (n + 2) sum_{k=1}^{h} r_k^2 / (n - k)``, referred to chi-square with ``h - n_fitted``
    degrees of freedom (``n_fitted`` the noise model's fitted autoregressive coefficients: 1 for a
    fitted AR(1), else 0).

    Parameters
    ----------
    values : array_like, shape (n,)
        The series, e.g. whitened residuals.
    max_lag : int
        ``h``, ``1 <= h < n``.
    n_fitted : int

    Returns
    -------
    dict
        ``statistic`` (Q), ``dof``, ``p_value``, ``max_lag``, ``autocorrelation`` (r_1..r_h).
    """
    from scipy.stats import chi2

    x = np.asarray(values, dtype=float)
    n = x.size
    r = autocorrelation(x, max_lag)
    lags = np.arange(1, max_lag + 1)
    q = float(n * (n + 2) * np.sum(r * r / (n - lags)))
    dof = max(1, max_lag - int(n_fitted))
    p = float(chi2.sf(q, dof)) if math.isfinite(q) else math.nan
    return {"statistic": q, "dof": dof, "p_value": p, "max_lag": int(max_lag),
            "autocorrelation": [float(v) for v in r]}


def default_max_lag(n: int) -> int:
    """Lags the residual diagnostic tests: ``min(10, n // 5)``, at least 1."""
    return max(1, min(10, n // 5))


def choose_noise_model(pre_stimulus, requested: str = "auto", order: int | None = None) -> dict:
    """The noise model of a trace target, and why.

    Parameters
    ----------
    pre_stimulus : array_like, shape (n,) or None
        The pre-stimulus samples at the fit's resolution (after any down-sampling), signal units.
    requested : {"auto", "white", "ar1", "ar"}
        What the spec asked for; ``white`` and ``ar1`` are kept, with the pre-stimulus statistics
        recorded; ``ar`` estimates its coefficients from the segment.
    order : int, optional
        The AR order (the spec's ``noise_order``) where AR(p) is used; default: chosen by AIC.

    Returns
    -------
    dict
        Plain JSON: ``model`` (``"white"``, ``"ar1"`` or ``"ar"``), ``requested``, ``reason`` (one
        sentence), ``pre_stimulus_lag1`` (r1, or None), ``n`` (pre-stimulus samples used),
        ``threshold`` (``2.5 / sqrt(n)``, or None). Where the AR(1) check ran (``auto``, at least
        :data:`AUTO_AR_MIN_SAMPLES` samples): ``ar1_ljung_box`` of the AR(1)-whitened segment. For
        ``ar``: ``order``, ``coefficients`` (``a_1 .. a_p``, per fitted sample), ``order_rule``,
        ``pre_stimulus_innovation_sd`` and ``ljung_box`` of the AR(p)-whitened segment.

    Raises
    ------
    ValueError
        ``requested = "ar"`` with fewer than ``AR_MIN_SAMPLES_PER_ORDER * p`` (at least 20)
        pre-stimulus samples, or ``order`` outside ``1 .. AR_MAX_ORDER``.

    Notes
    -----
    ``auto`` picks white noise only when ``|r1| < 2.5 / sqrt(n)``, i.e. r1 is within 2.5 of its
    standard errors of zero. Otherwise AR(1), unless the segment has at least
    :data:`AUTO_AR_MIN_SAMPLES` samples and the Ljung-Box test (lags ``min(10, n // 5)``, one
    fitted coefficient) of the segment whitened with ``phi = r1`` rejects at
    :data:`LJUNG_BOX_ALPHA`: then AR(p), the order by AIC over ``0 .. min(40, n // 10)`` (AR(1)
    is kept if AIC picks an order below 2). With fewer than :data:`AUTO_MIN_SAMPLES` pre-stimulus
    samples there is nothing to test: white noise is assumed and the reason says so (the
    Ljung-Box check of the residuals is then the only check).
    """
    if order is not None and not 1 <= int(order) <= AR_MAX_ORDER:
        raise ValueError(f"the AR order must be between 1 and {AR_MAX_ORDER}, got {order!r}")
    x = None if pre_stimulus is None else np.asarray(pre_stimulus, dtype=float)
    n = 0 if x is None else int(x.size)
    r1 = float(autocorrelation(x, 1)[0]) if n >= 3 else None
    if r1 is not None and not math.isfinite(r1):
        r1 = None
    threshold = AUTO_THRESHOLD_SE / math.sqrt(n) if n >= 3 else None
    out = {"model": requested, "requested": requested, "pre_stimulus_lag1": r1, "n": n,
           "threshold": threshold}
    stats = ("" if r1 is None
             else f"pre-stimulus lag-1 autocorrelation {r1:.3f} over {n} samples")
    if requested == "ar":
        needed = max(20, AR_MIN_SAMPLES_PER_ORDER * (order or 2))
        if n < needed:
            raise ValueError(f"noise = 'ar' estimates its coefficients from the pre-stimulus "
                             f"segment: {n} samples there, at least {needed} needed")
        out.update(_ar_choice(x, order))
        out["reason"] = (f"noise = 'ar' in the spec ({stats}); {out['order_rule']}")
        return out
    if requested != "auto":
        out["reason"] = f"noise = {requested!r} in the spec" + (f" ({stats})" if stats else "")
        return out
    if r1 is None or n < AUTO_MIN_SAMPLES:
        out["model"] = "white"
        out["reason"] = (f"only {n} pre-stimulus samples (fewer than {AUTO_MIN_SAMPLES}): the "
                         "noise cannot be tested, white noise is assumed; see the residual "
                         "diagnostic")
        return out
    if abs(r1) < threshold:
        out["model"] = "white"
        out["reason"] = (f"{stats} is within {AUTO_THRESHOLD_SE:g} standard errors "
                         f"(|r1| < {threshold:.3f}) of zero: white noise")
        return out
    out["model"] = "ar1"
    out["reason"] = (f"{stats} is beyond {AUTO_THRESHOLD_SE:g} standard errors "
                     f"(|r1| >= {threshold:.3f}) of zero: AR(1) noise")
    if n < AUTO_AR_MIN_SAMPLES:
        return out
    centred = x - x.mean()
    test = ljung_box(whiten(centred, r1)[0], default_max_lag(n), n_fitted=1)
    out["ar1_ljung_box"] = _test_summary(test)
    passes = test["p_value"] >= LJUNG_BOX_ALPHA
    verdict = (f"the AR(1)-whitened segment {'passes' if passes else 'fails'} Ljung-Box "
               f"(Q {test['statistic']:.1f} on {test['dof']} dof, p {test['p_value']:.2g})")
    if passes:
        out["reason"] += f"; {verdict}"
        return out
    richer = _ar_choice(x, order)
    if richer["order"] < 2:
        out["reason"] += f"; {verdict}, but AIC prefers an order below 2: AR(1) is kept"
        return out
    out.update(richer)
    out["model"] = "ar"
    out["reason"] = (f"{stats} is beyond {AUTO_THRESHOLD_SE:g} standard errors of zero and "
                     f"{verdict}: AR({richer['order']}) noise, {richer['order_rule']}")
    return out


def _test_summary(test: dict) -> dict:
    """The plain-JSON numbers of a Ljung-Box test (no autocorrelations)."""
    return {key: test[key] for key in ("statistic", "dof", "p_value", "max_lag")}


def _ar_choice(x, order: int | None) -> dict:
    """AR(p) coefficients of a pre-stimulus segment (Burg), the order by AIC unless given."""
    n = x.size
    rule = None
    if order is None:
        chosen = select_order(x)
        rule = (f"order {chosen['order']} by AIC over 0..{chosen['max_order']}, Burg "
                "coefficients from the pre-stimulus segment, held fixed")
        if chosen["order"] == 0:  # white by AIC; an AR model needs at least one coefficient
            order = 1
            rule = (f"AIC over 0..{chosen['max_order']} prefers order 0 (white noise); order 1 "
                    "is used, Burg coefficient from the pre-stimulus segment, held fixed")
    if order is not None:
        estimate = burg(x, int(order))
        chosen = {"order": int(order),
                  "coefficients": [float(v) for v in estimate["coefficients"][int(order)]],
                  "innovation_sd": float(math.sqrt(estimate["variance"][int(order)]))}
        rule = rule or (f"order {order} from noise_order in the spec, Burg coefficients from "
                        "the pre-stimulus segment, held fixed")
    out = {"order": chosen["order"], "coefficients": chosen["coefficients"], "order_rule": rule,
           "pre_stimulus_innovation_sd": chosen["innovation_sd"]}
    if chosen["order"] >= 1:
        whitened = ARProcess(tuple(chosen["coefficients"])).whiten(x - x.mean())[0]
        lags = max(1, min(n // 5, max(10, 2 * chosen["order"])))
        out["ljung_box"] = _test_summary(ljung_box(whitened, lags, n_fitted=chosen["order"]))
    return out


def pre_stimulus_segment(ready) -> np.ndarray:
    """The pre-stimulus samples of a prepared trace at the fit's resolution, signal units.

    The raw record's samples before the stimulus, block-averaged by the trace's down-sampling
    factor (blocks from the first sample; an incomplete last block is dropped), so that their
    autocorrelation is that of the fitted samples' noise.
    """
    trace = ready.trace
    segment = np.asarray(trace.signal)[np.asarray(trace.time_ms) < ready.stimulus_ms]
    factor = ready.downsample_factor
    if factor > 1:
        blocks = segment.size // factor
        segment = segment[:blocks * factor].reshape(blocks, factor).mean(axis=1)
    return segment
