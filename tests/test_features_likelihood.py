"""The compiled features log-likelihood equals the NumPy sums bit for bit (no timing).

References: the NumPy terms of the previous ``Problem._features_log_likelihood`` (the same
operations, array by array) and scipy.stats.norm.logpdf summed over the features (to 1e-12).
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import norm

from twitchfit.fit.features_likelihood import add_features_target
from twitchfit.fit.problem import Problem
from twitchfit.inputs.priors import LogUniformPrior
from twitchfit.inputs.spec import FeaturesTarget, ParameterSpec


def _numpy_terms(predicted, values, spreads, log_sigma):
    squares = 0.0
    for name, value, spread in zip(("t_c", "t_half", "f_peak")[:len(values)], values, spreads):
        z = (predicted[name] - value) / spread
        squares = squares + z * z
    return 0.0 + (-0.5 * squares - log_sigma - 0.5 * len(values) * math.log(2.0 * math.pi))


@pytest.mark.parametrize("count", [2, 3])
def test_one_target_equals_the_numpy_sums_and_the_normal_density(count):
    rng = np.random.default_rng(8)
    predicted = {"t_c": rng.uniform(20, 60, 40), "t_half": rng.uniform(20, 90, 40),
                 "f_peak": rng.uniform(0.5, 2.0, 40)}
    values, spreads = np.array([36.2, 58.4, 1.0])[:count], np.array([0.5, 0.7, 0.05])[:count]
    log_sigma = float(np.sum(np.log(spreads)))
    total = add_features_target(np.zeros(40), predicted, values, spreads, log_sigma,
                                0.5 * count * math.log(2.0 * math.pi))
    np.testing.assert_array_equal(total, _numpy_terms(predicted, values, spreads, log_sigma))
    names = ("t_c", "t_half", "f_peak")[:count]
    expected = sum(norm.logpdf(predicted[name], value, spread)
                   for name, value, spread in zip(names, values, spreads))
    np.testing.assert_allclose(total, expected, rtol=1e-12, atol=0.0)


def _frog(targets, vary_rates=True):
    parameters = tuple(ParameterSpec(name, value, 1e-4, 10.0, vary_rates,
                                     LogUniformPrior(1e-4, 10.0))
                       for name, value in (("k1", 0.158), ("k2", 0.0628), ("k3", 0.0172)))
    parameters += (ParameterSpec("amplitude", 0.0166, 1e-4, 10.0, True,
                                 LogUniformPrior(1e-4, 10.0)),)
    return Problem(parameters, features=targets, order=("k1", "k2", "k3"))


@pytest.mark.parametrize("vary_rates", [True, False])
def test_the_problem_s_features_likelihood_is_the_numpy_one(vary_rates):
    targets = (FeaturesTarget(36.2, 0.5, 58.4, 0.5, 1.0, 0.05),
               FeaturesTarget(38.0, 1.0, 60.0, 2.0))
    problem = _frog(targets, vary_rates)
    rng = np.random.default_rng(3)
    theta = problem._index["initial"] * np.exp(0.05 * rng.standard_normal((24, problem.ndim)))
    full = problem.full_parameters(theta)
    expected = 0.0
    for (values, spreads, log_sigma), predicted in zip(problem._index["features"],
                                                       problem.features_per_target(full)):
        expected = expected + _numpy_terms(predicted, values, spreads, log_sigma)
    expected = np.broadcast_to(expected, (24,))
    np.testing.assert_array_equal(problem.log_likelihood(theta), expected)
    assert np.unique(expected).size == 24  # the walkers differ: every entry is checked
