"""One step of a safeguarded Newton iteration for a root in a bracket, compiled, for features.

The models whose features have no closed form (:mod:`twitchfit.model.chain`,
:mod:`twitchfit.model.two_component`) find their contraction time and half-relaxation point as the
single sign change, from positive to negative, of a function in a bracket. Newton's step is taken
where it stays inside the bracket (which shrinks with every evaluation), bisection otherwise:
quadratic convergence from a good start, never worse than bisection. The caller loops::

    x = 0.5 * (low + high)
    for _ in range(MAX_ITERATIONS):
        value, slope = f(x)
        x, low, high, done = newton_step(x, value, slope, low, high)
        if done:
            break

(a step function rather than a solver taking ``f``: numba caches it, and each model's loop inlines
its own function). Mathematics only.
"""
from __future__ import annotations

import numba

#: Iterations at most (bisection alone reaches double precision of a bracket in ~60).
MAX_ITERATIONS = 200
#: The iteration stops when the bracket or the Newton step is below this, relative to the root.
RELATIVE_TOLERANCE = 4e-16


@numba.njit(cache=True, inline="always")
def newton_step(x, value, slope, low, high):
    """The next iterate for a function positive at ``low`` and negative at ``high``.

    Parameters
    ----------
    x : float
        The current iterate, inside ``[low, high]``.
    value, slope : float
        The function and its derivative at ``x``.
    low, high : float
        The bracket.

    Returns
    -------
    x, low, high : float
        The next iterate and the shrunk bracket.
    done : bool
        Whether ``x`` is the root to :data:`RELATIVE_TOLERANCE`.
    """
    if value > 0.0:
        low = x
    elif value < 0.0:
        high = x
    else:
        return x, low, high, True
    if slope < 0.0:
        step = value / slope
        candidate = x - step
        if low < candidate < high:
            return candidate, low, high, abs(step) <= RELATIVE_TOLERANCE * abs(candidate)
    middle = 0.5 * (low + high)
    return middle, low, high, high - low <= RELATIVE_TOLERANCE * abs(middle)
