"""The log posterior of a cascade fit to twitch times and a recording, as one compiled function.

A fit of the biomimetic cascade (a model with ``compiled_shape``) to features targets (``kind =
"features"``: published twitch times) and at most one evenly spaced single-twitch force trace
with white or AR(1) noise has a log posterior made of compiled parts: the ensemble prior
(:mod:`twitchfit.fit.ensemble_prior`), the features by root finding
(:func:`twitchfit.model.features.unit_shape_features_scalar`), each target's Gaussian terms
(:mod:`twitchfit.fit.features_likelihood`) and the trace's residual sums by the
transition-matrix recurrence (:func:`twitchfit.model.uniform_grid.force_residual_sums`).
Called from Python, each part costs more in argument handling than in arithmetic.
:func:`log_posterior_kernel` does them all for an ensemble with the operations of
:meth:`twitchfit.fit.problem.Problem.log_posterior` in the same order, so the results are equal
bit for bit, except that the trace's ``n log(sigma)`` term uses the C library's logarithm where
NumPy may use its own vectorised one, which can differ in the last bit
(``tests/test_compiled_sampler.py``). It is what the compiled sampler step
(:mod:`twitchfit.fit.compiled_stretch`) calls.

:meth:`twitchfit.fit.problem.Problem.compiled_log_posterior` says when a problem has this form
and builds its :class:`CompiledPosterior`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from ..model.features import unit_shape_features_scalar
from ..model.uniform_grid import force_residual_sums
from .ensemble_prior import ensemble_kernel

#: The quantities after the model's three rates (``TwitchModel.compiled_shape``) and its gain
#: (``TwitchModel.compiled_gain``), in the order of :attr:`CompiledPosterior.sources`.
NUISANCES = ("onset", "scale", "baseline", "noise_sd", "noise_ar1")
_FIRST, _SECOND, _THIRD, _GAIN, _ONSET, _SCALE, _BASELINE, _NOISE_SD, _NOISE_AR1 = range(9)
#: The trace's noise model (:attr:`CompiledPosterior.trace_noise`).
NO_TRACE, WHITE, AR1 = 0, 1, 2


@numba.njit(cache=True, inline="always")
def _quantity(theta, walker, sources, fixed, index):
    column = sources[index]
    return theta[walker, column] if column >= 0 else fixed[index]


@numba.njit(cache=True, inline="always")
def _gain(theta, walker, sources, fixed):
    """The model's gain times the scale: signal units per unit shape."""
    return (_quantity(theta, walker, sources, fixed, _GAIN)
            * _quantity(theta, walker, sources, fixed, _SCALE))


@numba.njit(cache=True, inline="always")
def _predicted_features(theta, walker, sources, fixed):
    """t_c (from the stimulus, onset included), t_half and f_peak (signal units) of ``walker``:
    :meth:`twitchfit.fit.problem.Problem.predicted_features`'s operations."""
    t_c, t_half, f_peak = unit_shape_features_scalar(
        _quantity(theta, walker, sources, fixed, _FIRST),
        _quantity(theta, walker, sources, fixed, _SECOND),
        _quantity(theta, walker, sources, fixed, _THIRD))
    return (t_c + _quantity(theta, walker, sources, fixed, _ONSET), t_half,
            f_peak * _gain(theta, walker, sources, fixed))


@numba.njit(cache=True)
def log_posterior_kernel(u, table, order, sources, fixed, values, spreads, counts, log_sigmas,
                         constants, time, step, data, trace_noise, trace_constant, out):
    """Log posterior of walkers ``u`` (m, ndim, fitting coordinates) into ``out`` (m,).

    The arguments after ``u`` are the fields of :class:`CompiledPosterior`, in order.
    """
    walkers = u.shape[0]
    theta = np.empty_like(u)
    prior = np.empty(walkers)
    jacobian = np.empty(walkers)
    ensemble_kernel(u, table, order, theta, prior, jacobian)
    total = np.zeros(walkers)
    good = np.empty(walkers, dtype=np.int64)
    count = 0
    for walker in range(walkers):
        if not math.isfinite(prior[walker]):
            continue
        good[count] = walker
        count += 1
        if values.shape[0] == 0:
            continue
        t_c, t_half, f_peak = _predicted_features(theta, walker, sources, fixed)
        features = 0.0
        for target in range(values.shape[0]):
            z = (t_c - values[target, 0]) / spreads[target, 0]
            squares = 0.0 + z * z
            z = (t_half - values[target, 1]) / spreads[target, 1]
            squares = squares + z * z
            if counts[target] > 2:
                z = (f_peak - values[target, 2]) / spreads[target, 2]
                squares = squares + z * z
            features = features + (-0.5 * squares - log_sigmas[target] - constants[target])
        total[walker] = features
    # Without a trace ``time`` is None: numba then drops this branch when it compiles (a fit to
    # twitch times does not compile the trace's kernel).
    if time is not None and count > 0:
        inputs = np.empty((7, count))  # rates, onset, gain, baseline, phi of the good walkers
        for i in range(count):
            walker = good[i]
            for row, index in enumerate((_FIRST, _SECOND, _THIRD, _ONSET)):
                inputs[row, i] = _quantity(theta, walker, sources, fixed, index)
            inputs[4, i] = _gain(theta, walker, sources, fixed)
            inputs[5, i] = _quantity(theta, walker, sources, fixed, _BASELINE)
            inputs[6, i] = _quantity(theta, walker, sources, fixed, _NOISE_AR1)
        sums = np.empty(count)
        force_residual_sums(time, step, inputs[0], inputs[1], inputs[2], inputs[3], inputs[4],
                            inputs[5], data, inputs[6], trace_noise == AR1, sums)
        n = data.shape[0]
        for i in range(count):
            walker = good[i]
            sigma = _quantity(theta, walker, sources, fixed, _NOISE_SD)
            log_sigma = n * math.log(sigma)
            if trace_noise == AR1:
                phi = inputs[6, i]
                log_sigma = log_sigma - 0.5 * math.log1p(-phi * phi)
            total[walker] = total[walker] + (-0.5 * sums[i] / (sigma * sigma) - log_sigma
                                             - trace_constant)
    for walker in range(walkers):
        value = prior[walker] + (jacobian[walker] + total[walker])
        out[walker] = value if math.isfinite(value) else -np.inf


