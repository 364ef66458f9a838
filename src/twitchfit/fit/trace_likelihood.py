"""Sums of squared whitened residuals of a trace, in one pass per parameter set.

The log-likelihood of a trace needs only ``sum_t w_t^2``, the whitened residuals of
``data - (gain shape + baseline)`` squared and summed (:mod:`twitchfit.fit.noise` for white and
AR(1) noise, :mod:`twitchfit.fit.autoregressive` for AR(p)). NumPy would build the residuals, the
whitened residuals and their squares as separate (m, n) arrays; these compiled kernels read the
model's shape once, time-major (all walkers at one sample, then the next: the layout of
:func:`twitchfit.model.uniform_grid.shape_matrix_uniform`), and add each walker's squares in time
order. Nothing here knows about twitch models.
"""
from __future__ import annotations

import math

import numba
import numpy as np


def per_set(value, m: int) -> np.ndarray:
    """``value`` (a float or an array (m,)) as a contiguous float64 array (m,); no copy when it
    already is one (this runs once per likelihood call and argument)."""
    if isinstance(value, np.ndarray) and value.shape == (m,) and value.dtype == np.float64:
        # a column of the ensemble is strided: one copy, no broadcasting (np.broadcast_to costs
        # several times the copy)
        return value if value.flags.c_contiguous else np.ascontiguousarray(value)
    if isinstance(value, float):
        return np.full(m, value)
    return np.ascontiguousarray(np.broadcast_to(np.asarray(value, dtype=np.float64), (m,)))


@numba.njit(cache=True)
def _ar1_sums(shape, gain, baseline, signal, phi, previous, out):
    # shape is time-major, (n, m): the loops over walkers run over contiguous arrays and are
    # vectorised; each walker's sum is still added in time order.
    n, walkers = shape.shape
    for m in range(walkers):
        e = signal[0] - (gain[m] * shape[0, m] + baseline[m])
        w = math.sqrt(1.0 - phi[m] * phi[m]) * e
        previous[m] = e
        out[m] = w * w
    for i in range(1, n):
        for m in range(walkers):
            e = signal[i] - (gain[m] * shape[i, m] + baseline[m])
            w = e - phi[m] * previous[m]
            previous[m] = e
            out[m] += w * w


@numba.njit(cache=True)
def _white_sums(shape, gain, baseline, signal, out):
    # As _ar1_sums with phi = 0, without the previous residual.
    n, walkers = shape.shape
    for m in range(walkers):
        out[m] = 0.0
    for i in range(n):
        for m in range(walkers):
            e = signal[i] - (gain[m] * shape[i, m] + baseline[m])
            out[m] += e * e


@numba.njit(cache=True)
def _ar_sums(shape, gain, baseline, signal, coefficients, start, residuals, out):
    n, walkers = shape.shape
    p = coefficients.shape[0]
    for i in range(n):
        for m in range(walkers):
            residuals[i, m] = signal[i] - (gain[m] * shape[i, m] + baseline[m])
    out[:] = 0.0
    for t in range(min(p, n)):
        for m in range(walkers):
            w = 0.0
            for j in range(t + 1):
                w += start[t, j] * residuals[j, m]
            out[m] += w * w
    for t in range(p, n):
        for m in range(walkers):
            w = residuals[t, m]
            for k in range(p):
                w -= coefficients[k] * residuals[t - 1 - k, m]
            out[m] += w * w


def whitened_sum_of_squares(shape, gain, baseline, signal, phi=None, process=None) -> np.ndarray:
    """``sum_t w_t^2`` of the whitened residuals ``data - (gain shape + baseline)``, per set.

    Parameters
    ----------
    shape : ndarray, shape (m, n)
        The model's signal per unit gain at the trace's times; fastest Fortran-ordered (the
        transpose of a time-major array), otherwise copied so.
    gain, baseline : ndarray, shape (m,), signal units (gain: per unit shape)
    signal : ndarray, shape (n,), signal units
    phi : ndarray, shape (m,), optional
        AR(1) coefficients (:func:`twitchfit.fit.noise.whiten`); None: white noise.
    process : twitchfit.fit.autoregressive.ARProcess, optional
        AR(p) noise with fixed coefficients, instead of ``phi``
        (:meth:`~twitchfit.fit.autoregressive.ARProcess.whiten`).

    Returns
    -------
    ndarray, shape (m,), signal units squared
        Equal to ``np.sum(w * w, axis=1)`` of the NumPy whitening to rounding (``n`` ulps at
        most; NumPy sums pairwise).
    """
    time_major = np.ascontiguousarray(np.asarray(shape, dtype=np.float64).T)  # a view if it can
    m = time_major.shape[1]
    gain, baseline = per_set(gain, m), per_set(baseline, m)
    signal = np.ascontiguousarray(signal, dtype=np.float64)
    out = np.empty(m)
    if process is not None:
        _ar_sums(time_major, gain, baseline, signal,
                 np.asarray(process.coefficients, dtype=np.float64), process.start_matrix(),
                 np.empty_like(time_major), out)
        return out
    if phi is None:
        _white_sums(time_major, gain, baseline, signal, out)
    else:
        _ar1_sums(time_major, gain, baseline, signal, per_set(phi, m), np.empty(m), out)
    return out
