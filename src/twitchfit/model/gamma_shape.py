"""The twitch ``t^m exp(-k t)``: its half-relaxation ratio as a function of the power m.

Three linear models share this shape: Raikova & Aladjov's (2002) twitch ``p t^m exp(-k t)``
(:mod:`.raikova`), Fuglevand et al.'s (1993) ``P (t/T) exp(1 - t/T)`` (its m = 1,
:mod:`.fuglevand`) and a chain of n equal stages (m = n - 1, :mod:`.chain`, the chain's
most symmetric and so its least skewed twitch). Its peak is at ``t_c = m / k``; with ``t = t_c
(1 + u)`` the decay is ``F / F_peak = exp(m (log(1 + u) - u))``, so the half point is the root
``u > 0`` of ``log1p(u) - u + log(2) / m = 0`` and ``t_half / t_c = u``, whatever k. That function
of u is concave and decreasing, so Newton's iterates from the right of the root approach it
monotonically. Mathematics only.
"""
from __future__ import annotations

import math

import numpy as np

_LN2 = math.log(2.0)


def half_relaxation_ratio(power):
    """``t_half / t_c`` of ``t^m exp(-k t)``, decreasing in m from infinity (m -> 0) to 0.

    Parameters
    ----------
    power : float or array_like
        m > 0.

    Returns
    -------
    float or ndarray
        The ratio u, to a few ulps (float for a scalar).

    Examples
    --------
    m = 2 (three equal rates) gives the cascade's minimum 1.07796.
    """
    m = np.asarray(power, dtype=float)
    c = _LN2 / m
    u = 2.0 * c + 2.0 * np.sqrt(2.0 * c) + 2.0
    for _ in range(60):  # make sure of starting on the right of the root (h(u) < 0)
        right = np.log1p(u) - u + c < 0.0
        if right.all():
            break
        u = np.where(right, u, 2.0 * u)
    for _ in range(100):
        value = np.log1p(u) - u + c
        step = value / (-u / (1.0 + u))
        u = u - step
        if np.all(np.abs(step) <= 4e-16 * u):
            break
    return float(u) if u.ndim == 0 else u


def power_for_ratio(ratio):
    """The power m whose twitch ``t^m exp(-k t)`` has ``t_half / t_c = ratio`` (inverse of
    :func:`half_relaxation_ratio`): ``m = log(2) / (u - log1p(u))`` in closed form.

    Parameters
    ----------
    ratio : float or array_like
        u > 0.

    Returns
    -------
    float or ndarray
    """
    u = np.asarray(ratio, dtype=float)
    m = _LN2 / (u - np.log1p(u))
    return float(m) if m.ndim == 0 else m
