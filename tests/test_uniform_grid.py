"""The fast path of the trace likelihood against the closed form (no timing).

References: :func:`twitchfit.model.closed_form.shape_matrix` (the exact solution, itself tested
against tight-tolerance ODE solutions in test_closed_form.py) at every sample, and the NumPy
whitening of :mod:`twitchfit.fit.noise` and :mod:`twitchfit.fit.autoregressive`. Tolerance:
1e-12 relative, the issue's; the recurrence's own bound is about 2e-13 (model/uniform_grid.py).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from twitchfit.fit.autoregressive import ARProcess
from twitchfit.fit.noise import whiten
from twitchfit.fit.problem import Problem, TraceData
from twitchfit.fit.trace_likelihood import whitened_sum_of_squares
from twitchfit.inputs.priors import LogUniformPrior, NormalPrior, UniformPrior
from twitchfit.inputs.spec import FeaturesTarget, ParameterSpec
from twitchfit.model.closed_form import shape_matrix
from twitchfit.model.uniform_grid import (
    ANCHOR_EVERY,
    shape_matrix_uniform,
    sum_of_squares_uniform,
    uniform_step,
)

RTOL = 1e-12
#: Rate triples (1/ms): the paper's, equal, nearly equal at 1e-9 and 1e-6, two equal, decades
#: apart, and fast.
RATES = [(0.1578, 0.0628, 0.0172), (0.05, 0.05, 0.05), (0.05, 0.05 * (1 + 1e-9), 0.05 * (1 - 1e-9)),
         (0.2, 0.2 * (1 + 1e-6), 0.01), (1.0, 1.0, 0.01), (0.3, 0.02, 0.02),
         (2.0, 1e-3, 1e-3 * (1 + 1e-7)), (5.0, 3.0, 1.0), (1e-3, 0.5, 0.02)]
#: Onsets (ms): before the window, at its start, inside it between samples, on a sample.
ONSETS = [-3.0, 0.0, 2.37, 10.0, 0.05]


def _grid(n=1500, step=0.1, start=0.0):
    return start + step * np.arange(n)


def _ensemble():
    rates = np.array([r for r in RATES for _ in ONSETS])
    onsets = np.array([o for _ in RATES for o in ONSETS])
    return rates, onsets


@pytest.mark.parametrize("signal", ["force", "calcium"])
@pytest.mark.parametrize("n", [1500, 3 * ANCHOR_EVERY + 7])
def test_the_recurrence_equals_the_closed_form(signal, n):
    time = _grid(n)
    rates, onsets = _ensemble()
    exact = shape_matrix(time, *rates.T, onsets, signal)
    fast = shape_matrix_uniform(time, 0.1, *rates.T, onsets, signal)
    assert fast.shape == exact.shape
    assert np.array_equal(fast == 0.0, exact == 0.0)  # zero exactly at and before the onset
    assert np.all(np.abs(fast - exact) <= RTOL * np.abs(exact))


def test_the_recurrence_writes_into_a_given_buffer():
    time = _grid(200)
    rates, onsets = _ensemble()
    buffer = np.full((time.size, onsets.size), np.nan)
    fast = shape_matrix_uniform(time, 0.1, *rates.T, onsets, out=buffer)
    assert np.shares_memory(fast, buffer) and not np.isnan(buffer).any()


def test_uniform_step_recognises_only_even_grids():
    assert uniform_step(_grid(10, 0.1, -2.0)) == pytest.approx(0.1, rel=1e-15)
    uneven = _grid(10)
    uneven[5] += 1e-6
    assert uniform_step(uneven) is None
    assert uniform_step(np.array([1.0])) is None
    assert uniform_step(np.array([2.0, 1.0])) is None


def test_sums_of_squares_equal_the_numpy_whitening():
    rng = np.random.default_rng(11)
    shape = rng.random((6, 400))
    gain, baseline = rng.random(6) + 0.5, rng.normal(0.0, 0.1, 6)
    signal = rng.normal(0.0, 1.0, 400)
    residuals = signal - (gain[:, None] * shape + baseline[:, None])
    phi = np.array([0.0, 0.3, -0.7, 0.95, 0.5, -0.2])
    w = whiten(residuals, phi)
    assert np.allclose(whitened_sum_of_squares(shape, gain, baseline, signal, phi=phi),
                       np.sum(w * w, axis=1), rtol=RTOL, atol=0.0)
    assert np.allclose(whitened_sum_of_squares(shape, gain, baseline, signal),
                       np.sum(residuals ** 2, axis=1), rtol=RTOL, atol=0.0)
    process = ARProcess((0.9, -0.3, 0.1))
    w = process.whiten(residuals)
    assert np.allclose(whitened_sum_of_squares(shape, gain, baseline, signal, process=process),
                       np.sum(w * w, axis=1), rtol=RTOL, atol=0.0)


def _parameter(name, value, low, high, prior, log_scale=True):
    return ParameterSpec(name, value, low, high, True, prior, log_scale=log_scale)


def _problem(noise, features=()):
    rng = np.random.default_rng(5)
    time = _grid(1500)
    clean = 0.01662 * shape_matrix(time, np.array([0.1578]), np.array([0.0628]),
                                   np.array([0.0172]), np.array([2.37]))[0]
    parameters = [_parameter(name, value, 1e-3, 10.0, LogUniformPrior(1e-3, 10.0))
                  for name, value in (("k1", 0.1578), ("k2", 0.0628), ("k3", 0.0172))]
    parameters += [_parameter("amplitude", 0.01662, 1e-4, 10.0, LogUniformPrior(1e-4, 10.0)),
                   _parameter("onset", 2.37, 0.0, 10.0, UniformPrior(0.0, 10.0), False),
                   _parameter("baseline", 0.0, -0.1, 0.1, NormalPrior(0.0, 0.02), False),
                   _parameter("noise_sd", 0.01, 1e-4, 1.0, LogUniformPrior(1e-4, 1.0))]
    coefficients = ()
    if noise == "ar1":
        parameters.append(_parameter("noise_ar1", 0.6, -0.99, 0.99, UniformPrior(-0.99, 0.99),
                                     False))
    if noise == "ar":
        coefficients = (0.9, -0.3, 0.1)
    trace = TraceData(time, clean + rng.normal(0.0, 0.01, time.size), None, noise=noise,
                      ar_coefficients=coefficients)
    problem = Problem(tuple(parameters), features=features, traces=(trace,))
    centre = np.array([p.value for p in problem.varied])
    walkers = centre * (1.0 + 0.05 * rng.standard_normal((32, centre.size)))
    # Nearly equal and equal rates, and an onset on a sample and before the window.
    walkers[0, :3] = 0.05
    walkers[1, :3] = (0.05, 0.05 * (1 + 1e-9), 0.05 * (1 - 1e-9))
    walkers[2, 4], walkers[3, 4] = 0.3, 0.0
    return problem, walkers


def _slow_log_likelihood(problem, theta):
    steps = problem._index["steps"]
    problem._index["steps"] = [None] * len(steps)
    try:
        return problem.log_likelihood(theta)
    finally:
        problem._index["steps"] = steps


def _tolerance(problem, theta):
    """What a relative change of RTOL in the model at every sample can move each log-likelihood
    (first order, whitening included), plus rounding of its terms: the residuals are small
    differences of signal and model, so the log-likelihood's relative error is larger than the
    model's."""
    full = problem.full_parameters(theta)
    trace = problem.traces[0]
    model = problem.predicted_trace(full, trace)
    e = trace.signal - model
    sigma, phi = problem.trace_noise(full, trace)
    spread = (1.0 + np.abs(phi) + np.sum(np.abs(trace.ar_coefficients))) ** 2
    terms = 0.5 * np.sum(e * e, axis=1) / sigma ** 2 + trace.signal.size * np.abs(np.log(sigma))
    return (RTOL * spread * np.sum(np.abs(e) * np.abs(model), axis=1) / sigma ** 2
            + 1e-13 * terms)


