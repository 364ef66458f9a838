"""The cooperative model's equations, compiled: one stimulus, one step between stimuli, dF/dt.

Pure numerics for :mod:`twitchfit.model.pulse_integration` (which runs them through a train and
reads the features); what the model means to a fit is :mod:`twitchfit.model.cooperative`, whose
docstring gives the equations and the method. State: 0 the SR permeability P, 1 the calcium per
unit release q (ms), 2 the force shape s, 3 the last stimulus (ms), 4 the cached sub-step, 5-28 its
coefficients. Parameter row: :data:`ROW`.
"""
from __future__ import annotations

import math

import numba
import numpy as np

#: The kernels' parameter row.
ROW = ("k1", "k2", "k3", "c50", "n_hill")
_NODES = np.array([0.5 - 0.5 * 0.9061798459386640, 0.5 - 0.5 * 0.5384693101056831, 0.5,
                   0.5 + 0.5 * 0.5384693101056831, 0.5 + 0.5 * 0.9061798459386640])
_WEIGHTS = np.array([0.2369268850561891, 0.4786286704993665, 0.5688888888888889,
                     0.4786286704993665, 0.2369268850561891]) / 2.0
#: An activation integral below this fraction of the force is negligible.
_NEGLIGIBLE = 1e-17
#: Largest sub-step, in units of 1 / ((k2 + k1 min(1, P / (k1 q))) max(1, n_hill / 2)).
_SUB_STEP = 0.25
# State layout: 0 P, 1 q, 2 s, 3 last stimulus, 4 cached sub-step, 5.. coefficients.
_CACHE = 4


@numba.njit(cache=True, inline="always", error_model="numpy")
def _calcium_step(k1, k2, tau):
    """``(e^(-k1 tau), e^(-k2 tau), (e^(-k2 tau) - e^(-k1 tau)) / (k1 - k2))``;
    exact at k1 = k2."""
    z = (k2 - k1) * tau
    ratio = 1.0 if z == 0.0 else math.expm1(z) / z
    e2 = math.exp(-k2 * tau)
    return math.exp(-k1 * tau), e2, tau * e2 * ratio


@numba.njit(cache=True, inline="always", error_model="numpy")
def hill(x, n):
    """``x^n / (1 + x^n)`` for ``x >= 0``, without overflow."""
    if x <= 0.0:
        return 0.0
    if x < 1.0:
        r = x ** n
        return r / (1.0 + r)
    return 1.0 / (1.0 + x ** (-n))


@numba.njit(cache=True, error_model="numpy")
def _coefficients(state, h, k1, k2, k3):
    for j in range(5):
        tau = _NODES[j] * h
        a, b, d = _calcium_step(k1, k2, tau)
        state[5 + 4 * j] = a
        state[6 + 4 * j] = b
        state[7 + 4 * j] = d
        state[8 + 4 * j] = _WEIGHTS[j] * h * math.exp(-k3 * (h - tau))
    a, b, d = _calcium_step(k1, k2, h)
    state[25] = a
    state[26] = b
    state[27] = d
    state[28] = math.exp(-k3 * h)
    state[_CACHE] = h


@numba.njit(cache=True, error_model="numpy")
def _steps(state, duration, parameters):
    k1, k2, k3, c50, n = parameters[0], parameters[1], parameters[2], parameters[3], parameters[4]
    # The activation varies at about k2 plus k1 while release lasts (P comparable to k1 q).
    p, q = state[0], state[1]
    release = 1.0 if p >= k1 * q else p / (k1 * q)
    rate = (k2 + k1 * release) * max(1.0, 0.5 * n)
    count = max(1, int(math.ceil(duration * rate / _SUB_STEP)))
    if p <= k2 * q and duration * c50 * hill(q / c50, n) <= _NEGLIGIBLE * state[2]:
        # Calcium falling and its activation negligible over the whole step: one step (its
        # quadrature error is far below the force's rounding).
        count = 1
    h = duration / count
    if state[_CACHE] != h:
        _coefficients(state, h, k1, k2, k3)
    s = state[2]
    for _ in range(count):
        source = 0.0
        for j in range(5):
            q_node = q * state[6 + 4 * j] + p * state[7 + 4 * j]
            source += state[8 + 4 * j] * c50 * hill(q_node / c50, n)
        s = state[28] * s + source
        q = q * state[26] + p * state[27]
        p = p * state[25]
    state[0], state[1], state[2] = p, q, s


@numba.njit(cache=True, error_model="numpy")
def advance(state, duration, parameters):
    """The state ``duration`` ms later, with no stimulus in between (at rest: graded by
    :mod:`.pulse_integration`)."""
    if duration > 0.0:
        _steps(state, duration, parameters)


@numba.njit(cache=True, error_model="numpy")
def stimulate(state, parameters, time):
    """One stimulus: the SR permeability P gains one release."""
    state[0] += 1.0
    state[3] = time


@numba.njit(cache=True, error_model="numpy")
def force_rate(state, parameters):
    """``s' = c50 h(q / c50) - k3 s``."""
    c50 = parameters[3]
    return c50 * hill(state[1] / c50, parameters[4]) - parameters[2] * state[2]


def horizon(k1, k2, k3, c50):
    """How long to follow a twitch (ms): 40 slowest time constants, more while saturated."""
    slowest = np.minimum(np.minimum(k1, k2), k3)
    calcium_peak = 1.0 / np.maximum(k1, k2)
    return (40.0 + 2.0 * np.log1p(calcium_peak / c50)) / slowest
