"""Integrating a nonlinear twitch model through a train of stimuli, for an ensemble of walkers.

A nonlinear model's equations (:mod:`.cooperative_equations`, :mod:`.ding2003_equations`) are three
compiled functions of its own state vector and parameter row:

- ``stimulate(state, parameters, time)``: what one stimulus at ``time`` (ms) does to the state;
- ``advance(state, duration, parameters)``: the state ``duration`` ms later with no stimulus in
  between (the model's own verified one-step method; the calcium stages in closed form);
- ``force_rate(state, parameters)``: dF/dt of the force shape at the state (for the cubic Hermite
  dense output the features are read from).

The state vector holds the physical state in its first three entries (release, calcium,
force per unit gain) and whatever the model caches after them (step coefficients, the time of
the last stimulus). This module runs them: every walker through the sorted sample times with the
stimuli inserted exactly at their times (:func:`train_shape`), and the twitch features of one
stimulus by dense evaluation with refinement (:func:`twitch_features`): the force on a coarse
grid locates the peak and the half-relaxation crossing, the state is re-integrated on a grid 256
times finer around each, and the peak (a root of the cubic Hermite interpolant's derivative) and
the crossing (a root of the interpolant minus half the peak) are solved on it.

The kernels name the model by an index (:data:`COOPERATIVE`, :data:`DING2003`) and call its
functions through :func:`_stimulate`, :func:`_advance` and :func:`_force_rate`: compiled code that
takes functions as arguments is not cached by numba, and this is. Numba's cache checks only this
file's time stamp: after editing an equations module, touch this file (or clear ``__pycache__``)
or the cached kernels keep the old equations.
"""
from __future__ import annotations

import numba
import numpy as np

from . import cooperative_equations, ding2003_equations

#: Model indices for the kernels.
COOPERATIVE = 0
DING2003 = 1

#: Halvings of the first step after a stimulus from rest.
GRADING_LEVELS = 30
#: Length of every model's state vector (physical state and cache).
STATE_SIZE = 40
#: Coarse grid points per walker for the features.
COARSE_POINTS = 513
#: Evenly spaced blocks of the coarse grid.
_BLOCKS = 4
#: Fine sub-intervals of a coarse interval where a feature is refined.
REFINE_POINTS = 256


@numba.njit(cache=True, inline="always", error_model="numpy")
def _stimulate(kind, state, parameters, time):
    if kind == COOPERATIVE:
        cooperative_equations.stimulate(state, parameters, time)
    else:
        ding2003_equations.stimulate(state, parameters, time)


@numba.njit(cache=True, inline="always", error_model="numpy")
def _advance_model(kind, state, duration, parameters):
    if kind == COOPERATIVE:
        cooperative_equations.advance(state, duration, parameters)
    else:
        ding2003_equations.advance(state, duration, parameters)


@numba.njit(cache=True, error_model="numpy")
def _advance(kind, state, duration, parameters):
    """Advance; the first step after a stimulus from rest (release, no calcium yet) is graded in
    pieces halving towards the stimulus, where the activation is least smooth (``t^n`` with a
    non-integer Hill coefficient; a very sensitive ``km``)."""
    if duration <= 0.0:
        return
    if state[1] == 0.0 and state[0] > 0.0:
        done = duration * 0.5 ** GRADING_LEVELS
        _advance_model(kind, state, done, parameters)
        while done < 0.5 * duration:
            _advance_model(kind, state, done, parameters)
            done *= 2.0
        _advance_model(kind, state, duration - done, parameters)
        return
    _advance_model(kind, state, duration, parameters)


@numba.njit(cache=True, inline="always", error_model="numpy")
def _force_rate(kind, state, parameters):
    if kind == COOPERATIVE:
        return cooperative_equations.force_rate(state, parameters)
    return ding2003_equations.force_rate(state, parameters)



@numba.njit(cache=True, error_model="numpy")
def _walker(time, parameters, onset, stimuli, kind, force, calcium, column):
    """One walker's force and calcium shape at the sorted ``time`` into column ``column``."""
    state = np.zeros(STATE_SIZE)
    state[3] = -np.inf
    current = 0.0
    started = False
    next_stimulus = 0
    count = stimuli.shape[0]
    for i in range(time.shape[0]):
        target = time[i]
        while next_stimulus < count and onset + stimuli[next_stimulus] <= target:
            at = onset + stimuli[next_stimulus]
            if started and at > current:
                _advance(kind, state, at - current, parameters)
            _stimulate(kind, state, parameters, at)
            current = at
            started = True
            next_stimulus += 1
        if started and target > current:
            _advance(kind, state, target - current, parameters)
            current = target
        force[i, column] = state[2] if started else 0.0
        calcium[i, column] = state[1] if started else 0.0


@numba.njit(cache=True, error_model="numpy")
def _train_kernel(time, parameters, onset, stimuli, kind, force, calcium):
    for column in range(parameters.shape[0]):
        _walker(time, parameters[column], onset[column], stimuli, kind, force, calcium, column)


