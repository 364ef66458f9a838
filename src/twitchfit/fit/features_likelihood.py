"""The Gaussian log-likelihood of one features target, added to an ensemble's totals in one
compiled pass.

:meth:`twitchfit.fit.problem.Problem.log_likelihood` of a features target is, per walker,
``-1/2 sum_k ((predicted_k - value_k) / spread_k)^2 - sum_k log spread_k - K/2 log(2 pi)`` over
t_c, t_half and (where the target states it) f_peak. In NumPy that is a dozen array operations
on arrays of 32 numbers, whose per-call cost is most of the frog times fit's log-likelihood; here
it is one loop with the same operations in the same order, so the totals are the NumPy ones bit
for bit (``tests/test_features_likelihood.py``). Nothing here knows about twitch models.
"""
from __future__ import annotations

import numba


@numba.njit(cache=True)
def _add_target(t_c, t_half, f_peak, values, spreads, log_sigma, constant, total):
    count = values.shape[0]
    for m in range(total.shape[0]):
        z = (t_c[m] - values[0]) / spreads[0]
        squares = 0.0 + z * z
        z = (t_half[m] - values[1]) / spreads[1]
        squares = squares + z * z
        if count > 2:
            z = (f_peak[m] - values[2]) / spreads[2]
            squares = squares + z * z
        total[m] = total[m] + (-0.5 * squares - log_sigma - constant)


def add_features_target(total, predicted, values, spreads, log_sigma: float, constant: float):
    """Add one target's log-likelihood to ``total`` in place.

    Parameters
    ----------
    total : ndarray, shape (m,)
        The running totals (float64, C-contiguous), starting from zeros.
    predicted : dict of str to ndarray, shape (m,)
        ``t_c``, ``t_half`` and, with three values, ``f_peak`` per walker: C-contiguous float64
        arrays (:func:`twitchfit.fit.trace_likelihood.per_set`).
    values, spreads : ndarray, shape (2,) or (3,)
        The target's t_c, t_half[, f_peak] and their spreads.
    log_sigma : float
        ``sum_k log spread_k``.
    constant : float
        ``K/2 log(2 pi)``, computed by the caller as ``0.5 * K * log(2 pi)``.
    """
    f_peak = predicted["f_peak"] if values.shape[0] > 2 else predicted["t_c"]
    _add_target(predicted["t_c"], predicted["t_half"], f_peak, values, spreads, float(log_sigma),
                float(constant), total)
    return total


__all__ = ["add_features_target"]
