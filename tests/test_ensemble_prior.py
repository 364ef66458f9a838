"""The compiled ensemble prior (fit/ensemble_prior.py) against scipy.stats and the NumPy path.

References: ``scipy.stats`` log densities (an independent implementation of every prior family),
the natural values ``exp(u)`` and the log-Jacobian ``sum(u)`` by hand, and the NumPy path of
:meth:`Problem.log_posterior` (the compiled prior switched off), which must agree to 1e-12
relative with -inf at exactly the same walkers. Also the ensemble features of the cascade against
:func:`twitchfit.twitch_features` (the same kernel: equal bit for bit), and the features targets'
log-likelihood against the stacked standardised residuals it replaces (1e-12). No timing.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from twitchfit.fit.ensemble_prior import EnsemblePrior
from twitchfit.fit.problem import Problem
from twitchfit.inputs.priors import (
    LogNormalPrior,
    LogUniformPrior,
    NormalPrior,
    TruncNormalPrior,
    UniformPrior,
)
from twitchfit.inputs.spec import FeaturesTarget, ParameterSpec
from twitchfit.model.features import shape_features_of_rates, twitch_features

RTOL = 1e-12

#: (name, prior, scipy reference, bounds, log_scale); the rates are ordered k1 >= k2 >= k3.
PARAMETERS = [
    ("k1", LogNormalPrior(0.1578, 0.3), stats.lognorm(0.3, scale=0.1578), (1e-3, 10.0), True),
    ("k2", LogUniformPrior(1e-3, 10.0), stats.loguniform(1e-3, 10.0), (1e-3, 10.0), True),
    ("k3", TruncNormalPrior(0.02, 0.01, 1e-4, 0.2),
     stats.truncnorm((1e-4 - 0.02) / 0.01, (0.2 - 0.02) / 0.01, loc=0.02, scale=0.01),
     (1e-4, 0.2), True),
    ("amplitude", LogUniformPrior(1e-4, 10.0), stats.loguniform(1e-4, 10.0), (1e-4, 10.0), True),
    ("onset", UniformPrior(0.0, 10.0), stats.uniform(0.0, 10.0), (0.0, 10.0), False),
    ("baseline", NormalPrior(0.0, 0.02), stats.norm(0.0, 0.02), (-0.1, 0.1), False),
]


def _problem(parameters=PARAMETERS, order=("k1", "k2", "k3")) -> Problem:
    specs = tuple(ParameterSpec(name, float(np.clip(0.01, *bounds)), *bounds, True, prior,
                                log_scale=log_scale)
                  for name, prior, _, bounds, log_scale in parameters)
    target = FeaturesTarget(t_c=36.2, t_c_sd=0.5, t_half=58.4, t_half_sd=0.5)
    return Problem(specs, features=(target,), order=order)


def _walkers(problem: Problem, n: int = 400, seed: int = 7) -> np.ndarray:
    """Fitting coordinates: most inside, some outside the bounds, out of order, or NaN."""
    rng = np.random.default_rng(seed)
    low, high = problem._index["lower"], problem._index["upper"]
    theta = low + (high - low) * rng.uniform(-0.05, 1.05, size=(n, low.size))
    theta[:, :4] = np.exp(rng.uniform(np.log(low[:4]) - 0.3, np.log(high[:4]) + 0.3,
                                      size=(n, 4)))
    theta[:40, :3] = np.sort(theta[:40, :3], axis=1)[:, ::-1]  # ordered, mostly inside
    theta[5, 4] = np.nan
    return problem.to_coordinates(theta)


def _reference(problem: Problem, u) -> np.ndarray:
    """The log prior plus log-Jacobian by hand, from scipy.stats (-inf outside)."""
    theta = np.where(problem._index["log_mask"], np.exp(u), u)
    total = np.zeros(u.shape[0])
    for j, (_, _, reference, (low, high), log_scale) in enumerate(PARAMETERS):
        x = theta[:, j]
        with np.errstate(invalid="ignore"):
            inside = (x >= low) & (x <= high)
        total += np.where(inside, reference.logpdf(np.where(inside, x, low)), -np.inf)
        if log_scale:
            total += u[:, j]
    with np.errstate(invalid="ignore"):
        ordered = (theta[:, 0] >= theta[:, 1]) & (theta[:, 1] >= theta[:, 2])
    return np.where(ordered & np.isfinite(total), total, -np.inf)


def test_compiled_prior_matches_scipy_stats():
    problem = _problem()
    compiled = problem._index["ensemble_prior"]
    assert compiled is not None
    u = _walkers(problem)
    theta, log_prior, jacobian = compiled.evaluate(u)
    expected = _reference(problem, u)
    finite = np.isfinite(expected)
    assert 40 <= finite.sum() < u.shape[0] - 40  # both cases are exercised
    np.testing.assert_array_equal(np.isfinite(log_prior), finite)
    np.testing.assert_allclose((log_prior + jacobian)[finite], expected[finite], rtol=RTOL)
    np.testing.assert_allclose(theta[:, :4], np.exp(u[:, :4]), rtol=RTOL)
    np.testing.assert_array_equal(theta[:, 4:], u[:, 4:])
    np.testing.assert_allclose(jacobian, u[:, :4].sum(axis=1), rtol=RTOL)


def test_log_posterior_equals_numpy_path():
    problem = _problem()
    u = _walkers(problem)
    fast = problem.log_posterior(u)
    problem._index["ensemble_prior"] = None  # the NumPy path of the same problem
    slow = problem.log_posterior(u)
    np.testing.assert_array_equal(np.isfinite(fast), np.isfinite(slow))
    finite = np.isfinite(slow)
    np.testing.assert_allclose(fast[finite], slow[finite], rtol=RTOL)
    assert finite.sum() >= 20


def test_without_order_and_near_the_bounds():
    problem = _problem(order=())
    low, high = problem._index["lower"], problem._index["upper"]
    # just inside the bounds: exp(log(x)) may land an ulp outside a bound itself
    theta = low + (high - low) * np.array([1e-9, 1.0 - 1e-9, 0.5])[:, None]
    u = problem.to_coordinates(theta)
    _, log_prior, jacobian = problem._index["ensemble_prior"].evaluate(u)
    expected = _reference(problem, u)
    # without the order constraint every one of them is inside
    expected_unordered = [sum(ref.logpdf(x) for (_, _, ref, _, _), x in zip(PARAMETERS, row))
                          + np.sum(u_row[:4]) for row, u_row in zip(theta, u)]
    assert np.all(np.isfinite(log_prior))
    np.testing.assert_allclose(log_prior + jacobian, expected_unordered, rtol=RTOL)
    np.testing.assert_allclose(expected, expected_unordered, rtol=RTOL)  # these are ordered
    ordered_problem = _problem()
    rows = np.array([[0.2, 0.05, 0.01, 1.0, 5.0, 0.0],
                     [0.05, 0.2, 0.01, 1.0, 5.0, 0.0]])  # k1 < k2: outside the order only
    ordered = ordered_problem._index["ensemble_prior"].evaluate(
        ordered_problem.to_coordinates(rows))[1]
    assert np.isfinite(ordered[0]) and ordered[1] == -math.inf


def test_no_compiled_form_keeps_the_numpy_path():
    class ShiftedUniform(UniformPrior):
        def _log_pdf_array(self, x):
            return super()._log_pdf_array(x) + 1.0

    parameters = list(PARAMETERS)
    parameters[4] = ("onset", ShiftedUniform(0.0, 10.0), None, (0.0, 10.0), False)
    assert _problem(parameters)._index["ensemble_prior"] is None
    # an order pair with a fixed parameter is checked by the NumPy path too
    assert EnsemblePrior.build(_problem().varied, [(0, 1)], [("k2", "k3")]) is None


def test_lognormal_at_zero_is_minus_infinity():
    parameters = [("baseline", LogNormalPrior(1.0, 0.5), None, (0.0, 5.0), False)]
    problem = _problem(parameters, order=())
    _, log_prior, _ = problem._index["ensemble_prior"].evaluate(np.array([[0.0], [1.0]]))
    assert log_prior[0] == -math.inf
    assert log_prior[1] == pytest.approx(stats.lognorm(0.5).logpdf(1.0), rel=RTOL)


def test_ensemble_features_equal_twitch_features():
    rng = np.random.default_rng(3)
    rates = np.exp(rng.uniform(np.log(1e-3), np.log(2.0), size=(3, 64)))
    fast = shape_features_of_rates(rates[0], rates[1], 0.0172)
    reference = twitch_features(rates[0], 1.0, rates[1], 1.0, 0.0172, 1.0).as_dict()
    for name, values in reference.items():
        np.testing.assert_array_equal(fast[name], values)
    assert shape_features_of_rates(0.1578, 0.0628, 0.0172) == twitch_features(
        0.1578, 1.0, 0.0628, 1.0, 0.0172, 1.0).as_dict()


def test_features_log_likelihood_equals_standardised_residuals():
    problem = _problem()
    u = _walkers(problem)
    theta = problem.to_natural(u)[np.isfinite(problem.log_posterior(u))]
    log_2pi = math.log(2 * math.pi)
    expected = sum(-0.5 * np.sum(z * z, axis=1) - log_sigma - 0.5 * z.shape[1] * log_2pi
                   for z, log_sigma in problem._standardised(theta))
    np.testing.assert_allclose(problem.log_likelihood(theta), expected, rtol=RTOL)
