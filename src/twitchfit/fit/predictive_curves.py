"""The numbers behind a fit's twitch figure: the least-squares curve, the posterior predictive band
and median, the data and the residuals, per panel, as one table.

``fit.png`` (:func:`twitchfit.plots.fit_figure`) draws these curves and the result folder keeps them
as ``predictive.csv`` (:data:`PREDICTIVE_FILE`), so that a report can draw the twitch again
(zoomable) and offer the numbers for download without the fit's problem or data at hand. This module
computes; it neither draws nor writes.
"""
from __future__ import annotations

import numpy as np

#: File name of the curves in a result folder.
PREDICTIVE_FILE = "predictive.csv"
#: Columns of :func:`predictive_table`, in order.
COLUMNS = ("panel", "signal", "unit", "time_ms", "data", "least_squares", "q05", "median", "q95",
           "residual")
#: Posterior draws the band is made of, and the seed that picks them.
BAND_DRAWS = 200
BAND_SEED = 0
#: Points of the time grid of a features panel.
FEATURES_GRID = 600


def band_draws(posterior, n_draws: int = BAND_DRAWS, seed: int = BAND_SEED):
    """The posterior draws the predictive band is made of (fitting coordinates), or None.

    Parameters
    ----------
    posterior : PosteriorResult or None
    n_draws : int
        At most this many, chosen without replacement by ``numpy.random.default_rng(seed)``.
    """
    if posterior is None:
        return None
    flat = posterior.flat_samples()
    rng = np.random.default_rng(seed)
    return flat[rng.choice(flat.shape[0], size=min(n_draws, flat.shape[0]), replace=False)]


def band_curves(problem, trace, least_values, draws, normalise: bool = False) -> dict:
    """The least-squares curve and, with ``draws``, the 5 %, 50 % and 95 % pointwise quantiles of
    the model curves of the draws, at ``trace.time_ms``.

    Parameters
    ----------
    problem : twitchfit.fit.problem.Problem
    trace : twitchfit.fit.problem.TraceData
        Its times are where the curves are evaluated.
    least_values : ndarray, shape (ndim,)
    draws : ndarray, shape (m, ndim) or None
    normalise : bool
        Divide every curve by its own peak (F / F_peak, dimensionless).

    Returns
    -------
    dict
        ``least_squares`` (n,) and, with draws, ``q05``, ``median``, ``q95`` (n,), signal units.
    """
    def curves_of(theta):
        curves = problem.predicted_trace(problem.full_parameters(theta), trace)
        if normalise:
            peaks = np.max(curves, axis=1, keepdims=True)
            curves = np.divide(curves, peaks, out=np.full_like(curves, np.nan), where=peaks > 0)
        return curves

    result = {"least_squares": curves_of(np.asarray(least_values, dtype=float)[None, :])[0]}
    if draws is not None:
        result["q05"], result["median"], result["q95"] = np.nanquantile(
            curves_of(draws), [0.05, 0.5, 0.95], axis=0)
    return result


def features_grid(problem, least_values) -> np.ndarray:
    """The time grid of the features panel: 0 to 2.5-3 times the twitch, ms."""
    best = problem.full_parameters(np.asarray(least_values, dtype=float)[None, :])
    predicted = problem.predicted_features(best)
    t_end = 3.0 * float(predicted["t_c"][0] + predicted["t_half"][0])
    for target in problem.features:
        t_end = max(t_end, 2.5 * (target.t_c + target.t_half))
    return np.linspace(0.0, t_end, FEATURES_GRID)


def predictive_table(problem, prepared_traces, least_values, posterior=None):
    """Every curve of the fit's twitch figure as a long table (one row per panel and time).

    Parameters
    ----------
    problem : twitchfit.fit.problem.Problem
    prepared_traces : sequence of PreparedTrace
        For the units of trace targets.
    least_values : ndarray, shape (ndim,)
        The least-squares optimum.
    posterior : PosteriorResult, optional
        Without it the band columns are empty (NaN).

    Returns
    -------
    pandas.DataFrame
        Columns :data:`COLUMNS`: ``panel`` (``features``, or the trace's label such as
        ``targets[0]``), ``signal`` (``force / peak force`` for a times-only features panel,
        else the signal's kind), ``unit``, ``time_ms`` (ms after the stimulus), ``data`` (the
        fitted samples; NaN on a features panel), ``least_squares``, ``q05``, ``median``,
        ``q95`` (posterior predictive model curves, no noise) and ``residual`` (data minus the
        least-squares curve).
    """
    import pandas as pd

    from .problem import TraceData

    draws = band_draws(posterior)
    frames = []
    if problem.features:
        grid = features_grid(problem, least_values)
        normalise = all(target.f_peak is None for target in problem.features)
        probe = TraceData(grid, np.zeros_like(grid), 1.0)
        curves = band_curves(problem, probe, least_values, draws, normalise=normalise)
        frames.append(_panel("features", "force / peak force" if normalise else "force",
                             "1" if normalise else "model units", grid,
                             np.full_like(grid, np.nan), curves))
    for trace, ready in zip(problem.traces, prepared_traces):
        curves = band_curves(problem, trace, least_values, draws)
        frames.append(_panel(trace.label, trace.kind, ready.trace.unit, trace.time_ms,
                             trace.signal, curves))
    return pd.concat(frames, ignore_index=True)[list(COLUMNS)]


def _panel(panel, signal, unit, time, data, curves):
    import pandas as pd

    missing = np.full_like(np.asarray(time, dtype=float), np.nan)
    least = curves["least_squares"]
    return pd.DataFrame({"panel": panel, "signal": signal, "unit": unit or "", "time_ms": time,
                         "data": data, "least_squares": least,
                         "q05": curves.get("q05", missing), "median": curves.get("median", missing),
                         "q95": curves.get("q95", missing), "residual": data - least})