@numba.njit(cache=True)
def features_residual_kernel(theta, sources, fixed, values, spreads, counts, out):
    """The standardised residuals ``(predicted - value) / spread`` of every features target, in
    order, for one parameter set ``theta`` (1, ndim; natural values) into ``out``: those of
    :meth:`twitchfit.fit.problem.Problem.residuals`, bit for bit."""
    t_c, t_half, f_peak = _predicted_features(theta, 0, sources, fixed)
    position = 0
    for target in range(values.shape[0]):
        out[position] = (t_c - values[target, 0]) / spreads[target, 0]
        out[position + 1] = (t_half - values[target, 1]) / spreads[target, 1]
        if counts[target] > 2:
            out[position + 2] = (f_peak - values[target, 2]) / spreads[target, 2]
        position += counts[target]


@dataclass(frozen=True)
class CompiledPosterior:
    """The arrays :func:`log_posterior_kernel` needs for one problem.

    Attributes
    ----------
    table, order : ndarray
        The compiled prior (:class:`twitchfit.fit.ensemble_prior.EnsemblePrior`).
    sources : ndarray of int64, shape (9,)
        For the model's three rates, its gain and each of :data:`NUISANCES`, the column of the
        varied parameter, or -1 where the value is fixed.
    fixed : ndarray, shape (9,)
        The fixed values (1/ms, model units, ms, signal units per model unit, signal units,
        signal units, dimensionless); unused where a column is given.
    values, spreads : ndarray, shape (n_targets, 3)
        Each features target's t_c, t_half and f_peak (ms, ms, signal units) and their spreads;
        the third column is unused where the target has two values.
    counts : ndarray of int64, shape (n_targets,)
        2 or 3 values per target.
    log_sigmas, constants : ndarray, shape (n_targets,)
        ``sum log spread`` and ``K/2 log(2 pi)`` of each target.
    time : ndarray, shape (n,), ms, or None
        The trace's evenly spaced sample times after the stimulus; None without a trace.
    step : float, ms
        Their spacing.
    data : ndarray, shape (n,), signal units, or None
        The trace's signal; None without a trace.
    trace_noise : int
        :data:`NO_TRACE`, :data:`WHITE` or :data:`AR1`.
    trace_constant : float
        ``n/2 log(2 pi)``.
    """

    table: np.ndarray
    order: np.ndarray
    sources: np.ndarray
    fixed: np.ndarray
    values: np.ndarray
    spreads: np.ndarray
    counts: np.ndarray
    log_sigmas: np.ndarray
    constants: np.ndarray
    time: np.ndarray | None
    step: float
    data: np.ndarray | None
    trace_noise: int
    trace_constant: float

    def arguments(self) -> tuple:
        """The kernel's arguments after ``u``, in its order."""
        return (self.table, self.order, self.sources, self.fixed, self.values, self.spreads,
                self.counts, self.log_sigmas, self.constants, self.time, self.step, self.data,
                self.trace_noise, self.trace_constant)

    def features_residuals(self, theta) -> np.ndarray:
        """The features targets' standardised residuals of one parameter set ``theta`` (ndim,
        natural values), concatenated in target order (what least squares minimises for a
        problem without traces)."""
        theta = np.ascontiguousarray(theta, dtype=np.float64).reshape(1, -1)
        out = np.empty(int(np.sum(self.counts)))
        features_residual_kernel(theta, self.sources, self.fixed, self.values, self.spreads,
                                 self.counts, out)
        return out

    def evaluate(self, u) -> np.ndarray:
        """The log posterior of walkers ``u`` (m, ndim), shape (m,)."""
        u = np.ascontiguousarray(u, dtype=np.float64)
        out = np.empty(u.shape[0])
        log_posterior_kernel(u, *self.arguments(), out)
        return out
