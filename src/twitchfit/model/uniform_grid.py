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


@numba.njit(cache=True)
def _shape_time_major_kernel(time, step, k1, k2, k3, onset, calcium, out):
    # out has shape (n, m): at each time all walkers advance together, a loop over contiguous
    # arrays that the compiler vectorises. Before its onset a walker's state is zero, which the
    # recurrence keeps zero; its anchors (the first sample after the onset, then every
    # ANCHOR_EVERY samples) are events applied after the step of their sample.
    walkers, n = k1.shape[0], time.shape[0]
    a, b, c = np.empty(walkers), np.empty(walkers), np.empty(walkers)
    d, e, f = np.empty(walkers), np.empty(walkers), np.empty(walkers)
    permeability = np.zeros(walkers)
    calcium_state = np.zeros(walkers)
    force = np.zeros(walkers)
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
        if calcium:
            for m in range(walkers):
                out[i, m] = calcium_state[m]
        else:
            for m in range(walkers):
                out[i, m] = force[m]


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
    _shape_time_major_kernel(time, float(step), *arrays, signal == "calcium", out)
    return out.T
