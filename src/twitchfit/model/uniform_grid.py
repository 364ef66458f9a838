"""The cascade's exact solution on an evenly spaced time grid, advanced by its transition matrix.

A recording's samples are evenly spaced, so the exponentials of the closed form
(:mod:`twitchfit.model.closed_form`) need not be evaluated at every sample: the linear cascade maps
its state ``x = (P, C, F)`` at ``s`` to its state at ``s + dt`` exactly by the matrix
``M = expm(A dt)``::

    P(s + dt) = a P(s)
    C(s + dt) = b P(s) + c C(s)
    F(s + dt) = d P(s) + e C(s) + f F(s)

with ``a, c, f = exp(-k1 dt), exp(-k2 dt), exp(-k3 dt)``, ``b = dt e[-k1 dt, -k2 dt]``,
``e = dt e[-k2 dt, -k3 dt]`` and ``d = dt^2 e[-k1 dt, -k2 dt, -k3 dt]`` (unit ``k1_star``,
``k2_star``, ``p0``: the shape). The divided differences are those of the closed form, exact at
equal and nearly equal rates; every entry of ``M`` and every state is positive, so a step adds
positive terms and cannot cancel: the relative error grows by a few ulps per step. The state is
re-anchored on the closed form (:func:`twitchfit.model.closed_form.state_at`) at the first sample
after the onset and every :data:`ANCHOR_EVERY` samples after it, which bounds the relative error
at about ``ANCHOR_EVERY`` times a few ulps (2e-13; 1e-13 measured over 1,500 samples) on top of
the closed form's own. A step costs six multiplications and three additions instead of three
exponentials and a divided difference.

Only mathematics: no fitting, no I/O.
"""
from __future__ import annotations

import math

import numba
import numpy as np

from .closed_form import scaled_dd2, scaled_dd3, state_at

#: Samples between re-anchorings of the recurrence on the closed form.
ANCHOR_EVERY = 512


#: What :func:`_uniform_kernel` does with the shape: store it, or add up the squared residuals
#: of white or AR(1) noise.
_STORE, _WHITE_SUMS, _AR1_SUMS = 0, 1, 2
_NO_STORE = np.empty((0, 0))


