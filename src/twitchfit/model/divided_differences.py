"""Divided differences of the exponential function at any number of points, exact where they meet.

The impulse response of a linear chain of first-order stages with rates ``k_1 ... k_n`` is
``t^(n-1) e[-k_1 t, ..., -k_n t]``, the divided difference of ``exp`` of order ``n - 1``
(:mod:`twitchfit.model.chain`; the cascade's three-point case is specialised in
:mod:`twitchfit.model.closed_form`). The textbook sum ``sum_i exp(x_i) / prod_(j != i) (x_i - x_j)``
divides by zero at equal points and cancels catastrophically near them. Here the points are sorted
and shifted by their largest, and the divided-difference table is built level by level: an entry
whose points spread by less than :data:`SERIES_SPREAD` is the Taylor series about their mean in
complete homogeneous symmetric polynomials (McCurdy, Ng & Parlett, Math. Comp. 43, 1984),
``e[y] = exp(mu) sum_j h_j(y - mu) / (j + L)!``, exact at coinciding points; a wider entry is the
recurrence ``(e[y_(i+1..i+L)] - e[y_(i..i+L-1)]) / (y_(i+L) - y_i)``, whose two terms are ordered
(divided differences of exp increase in every point) and divided by at least one unit, so it loses
a few ulps at most.

Compiled with numba, scalar kernels only (at most :data:`MAX_POINTS` points). Mathematics only: no
fitting, no I/O.
"""
from __future__ import annotations

import math

import numba
import numpy as np

#: Largest number of points (a chain of at most 8 stages).
MAX_POINTS = 8
#: Spread of an entry's points below which it is summed as a Taylor series.
SERIES_SPREAD = 2.0
#: Terms of that series: points within 2 of their mean leave a truncation below 1e-18 relative
#: (2^32 / 32! ~ 2e-26); two units of spread bound the recurrence's loss at a few ulps per level.
SERIES_TERMS = 32


@numba.njit(cache=True)
def _series(y, first, count, mean, h):
    """``exp(-mean) e[y_first .. y_(first+count-1)]`` by the series about ``mean`` (``h``: a
    workspace of :data:`SERIES_TERMS`)."""
    order = count - 1
    h[0] = 1.0
    base = y[first] - mean
    for j in range(1, SERIES_TERMS):
        h[j] = h[j - 1] * base
    for i in range(first + 1, first + count):
        v = y[i] - mean
        for j in range(1, SERIES_TERMS):
            h[j] += v * h[j - 1]
    factorial = 1.0
    for j in range(2, order + 1):
        factorial *= j
    total = 0.0
    for j in range(SERIES_TERMS):
        total += h[j] / factorial
        factorial *= j + order + 1
    return total


@numba.njit(cache=True)
def scaled_divided_difference(y, count, table, h):
    """``e[y_0, ..., y_(count-1)] * exp(-max y)``, sorting the first ``count`` entries of ``y``
    in place.

    Parameters
    ----------
    y : ndarray, shape (>= count,)
        Real points, any order; sorted ascending and shifted by their largest on return.
    count : int
        How many, 1 to :data:`MAX_POINTS`.
    table, h : ndarray
        Workspaces of at least ``count`` and :data:`SERIES_TERMS` entries.

    Returns
    -------
    float
        Positive; ``1 / (count - 1)!`` when all points coincide.
    """
    for i in range(1, count):  # insertion sort: at most 8 points
        value = y[i]
        j = i - 1
        while j >= 0 and y[j] > value:
            y[j + 1] = y[j]
            j -= 1
        y[j + 1] = value
    top = y[count - 1]
    for i in range(count):
        y[i] -= top
    if y[count - 1] - y[0] < SERIES_SPREAD:
        mean = 0.0
        for i in range(count):
            mean += y[i]
        mean /= count
        return math.exp(mean) * _series(y, 0, count, mean, h)
    for i in range(count):
        table[i] = math.exp(y[i])
    for level in range(1, count):
        for i in range(count - level):
            spread = y[i + level] - y[i]
            if spread < SERIES_SPREAD:
                mean = 0.0
                for j in range(i, i + level + 1):
                    mean += y[j]
                mean /= level + 1
                table[i] = math.exp(mean) * _series(y, i, level + 1, mean, h)
            else:
                table[i] = (table[i + 1] - table[i]) / spread
    return table[0]


@numba.njit(cache=True)
def workspace():
    """Scratch arrays for :func:`chain_stage` (allocate once per kernel call, not per point)."""
    return np.empty(MAX_POINTS), np.empty(MAX_POINTS), np.empty(SERIES_TERMS)


@numba.njit(cache=True)
def log_chain_stage(rates, count, t, work):
    """``log`` of :func:`chain_stage` at ``t > 0``: finite where the state itself underflows
    (the scaled divided difference is at least about ``1 / spread^(count-1)``)."""
    points, table, h = work
    slowest = rates[0]
    for i in range(count):
        points[i] = -rates[i] * t
        slowest = min(slowest, rates[i])
    return ((count - 1) * math.log(t) - slowest * t
            + math.log(scaled_divided_difference(points, count, table, h)))


@numba.njit(cache=True)
def chain_stage(rates, count, t, work):
    """State of stage ``count`` of a unit chain at ``t`` (ms): ``t^(count-1) e[-k_1 t .. -k_count
    t]``, zero for ``t <= 0``.

    The chain is ``x_1' = -k_1 x_1, x_1(0) = 1; x_i' = x_(i-1) - k_i x_i``; ``rates`` holds
    ``k_1 ..`` (1/ms), ``work`` is :func:`workspace`.
    """
    if t <= 0.0:
        return 0.0
    return math.exp(log_chain_stage(rates, count, t, work))
