"""Twitch features by root finding on the exact solution: t_c, t_half, f_peak and the impulse.

The force ``F`` is the convolution of three exponential densities, hence log-concave and
unimodal. So

- the contraction time ``t_c`` is the single root of ``F'/F = k2_star C / F - k3`` (decreasing in
  t), and
- the half-relaxation point ``t_c + t_half`` is the single root after the peak of
  ``log F(t) - log(F_peak / 2)``, a concave decreasing function there.

Both are solved with Halley's method on scale-free ratios of the exact solution (``k1_star P / C``
and ``k2_star C / F``, which never overflow or underflow), kept inside a bracket with bisection as a
fall-back, to full double precision. Nothing is read off a sampled grid. For the half-relaxation
root, log-concavity gives a start on the left of the root (``t_c + ln 2 / k_slowest``). Each
iterate evaluates the solution's divided differences from two exponentials (see
:func:`_divided_differences`); a root takes about three iterates.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba
import numpy as np

from ..errors import ParameterError
from .closed_form import (
    SERIES_SPREAD,
    broadcast_flat,
    first_invalid,
    raise_invalid,
    scaled_dd2,
    scaled_dd3,
    sort3_descending,
)
from .parameters import PARAMETER_NAMES, PARAMETER_UNITS, resolve_parameters

_MAX_ITERATIONS = 100
_RELATIVE_TOLERANCE = 4e-16
#: Halley's method converges cubically: a relative step below this leaves an error far below 1e-16.
_HALLEY_STOP = 1e-7
_LN2 = math.log(2.0)


@numba.njit(cache=True, inline="always")
def _exp_and_expm1(z):
    """``(exp(z), exp(z) - 1)`` for ``z <= 0``, each to about an ulp, from one call: the one of
    ``exp`` and ``expm1`` whose result is the larger in magnitude, the other by adding or
    subtracting 1 (without cancellation: below ``-ln 2`` ``exp(z) < 1/2``, above it
    ``exp(z) >= 1/2``)."""
    if z < -_LN2:
        value = math.exp(z)
        return value, value - 1.0
    minus_one = math.expm1(z)
    return 1.0 + minus_one, minus_one


@numba.njit(cache=True, inline="always")
def _divided_differences(t, k1, k2, k3):
    """Return ``(m2, m3, decay1, decay3)`` at ``t > 0``.

    ``m2 = scaled_dd2(k1, k2, t)`` and ``m3 = scaled_dd3(k1, k2, k3, t)`` (see
    :mod:`twitchfit.model.closed_form`), ``decay1 = exp(-(k1 - min(k1, k2)) t)`` and ``decay3 =
    exp(-(min(k1, k2) - min(k1, k2, k3)) t)``. Where the rates spread by at least one unit of
    ``1/t`` (the divided-difference recurrence of ``scaled_dd3``) all four come from two
    exponentials: every exponent is ``-(middle - slow) t``, ``-(fast - middle) t`` or their sum,
    and ``expm1(x + y) = expm1(x) + expm1(y) + expm1(x) expm1(y)`` (terms of one sign apart from a
    product no larger than either, so a few ulps at most). Within a few ulps of the direct
    formulas (``tests/test_features.py``).
    """
    fast, middle, slow = sort3_descending(k1, k2, k3)
    spread = (fast - slow) * t
    if spread < SERIES_SPREAD:
        slow12 = min(k1, k2)
        return (scaled_dd2(k1, k2, t), scaled_dd3(k1, k2, k3, t),
                math.exp(-(k1 - slow12) * t), math.exp(-(slow12 - slow) * t))
    lower_exponent = -(middle - slow) * t
    upper_exponent = -(fast - middle) * t
    lower_exp, lower_m1 = _exp_and_expm1(lower_exponent)
    upper_exp, upper_m1 = _exp_and_expm1(upper_exponent)
    lower_phi = 1.0 if lower_exponent == 0.0 else lower_m1 / lower_exponent
    upper_phi = 1.0 if upper_exponent == 0.0 else upper_m1 / upper_exponent
    m3 = (lower_phi - lower_exp * upper_phi) / spread
    # |k1 - k2| is the difference of the two rates other than k3
    if k3 == slow:
        m2, pair_exp = upper_phi, upper_exp
    elif k3 == fast:
        m2, pair_exp = lower_phi, lower_exp
    else:
        m2 = (lower_m1 + upper_m1 + lower_m1 * upper_m1) / -spread
        pair_exp = lower_exp * upper_exp
    decay1 = pair_exp if k1 > k2 else 1.0
    decay3 = lower_exp if k3 < min(k1, k2) else 1.0
    return m2, m3, decay1, decay3


@numba.njit(cache=True, inline="always")
def _ratios(t, k1, k2, k3):
    """Return ``(Q, R, log_shape)`` at ``t > 0``.

    ``Q = k1_star P / C``, ``R = k2_star C / F`` (both 1/ms), and ``log_shape = log(F / (A t**2))``
    plus the slowest rate times t, where ``A = p0 k1_star k2_star``; all independent of k1_star,
    k2_star, p0.
    """
    m2, m3, decay1, decay3 = _divided_differences(t, k1, k2, k3)
    return decay1 / (t * m2), decay3 * m2 / (t * m3), math.log(m3)


@numba.njit(cache=True, inline="always")
def _log_force_shape(t, k1, k2, k3):
    """``log(F / A)`` at ``t > 0`` with ``A = p0 k1_star k2_star``."""
    m3 = _divided_differences(t, k1, k2, k3)[1]
    return 2.0 * math.log(t) - min(k1, k2, k3) * t + math.log(m3)


@numba.njit(cache=True)
def contraction_time_scalar(k1, k2, k3):
    """Time to peak force, ms, for one set of rates (1/ms).

    Halley's method on ``g(t) = log(k2_star C / (k3 F))`` (decreasing, single root at the peak),
    started at the mode of the gamma density with the same mean and variance as the three-stage
    cascade (exact at equal rates) and kept inside a bracket, with bisection where a step would
    leave it.
    """
    mean = 1.0 / k1 + 1.0 / k2 + 1.0 / k3
    variance = 1.0 / (k1 * k1) + 1.0 / (k2 * k2) + 1.0 / (k3 * k3)
    t = mean - variance / mean
    lower = 0.0
    upper = math.inf
    for _ in range(_MAX_ITERATIONS):
        q, r, _unused = _ratios(t, k1, k2, k3)
        g = math.log(r / k3)
        if g > 0.0:
            lower = t
        elif g < 0.0:
            upper = t
        else:
            return t
        slope = q - k2 - r + k3  # g'
        curvature = q * (k2 - k1 - q) - r * slope  # g''
        denominator = 2.0 * slope * slope - g * curvature
        candidate = t - 2.0 * g * slope / denominator if denominator != 0.0 else math.nan
        if not (lower < candidate < upper):
            candidate = 0.5 * (lower + upper) if upper < math.inf else 2.0 * t
        elif abs(candidate - t) <= _HALLEY_STOP * t:
            return candidate
        if upper - lower <= _RELATIVE_TOLERANCE * t:
            return candidate
        t = candidate
    return t


@numba.njit(cache=True)
def half_relaxation_point_scalar(t_peak, log_peak_shape, k1, k2, k3):
    """Time (ms after the stimulus) at which the force has fallen to half its peak.

    Halley's method on ``h(t) = log F(t) - log(F_peak / 2)``, concave and decreasing after the peak,
    from ``t_peak + ln 2 / k_slowest`` (left of the root by log-concavity), kept inside a bracket.
    ``log_peak_shape`` is ``_log_force_shape`` at ``t_peak`` (the caller has it for the peak force).
    """
    slowest = min(k1, k2, k3)
    target = log_peak_shape - _LN2
    t = t_peak + _LN2 / slowest
    lower = t_peak
    upper = math.inf
    for _ in range(_MAX_ITERATIONS):
        q, r, log_m3 = _ratios(t, k1, k2, k3)
        h = 2.0 * math.log(t) - slowest * t + log_m3 - target
        if h > 0.0:
            lower = t
        elif h < 0.0:
            upper = t
        else:
            return t
        slope = r - k3  # h' = F'/F
        curvature = r * (q - k2 - r + k3)  # h''
        denominator = 2.0 * slope * slope - h * curvature
        candidate = t - 2.0 * h * slope / denominator if denominator != 0.0 else math.nan
        if not (lower < candidate < upper):
            candidate = 0.5 * (lower + upper) if upper < math.inf else 2.0 * t - t_peak
        elif abs(candidate - t) <= _HALLEY_STOP * t:
            return candidate
        if upper - lower <= _RELATIVE_TOLERANCE * t:
            return candidate
        t = candidate
    return t


@numba.njit(cache=True)
def unit_shape_features_scalar(k1, k2, k3):
    """``(t_c, t_half, f_peak)`` of the unit-amplitude shape for valid rates (1/ms): ms, ms and
    model force units per unit amplitude; for compiled callers (no checks)."""
    peak = contraction_time_scalar(k1, k2, k3)
    log_peak_shape = _log_force_shape(peak, k1, k2, k3)
    return (peak, half_relaxation_point_scalar(peak, log_peak_shape, k1, k2, k3) - peak,
            math.exp(log_peak_shape))


@numba.njit(cache=True)
def _features_kernel(k1, k1_star, k2, k2_star, k3, p0, t_c, t_half, f_peak, impulse):
    column, index = first_invalid(k1, k1_star, k2, k2_star, k3, p0)
    if column >= 0:
        return column, index
    for i in range(k1.shape[0]):
        t_c[i], t_half[i], shape = unit_shape_features_scalar(k1[i], k2[i], k3[i])
        amplitude = p0[i] * k1_star[i] * k2_star[i]
        f_peak[i] = amplitude * shape
        impulse[i] = amplitude / (k1[i] * k2[i] * k3[i])
    return -1, -1


#: Units of the feature columns of :meth:`TwitchFeatures.to_frame`.
FEATURE_UNITS = {"t_c": "ms", "t_half": "ms", "f_peak": "model force units",
                 "impulse": "model force units x ms"}
FEATURE_NAMES = tuple(FEATURE_UNITS)


@dataclass(frozen=True)
class TwitchFeatures:
    """Features of a model twitch; every field has the broadcast shape of the parameters.

    Attributes
    ----------
    t_c : float or ndarray, ms
        Contraction time: stimulus to peak force.
    t_half : float or ndarray, ms
        Half-relaxation time: peak to 50 % of peak force on the decay.
    f_peak : float or ndarray, model force units
        Peak force.
    impulse : float or ndarray, model force units times ms
        Force-time integral over the whole twitch, ``p0 k1_star k2_star / (k1 k2 k3)``.
    parameters : dict of str to ndarray, optional
        The parameter sets the features belong to (rates in 1/ms, ``p0`` dimensionless), broadcast
        to the features' shape; set by :func:`twitch_features`, not compared or shown.
    """

    t_c: np.ndarray
    t_half: np.ndarray
    f_peak: np.ndarray
    impulse: np.ndarray
    parameters: dict | None = field(default=None, compare=False, repr=False)

    def as_dict(self) -> dict:
        """The four features by name: ``t_c``, ``t_half``, ``f_peak`` and ``impulse``.

        Returns
        -------
        dict of str to float or ndarray
            ``t_c`` and ``t_half`` in ms, ``f_peak`` in model force units, ``impulse`` in model
            force units times ms; floats for one parameter set, else arrays of the broadcast shape.
        """
        return {name: getattr(self, name) for name in FEATURE_NAMES}

    def summary(self) -> dict:
        """Plain-JSON form: floats, or nested lists for arrays."""
        return {name: np.asarray(getattr(self, name)).tolist() for name in FEATURE_NAMES}

    def to_frame(self):
        """The features as a table, one row per parameter set.

        Returns
        -------
        pandas.DataFrame
            Columns ``k1, k1_star, k2, k2_star, k3`` (1/ms) and ``p0`` (dimensionless) where the
            parameters are known (always, from :func:`twitch_features`), then ``t_c`` (ms),
            ``t_half`` (ms), ``f_peak`` (model force units) and ``impulse`` (model force units times
            ms). Arrays of several dimensions are flattened in C order; one parameter set gives one
            row. The units are also in ``frame.attrs["units"]``.
        """
        import pandas as pd

        columns = {}
        if self.parameters is not None:
            columns.update({name: np.ravel(self.parameters[name]) for name in PARAMETER_NAMES})
        columns.update({name: np.ravel(getattr(self, name)) for name in FEATURE_NAMES})
        frame = pd.DataFrame(columns)
        units = {**PARAMETER_UNITS, **FEATURE_UNITS}
        frame.attrs["units"] = {name: units[name] for name in frame.columns}
        return frame


def twitch_features(parameters=None, *rates, **overrides) -> TwitchFeatures:
    """Contraction time, half-relaxation time, peak force and impulse of the model twitch.

    Called without arguments it describes the paper's twitch (:data:`PAPER_PARAMETERS`). Each of the
    forms below starts from those values and replaces the ones given::

        twitch_features()                                   # the paper's parameter set
        twitch_features(k3=0.03)                            # the paper's, with one rate changed
        twitch_features({"k1": 0.2, "k2": 0.05})            # a mapping, ModelParameters or Series
        twitch_features(frame)                              # a DataFrame: one parameter set per row
        twitch_features(k1, k1_star, k2, k2_star, k3, p0)   # positional, in the paper's order

    Parameters
    ----------
    parameters : ModelParameters, mapping, pandas.Series or pandas.DataFrame, or float, optional
        A parameter set by name (rates ``k1, k1_star, k2, k2_star, k3`` in 1/ms, ``p0``
        dimensionless), or, as a number or array, ``k1`` of the positional form.
    *rates : float or array_like
        ``k1_star, k2, k2_star, k3, p0`` after a positional ``k1``.
    **overrides : float or array_like
        Parameters by name; they replace those of ``parameters``. Arrays broadcast against each
        other.

    Returns
    -------
    TwitchFeatures
        Scalars (floats) where all parameters are scalars, else arrays of the broadcast shape;
        ``t_c`` and ``t_half`` in ms, ``f_peak`` in model force units, ``impulse`` in model force
        units times ms. ``.as_dict()`` and ``.to_frame()`` give them by name and as a table.

    Raises
    ------
    ParameterError
        If a parameter is not a finite positive number, or a name is not a model parameter.
    """
    values = resolve_parameters(parameters, rates, overrides)
    shape, flat = broadcast_flat(PARAMETER_NAMES, tuple(values.values()))
    n = flat[0].shape[0]
    out = [np.empty(n) for _ in range(4)]
    column, index = _features_kernel(*flat, *out)
    if column >= 0:
        raise_invalid(flat, column, index)
    if shape == ():
        used = {name: float(array[0]) for name, array in zip(PARAMETER_NAMES, flat)}
        return TwitchFeatures(*(float(a[0]) for a in out), parameters=used)
    used = {name: array.reshape(shape).copy() for name, array in zip(PARAMETER_NAMES, flat)}
    return TwitchFeatures(*(a.reshape(shape) for a in out), parameters=used)


def shape_features_of_rates(k1, k2, k3) -> dict:
    """The features of the unit-amplitude shape (``k1_star = k2_star = p0 = 1``) of an ensemble.

    The fitting loop's form of :func:`twitch_features`: the same compiled kernel and the same
    numbers, without resolving a parameter set by name (which costs more than the kernel for an
    emcee ensemble).

    Parameters
    ----------
    k1, k2, k3 : float or ndarray, shape (m,), 1/ms
        Rates; floats broadcast against the arrays.

    Returns
    -------
    dict of str to ndarray, shape (m,)
        ``t_c`` and ``t_half`` in ms, ``f_peak`` (model force units per unit amplitude) and
        ``impulse`` (times ms); floats where all three rates are floats.

    Raises
    ------
    ParameterError
        If a rate is not a finite positive number.
    """
    rates = (k1, k2, k3)
    if not any(isinstance(rate, np.ndarray) and rate.ndim == 1 for rate in rates):
        return twitch_features(k1, 1.0, k2, 1.0, k3, 1.0).as_dict()
    m = max(rate.shape[0] for rate in rates if isinstance(rate, np.ndarray) and rate.ndim == 1)
    flat = [np.ascontiguousarray(rate, dtype=np.float64) if np.shape(rate) == (m,)
            else np.full(m, rate, dtype=np.float64) for rate in rates]
    ones = np.ones(m)
    out = [np.empty(m) for _ in range(4)]
    column, index = _features_kernel(flat[0], ones, flat[1], ones, flat[2], ones, *out)
    if column >= 0:
        raise_invalid([flat[0], ones, flat[1], ones, flat[2], ones], column, index)
    return dict(zip(FEATURE_NAMES, out))


def force_shape_factor(k1, k2, k3):
    """Return ``F_peak / (p0 k1_star k2_star)`` for rates in 1/ms (for normalising)."""
    features = twitch_features(k1, 1.0, k2, 1.0, k3, 1.0)
    return features.f_peak


__all__ = ["FEATURE_NAMES", "FEATURE_UNITS", "ParameterError", "TwitchFeatures",
           "force_shape_factor", "shape_features_of_rates", "twitch_features"]