def train_shape(kind, time, parameters, onset, stimuli, out=None):
    """Force and calcium shape of every walker after a train of stimuli.

    Parameters
    ----------
    kind : int
        :data:`COOPERATIVE` or :data:`DING2003`.
    time : array_like, shape (n,), ms
        Times after the first stimulus, sorted ascending (any spacing).
    parameters : ndarray, shape (m, p)
        One row of model parameters per walker, in the model's order.
    onset : array_like, shape (m,), ms
        Latency from each stimulus to the model's response.
    stimuli : array_like, shape (s,), ms
        Stimulus times after the first, sorted ascending (``[0.0]`` for a single twitch).
    out : ndarray, shape (n, m), optional
        Where to write the force (C-contiguous, time-major).

    Returns
    -------
    force, calcium : ndarray, shape (m, n)
        The force per unit gain and the model's calcium signal (transposes of time-major arrays);
        zero before the first stimulus plus the onset.
    """
    time = np.ascontiguousarray(time, dtype=np.float64)
    parameters = np.ascontiguousarray(parameters, dtype=np.float64)
    m = parameters.shape[0]
    onset = np.ascontiguousarray(np.broadcast_to(np.asarray(onset, dtype=np.float64), (m,)))
    stimuli = np.ascontiguousarray(np.atleast_1d(np.asarray(stimuli, dtype=np.float64)))
    if time.size > 1 and np.any(np.diff(time) < 0.0):
        order = np.argsort(time, kind="stable")
        force, calcium = train_shape(kind, time[order], parameters, onset, stimuli)
        inverse = np.empty_like(order)
        inverse[order] = np.arange(order.size)
        return force[:, inverse], calcium[:, inverse]
    force = np.empty((time.size, m)) if out is None else out
    calcium = np.empty((time.size, m))
    _train_kernel(time, parameters, onset, np.sort(stimuli), kind, force, calcium)
    return force.T, calcium.T


@numba.njit(cache=True, error_model="numpy")
def _hermite(f0, d0, f1, d1, h, x):
    """Cubic Hermite interpolant on [0, h] with values f and slopes d at the ends, at x."""
    s = x / h
    h00 = (1.0 + 2.0 * s) * (1.0 - s) ** 2
    h10 = s * (1.0 - s) ** 2
    h01 = s * s * (3.0 - 2.0 * s)
    h11 = s * s * (s - 1.0)
    return h00 * f0 + h10 * h * d0 + h01 * f1 + h11 * h * d1


@numba.njit(cache=True, error_model="numpy")
def _hermite_slope(f0, d0, f1, d1, h, x):
    s = x / h
    return (6.0 * s * s - 6.0 * s) * (f0 - f1) / h + (3.0 * s * s - 4.0 * s + 1.0) * d0 \
        + (3.0 * s * s - 2.0 * s) * d1


@numba.njit(cache=True, error_model="numpy")
def _fine(state, width, parameters, kind, values, slopes):
    """Re-integrate from ``state`` (copied) over ``width`` ms in REFINE_POINTS steps."""
    work = state.copy()
    step = width / REFINE_POINTS
    values[0] = work[2]
    slopes[0] = _force_rate(kind, work, parameters)
    for i in range(1, REFINE_POINTS + 1):
        _advance(kind, work, step, parameters)
        values[i] = work[2]
        slopes[i] = _force_rate(kind, work, parameters)
    return step


@numba.njit(cache=True, error_model="numpy")
def _bisect_hermite(f0, d0, f1, d1, h, level, slope):
    """Root in [0, h] of the interpolant minus ``level`` (``slope``: of its derivative instead)."""
    low, high = 0.0, h
    if slope:
        g_low = _hermite_slope(f0, d0, f1, d1, h, low)
    else:
        g_low = _hermite(f0, d0, f1, d1, h, low) - level
    for _ in range(200):
        mid = 0.5 * (low + high)
        if mid <= low or mid >= high:
            break
        g = (_hermite_slope(f0, d0, f1, d1, h, mid) if slope
             else _hermite(f0, d0, f1, d1, h, mid) - level)
        if (g > 0.0) == (g_low > 0.0):
            low, g_low = mid, g
        else:
            high = mid
    return 0.5 * (low + high)