@numba.njit(cache=True)
def _uniform_kernel(time, step, k1, k2, k3, onset, calcium, mode, out, gain, baseline, data, phi,
                    sums):
    # At each time all walkers advance together, a loop over contiguous arrays that the compiler
    # vectorises (the state arrays are this function's own, so they alias nothing). Before its
    # onset a walker's state is zero, which the recurrence keeps zero; its anchors (the first
    # sample after the onset, then every ANCHOR_EVERY samples) are events applied after the step
    # of their sample. mode _STORE writes the shape to out (n, m), time-major; the others leave
    # out alone and add each sample's residual e = data - (gain shape + baseline), whitened
    # (AR(1): w = e - phi e_previous, the first scaled by sqrt(1 - phi^2); white: w = e), squared,
    # to the walker's sum in time order: the operations of fit/trace_likelihood.py's kernels on
    # the stored shape, in the same order, so the sums are theirs bit for bit.
    walkers, n = k1.shape[0], time.shape[0]
    a, b, c = np.empty(walkers), np.empty(walkers), np.empty(walkers)
    d, e, f = np.empty(walkers), np.empty(walkers), np.empty(walkers)
    permeability = np.zeros(walkers)
    calcium_state = np.zeros(walkers)
    force = np.zeros(walkers)
    total = np.zeros(walkers)
    previous = np.zeros(walkers)
    event_sample = np.empty(walkers * (n // ANCHOR_EVERY + 1), dtype=np.int64)
    event_walker = np.empty_like(event_sample)
    events = 0
    for m in range(walkers):
        ka, kb, kc = k1[m], k2[m], k3[m]
        a[m] = math.exp(-ka * step)
        b[m] = step * math.exp(-min(ka, kb) * step) * scaled_dd2(ka, kb, step)
        c[m] = math.exp(-kb * step)
        d[m] = step * step * math.exp(-min(ka, kb, kc) * step) * scaled_dd3(ka, kb, kc, step)
        e[m] = step * math.exp(-min(kb, kc) * step) * scaled_dd2(kb, kc, step)
        f[m] = math.exp(-kc * step)
        i = 0
        while i < n and time[i] - onset[m] <= 0.0:
            i += 1
        while i < n:
            event_sample[events] = i
            event_walker[events] = m
            events += 1
            i += ANCHOR_EVERY
    order = np.argsort(event_sample[:events], kind="mergesort")
    next_event = 0
    for i in range(n):
        for m in range(walkers):
            p, ca = permeability[m], calcium_state[m]
            force[m] = d[m] * p + e[m] * ca + f[m] * force[m]
            calcium_state[m] = b[m] * p + c[m] * ca
            permeability[m] = a[m] * p
        while next_event < events and event_sample[order[next_event]] == i:
            m = event_walker[order[next_event]]
            permeability[m], calcium_state[m], force[m] = state_at(
                time[i] - onset[m], k1[m], 1.0, k2[m], 1.0, k3[m], 1.0)
            next_event += 1
        if mode == _STORE:
            if calcium:
                for m in range(walkers):
                    out[i, m] = calcium_state[m]
            else:
                for m in range(walkers):
                    out[i, m] = force[m]
            continue
        state = calcium_state if calcium else force
        if mode == _WHITE_SUMS:
            for m in range(walkers):
                residual = data[i] - (gain[m] * state[m] + baseline[m])
                total[m] += residual * residual
        elif i == 0:
            for m in range(walkers):
                residual = data[0] - (gain[m] * state[m] + baseline[m])
                whitened = math.sqrt(1.0 - phi[m] * phi[m]) * residual
                previous[m] = residual
                total[m] = whitened * whitened
        else:
            for m in range(walkers):
                residual = data[i] - (gain[m] * state[m] + baseline[m])
                whitened = residual - phi[m] * previous[m]
                previous[m] = residual
                total[m] += whitened * whitened
    if mode != _STORE:
        for m in range(walkers):
            sums[m] = total[m]


def uniform_step(time, rtol: float = 1e-9) -> float | None:
    """The spacing of an evenly spaced grid, ms, or None if ``time`` is not one.

    Parameters
    ----------
    time : ndarray, shape (n,), ms
    rtol : float
        Largest deviation of a spacing from their mean, relative to the mean.

    Returns
    -------
    float or None
        ``(time[-1] - time[0]) / (n - 1)`` where every spacing is within ``rtol`` of it (and
        positive); None for fewer than two samples or an uneven grid.
    """
    time = np.asarray(time, dtype=float)
    if time.ndim != 1 or time.size < 2:
        return None
    step = (time[-1] - time[0]) / (time.size - 1)
    if not step > 0.0 or not np.all(np.abs(np.diff(time) - step) <= rtol * step):
        return None
    return float(step)


def shape_matrix_uniform(time, step, k1, k2, k3, onset, signal="force", out=None):
    """:func:`twitchfit.model.closed_form.shape_matrix` on an evenly spaced grid, by the
    transition-matrix recurrence (see the module docstring).

    Parameters
    ----------
    time : ndarray, shape (n,), ms
        Evenly spaced times after the stimulus (:func:`uniform_step`); the recurrence is
        re-anchored at these very times.
    step : float, ms
        Their spacing.
    k1, k2, k3 : ndarray, shape (m,), 1/ms
        Rates, already checked to be finite and positive.
    onset : ndarray, shape (m,), ms
        Latency of the cascade's start; the shape is zero at and before it.
    signal : {"force", "calcium"}
        ``F / (p0 k1_star k2_star)`` or ``C / (p0 k1_star)``.
    out : ndarray, shape (n, m), optional
        Where to write (no allocation): a C-contiguous array, time-major.

    Returns
    -------
    ndarray, shape (m, n)
        Equal to the closed form's to about 1e-13 relative. It is the transpose of a time-major
        array (``out.T`` where ``out`` is given): Fortran-ordered.
    """
    time = np.ascontiguousarray(time, dtype=np.float64)
    arrays = [np.ascontiguousarray(a, dtype=np.float64) for a in (k1, k2, k3, onset)]
    if out is None:
        out = np.empty((time.shape[0], arrays[0].shape[0]))
    empty = np.empty(0)
    _uniform_kernel(time, float(step), *arrays, signal == "calcium", _STORE, out, empty, empty,
                    empty, empty, empty)
    return out.T


def sum_of_squares_uniform(time, step, k1, k2, k3, onset, gain, baseline, data, phi=None,
                           signal="force") -> np.ndarray:
    """``sum_t w_t^2`` of the residuals ``data - (gain shape + baseline)`` of
    :func:`shape_matrix_uniform`'s shape, whitened for AR(1) noise, without storing the shape.

    Parameters
    ----------
    time, step, k1, k2, k3, onset, signal
        As for :func:`shape_matrix_uniform` (``k1 .. onset``: C-contiguous float64 arrays (m,)).
    gain, baseline : ndarray, shape (m,), signal units (gain: per unit shape)
        C-contiguous float64.
    data : ndarray, shape (n,), signal units
        The recorded signal at ``time``, C-contiguous float64.
    phi : ndarray, shape (m,), optional
        AR(1) coefficients (whitening of :func:`twitchfit.fit.noise.whiten`); None: white noise.

    Returns
    -------
    ndarray, shape (m,), signal units squared
        Bit for bit :func:`twitchfit.fit.trace_likelihood.whitened_sum_of_squares` of the shape
        of :func:`shape_matrix_uniform` (the same operations in the same order); the shape's
        n x m array is never written.
    """
    sums = np.empty(k1.shape[0])
    _uniform_kernel(np.ascontiguousarray(time, dtype=np.float64), float(step), k1, k2, k3, onset,
                    signal == "calcium", _WHITE_SUMS if phi is None else _AR1_SUMS, _NO_STORE,
                    gain, baseline, data, k1 if phi is None else phi, sums)
    return sums


@numba.njit(cache=True)
def force_residual_sums(time, step, k1, k2, k3, onset, gain, baseline, data, phi, ar1, sums):
    """:func:`sum_of_squares_uniform` of the force for compiled callers: every argument an
    array as documented there (``phi`` read only when ``ar1`` is true), the sums written to
    ``sums`` (m,)."""
    _uniform_kernel(time, step, k1, k2, k3, onset, False, _AR1_SUMS if ar1 else _WHITE_SUMS,
                    np.empty((0, 0)), gain, baseline, data, phi, sums)