@pytest.mark.parametrize("noise", ["white", "ar1", "ar"])
def test_the_fast_likelihood_equals_the_closed_form_one(noise):
    problem, theta = _problem(noise)
    assert problem._index["steps"][0] == pytest.approx(0.1, rel=1e-12)
    fast = problem.log_likelihood(theta)
    slow = _slow_log_likelihood(problem, theta)
    tolerance = _tolerance(problem, theta)
    assert np.all(np.isfinite(slow))
    assert np.all(np.abs(fast - slow) <= tolerance)
    # The bound can fail: a model 1e-8 relative off (the amplitude) exceeds it.
    off = theta.copy()
    off[:, 3] *= 1.0 + 1e-8
    assert np.all(np.abs(_slow_log_likelihood(problem, off) - slow) > tolerance)
    # A smaller ensemble (the walkers inside the prior) reuses the buffer.
    assert np.all(np.abs(problem.log_likelihood(theta[:5]) - slow[:5]) <= tolerance[:5])


def test_features_and_a_trace_together():
    features = (FeaturesTarget(38.8, 0.5, 58.1, 0.5),)
    problem, theta = _problem("white", features)
    difference = problem.log_likelihood(theta) - _slow_log_likelihood(problem, theta)
    assert np.all(np.abs(difference) <= _tolerance(problem, theta))