@numba.njit(cache=True, error_model="numpy")
def _features_walker(parameters, horizon, kind, out):
    """t_c, t_half, f_peak, impulse of one walker's single twitch into ``out[0:4]``."""
    n = COARSE_POINTS
    # Evenly spaced blocks, each 8 times as long as the one before (fine over the rise, coarser in
    # the tail); the steps of a block share their coefficients.
    times = np.empty(n)
    block = (n - 1) // _BLOCKS
    start = 0.0
    for b in range(_BLOCKS):
        end = horizon * 8.0 ** (b + 1 - _BLOCKS)
        for j in range(block):
            times[b * block + j] = start + (end - start) * j / block
        start = end
    for i in range(_BLOCKS * block, n):
        times[i] = horizon
    states = np.zeros((n, STATE_SIZE))
    state = np.zeros(STATE_SIZE)
    state[3] = -np.inf
    _stimulate(kind, state, parameters, 0.0)
    values = np.empty(n)
    slopes = np.empty(n)
    for i in range(n):
        if i > 0:
            _advance(kind, state, times[i] - times[i - 1], parameters)
        states[i] = state
        values[i] = state[2]
        slopes[i] = _force_rate(kind, state, parameters)
    peak_index = 0
    for i in range(n):
        if values[i] > values[peak_index]:
            peak_index = i
    impulse = 0.0
    for i in range(n - 1):
        step = times[i + 1] - times[i]
        impulse += 0.5 * step * (values[i] + values[i + 1]) \
            + step * step * (slopes[i] - slopes[i + 1]) / 12.0
    if values[n - 1] > 0.0 and slopes[n - 1] < 0.0:
        impulse += values[n - 1] * values[n - 1] / -slopes[n - 1]
    fine_values = np.empty(REFINE_POINTS + 1)
    fine_slopes = np.empty(REFINE_POINTS + 1)
    # The peak: inside [t_(i-1), t_(i+1)] around the largest coarse value.
    first = max(peak_index - 1, 0)
    last = min(peak_index + 1, n - 1)
    fine = _fine(states[first], times[last] - times[first], parameters, kind, fine_values,
                 fine_slopes)
    t_c = times[first]
    f_peak = fine_values[0]
    for j in range(REFINE_POINTS):
        if fine_slopes[j] >= 0.0 and fine_slopes[j + 1] < 0.0:
            x = _bisect_hermite(fine_values[j], fine_slopes[j], fine_values[j + 1],
                                fine_slopes[j + 1], fine, 0.0, True)
            t_c = times[first] + j * fine + x
            f_peak = _hermite(fine_values[j], fine_slopes[j], fine_values[j + 1],
                              fine_slopes[j + 1], fine, x)
            break
    half = 0.5 * f_peak
    crossing = -1
    for i in range(max(peak_index, 1), n):
        if values[i] < half:
            crossing = i
            break
    t_half = np.nan
    if crossing > 0:
        fine = _fine(states[crossing - 1], times[crossing] - times[crossing - 1], parameters,
                     kind, fine_values, fine_slopes)
        for j in range(REFINE_POINTS):
            if fine_values[j] >= half and fine_values[j + 1] < half:
                x = _bisect_hermite(fine_values[j], fine_slopes[j], fine_values[j + 1],
                                    fine_slopes[j + 1], fine, half, False)
                t_half = times[crossing - 1] + j * fine + x - t_c
                break
    out[0] = t_c
    out[1] = t_half
    out[2] = f_peak
    out[3] = impulse


@numba.njit(cache=True, error_model="numpy")
def _features_kernel(parameters, horizons, kind, out):
    for column in range(parameters.shape[0]):
        _features_walker(parameters[column], horizons[column], kind, out[column])


def twitch_features(kind, parameters, horizons) -> dict:
    """Features of the twitch after one stimulus, per walker (from the model's start).

    Parameters
    ----------
    kind : int
        :data:`COOPERATIVE` or :data:`DING2003`.
    parameters : ndarray, shape (m, p)
    horizons : ndarray, shape (m,), ms
        How long to follow each twitch: long enough for the force to have decayed to a negligible
        fraction of its peak (the impulse adds an exponential tail beyond it).

    Returns
    -------
    dict
        ``t_c`` (ms from the model's start), ``t_half`` (ms after the peak; NaN if the force does
        not fall to half within the horizon), ``f_peak`` and ``impulse`` (per unit gain), arrays
        (m,).
    """
    parameters = np.ascontiguousarray(np.atleast_2d(parameters), dtype=np.float64)
    horizons = np.ascontiguousarray(np.broadcast_to(horizons, (parameters.shape[0],)),
                                    dtype=np.float64)
    out = np.empty((parameters.shape[0], 4))
    _features_kernel(parameters, horizons, kind, out)
    return {"t_c": out[:, 0], "t_half": out[:, 1], "f_peak": out[:, 2], "impulse": out[:, 3]}


def ratio_range(kind, parameter_grid, horizons) -> tuple[float, float]:
    """Smallest and largest ``t_half / t_c`` over a grid of parameter rows (NaN rows ignored).

    Parameters
    ----------
    kind : int
    parameter_grid : ndarray, shape (g, p)
    horizons : ndarray, shape (g,), ms

    Returns
    -------
    (float, float)
    """
    features = twitch_features(kind, parameter_grid, horizons)
    ratio = features["t_half"] / features["t_c"]
    ratio = ratio[np.isfinite(ratio)]
    return float(np.min(ratio)), float(np.max(ratio))


def stack_parameters(values: dict, names, m: int) -> np.ndarray:
    """Rows ``(m, len(names))`` of the named values (floats or arrays (m,)), for the kernels."""
    return np.stack([np.broadcast_to(np.asarray(values[name], dtype=float), (m,))
                     for name in names], axis=1)


def ensemble_size(values: dict, onset) -> int:
    """Number of parameter sets: the length of ``onset`` or of any array among ``values``."""
    if np.ndim(onset):
        return int(np.shape(onset)[0])
    for value in values.values():
        if np.ndim(value):
            return int(np.shape(value)[0])
    return 1