def test_an_uneven_trace_takes_the_closed_form_path():
    problem, theta = _problem("white")
    trace = problem.traces[0]
    time = trace.time_ms.copy()
    time[700:] += 0.03
    uneven = Problem(problem.parameters, traces=(TraceData(time, trace.signal, None),))
    assert uneven._index["steps"] == [None]
    full = uneven.full_parameters(theta)
    e = uneven.predicted_trace(full, uneven.traces[0]) - trace.signal
    sigma = full["noise_sd"]
    expected = (-0.5 * np.sum((e / sigma[:, None]) ** 2, axis=1) - time.size * np.log(sigma)
                - 0.5 * time.size * math.log(2.0 * math.pi))
    assert np.allclose(uneven.log_likelihood(theta), expected, rtol=RTOL, atol=0.0)


@pytest.mark.parametrize("signal", ["force", "calcium"])
@pytest.mark.parametrize("ar1", [False, True])
def test_the_fused_sums_equal_the_sums_of_the_stored_shape(signal, ar1):
    """One pass without storing the shape: bit for bit the stored shape's sums (the same
    operations in the same order), and within 1e-12 of the closed form's residuals."""
    time = _grid(3 * ANCHOR_EVERY + 7)
    rates, onsets = _ensemble()
    rng = np.random.default_rng(3)
    m = onsets.size
    gain, baseline = rng.random(m) + 0.5, rng.normal(0.0, 0.01, m)
    phi = rng.uniform(-0.9, 0.9, m) if ar1 else None
    data = rng.normal(0.0, 0.05, time.size)
    k1, k2, k3 = (np.ascontiguousarray(column) for column in rates.T)
    fused = sum_of_squares_uniform(time, 0.1, k1, k2, k3, onsets, gain, baseline, data, phi=phi,
                                   signal=signal)
    stored = shape_matrix_uniform(time, 0.1, k1, k2, k3, onsets, signal)
    assert np.array_equal(fused, whitened_sum_of_squares(stored, gain, baseline, data, phi=phi))
    exact = shape_matrix(time, *rates.T, onsets, signal)
    residuals = data - (gain[:, None] * exact + baseline[:, None])
    w = residuals if phi is None else whiten(residuals, phi)
    # the model moves by at most RTOL relative; its effect on each sum, to first order
    bound = 2.0 * RTOL * 4.0 * np.sum(np.abs(w) * gain[:, None] * np.abs(exact), axis=1)
    assert np.all(np.abs(fused - np.sum(w * w, axis=1)) <= bound + 1e-14 * np.sum(w * w, axis=1))


@pytest.mark.parametrize("noise", ["white", "ar1"])
def test_the_problem_takes_the_fused_pass_and_it_changes_nothing(noise):
    problem, theta = _problem(noise)
    model = problem.model
    assert model.sum_of_squares_uniform(
        problem.traces[0].time_ms, 0.1, problem.full_parameters(theta),
        np.ascontiguousarray(theta[:, 4]), np.ones(32), np.zeros(32),
        problem.traces[0].signal) is not None
    fused = problem.log_likelihood(theta)
    model.sum_of_squares_uniform = lambda *arguments, **keywords: None  # the stored shape
    try:
        stored = problem.log_likelihood(theta)
    finally:
        del model.sum_of_squares_uniform
    assert np.array_equal(fused, stored)
