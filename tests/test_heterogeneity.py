"""Between-study heterogeneity of features targets (``heterogeneity``, twitchfit.fit.heterogeneity).

References: scipy.stats.norm.logpdf with the total sd sqrt(s^2 + (h mu)^2) (to 1e-12); the problem
without the parameter (h = 0 must give its numbers exactly); scipy.stats.norm.cdf for the
predictive position with one sd per draw; the prior's median by hand (0.15 * 0.6744897...).
"""
from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import norm

from spec_writers import features_spec
from twitchfit.errors import SpecError
from twitchfit.fit.calibration import simulated_features
from twitchfit.fit.heterogeneity import total_spreads
from twitchfit.fit.least_squares import fit_least_squares
from twitchfit.fit.predictive import predictive_position
from twitchfit.fit.problem import Problem
from twitchfit.inputs.priors import LogUniformPrior, TruncNormalPrior
from twitchfit.inputs.spec import FeaturesTarget, ParameterSpec, load_spec
from twitchfit.model.vocabulary import HETEROGENEITY_PRIOR_SCALE

TARGETS = (FeaturesTarget(36.2, 0.5, 58.4, 0.5, 1.0, 0.05), FeaturesTarget(73.0, 2.0, 140.0, 4.0))


def _problem(heterogeneity=None, vary=True):
    names = ("k1", "k2", "k3", "amplitude")
    parameters = tuple(ParameterSpec(name, value, 1e-4, 10.0, True, LogUniformPrior(1e-4, 10.0))
                       for name, value in zip(names, (0.158, 0.0628, 0.0172, 0.0166)))
    if heterogeneity is not None:
        prior = TruncNormalPrior(0.0, 0.15, 0.0, 1.0) if vary else None
        parameters += (ParameterSpec("heterogeneity", heterogeneity, 0.0, 1.0, vary, prior,
                                     log_scale=False),)  # as load_spec declares it
    return Problem(parameters, features=TARGETS, order=("k1", "k2", "k3"))


def _theta(problem, rng, m=24):
    theta = problem._index["initial"] * np.exp(0.05 * rng.standard_normal((m, problem.ndim)))
    if "heterogeneity" in problem.varied_names:
        theta[:, problem.varied_names.index("heterogeneity")] = rng.uniform(0.0, 0.5, m)
    return theta


def test_the_log_likelihood_is_the_normal_density_with_the_total_sd():
    problem = _problem(0.1)
    theta = _theta(problem, np.random.default_rng(5))
    h = theta[:, -1]
    expected = np.zeros(theta.shape[0])
    pointwise = problem.pointwise_log_likelihood(theta)
    for target, predicted, key in zip(TARGETS, problem.features_per_target(
            problem.full_parameters(theta)), pointwise):
        names = ("t_c", "t_half", "f_peak")[:len(target.values())]
        for k, (name, value, spread) in enumerate(zip(names, target.values(), target.spreads())):
            mu = predicted[name]
            density = norm.logpdf(value, mu, np.sqrt(spread ** 2 + (h * mu) ** 2))
            np.testing.assert_allclose(pointwise[key][:, k], density, rtol=1e-12, atol=0.0)
            expected += density
    np.testing.assert_allclose(problem.log_likelihood(theta), expected, rtol=1e-12, atol=0.0)
    z = problem.residuals(theta[0])  # standardised by the total sd
    mean, sd = problem.predictions(theta[:1])[next(iter(pointwise))]
    np.testing.assert_allclose(z[:3], (mean[0] - TARGETS[0].values()) / sd[0], rtol=1e-12)


@pytest.mark.parametrize("vary", [True, False])
def test_zero_heterogeneity_gives_exactly_the_numbers_without_it(vary):
    without, with_zero = _problem(), _problem(0.0, vary)
    theta = _theta(without, np.random.default_rng(7))
    theta_zero = np.column_stack([theta, np.zeros(len(theta))]) if vary else theta
    np.testing.assert_array_equal(with_zero.log_likelihood(theta_zero),
                                  without.log_likelihood(theta))
    np.testing.assert_array_equal(with_zero.residuals(theta_zero[0]), without.residuals(theta[0]))
    for a, b in zip(with_zero.pointwise_log_likelihood(theta_zero).values(),
                    without.pointwise_log_likelihood(theta).values()):
        np.testing.assert_array_equal(a, b)
    for (mean_a, sd_a), (mean_b, sd_b) in zip(with_zero.predictions(theta_zero).values(),
                                              without.predictions(theta).values()):
        np.testing.assert_array_equal(mean_a, mean_b)
        np.testing.assert_array_equal(sd_a, sd_b)


def test_total_spreads_by_hand():
    sd = total_spreads([3.0, 1.0], [[40.0, 10.0]], 0.1)
    np.testing.assert_array_equal(sd, [[5.0, np.sqrt(2.0)]])  # sqrt(9 + 16), sqrt(1 + 1)


def test_the_predictive_position_takes_one_sd_per_draw():
    draws, spreads = np.array([70.0, 75.0, 80.0, np.nan]), np.array([2.0, 6.0, 9.0, 1.0])
    position = predictive_position(draws, 85.0, spreads)
    cdf = np.mean(norm.cdf(85.0, draws[:3], spreads[:3]))
    assert position["cdf"] == pytest.approx(cdf, rel=1e-12)
    sd = np.sqrt(np.var(draws[:3]) + np.mean(spreads[:3] ** 2))
    assert position["z"] == pytest.approx((85.0 - 75.0) / sd, rel=1e-12)
    assert position["n_non_finite"] == 1


def test_calibration_simulates_with_the_total_sd():
    problem = _problem(0.2)
    full = problem.full_parameters(problem._index["initial"][None, :])
    simulated = simulated_features(problem, full, np.random.default_rng(11))
    rng = np.random.default_rng(11)
    for target, predicted, got in zip(TARGETS, problem.features_per_target(full), simulated):
        for name, spread in zip(("t_c", "t_half", "f_peak"), target.spreads()):
            mu = float(np.ravel(predicted[name])[0])
            expected = mu + np.sqrt(spread ** 2 + (0.2 * mu) ** 2) * rng.standard_normal()
            assert getattr(got, name) == pytest.approx(expected, rel=1e-12)


def test_least_squares_holds_it_at_the_prior_median():
    problem = _problem(0.4)
    result = fit_least_squares(problem, n_starts=2, seed=1)
    median = 0.15 * 0.6744897501960817  # half-normal median: sigma * Phi^-1(0.75)
    assert result.values[problem.varied_names.index("heterogeneity")] == pytest.approx(median,
                                                                                      rel=1e-9)


def _spec_with(tmp_path, table):
    path = features_spec(tmp_path, "h", 36.2, 0.5, 58.4, 0.5)
    path.write_text(path.read_text(encoding="utf-8") + "\n[parameters.heterogeneity]\n" + table,
                    encoding="utf-8")
    return path


def test_the_default_prior_is_half_normal(tmp_path):
    spec = load_spec(_spec_with(tmp_path, "value = 0.1\nmin = 0.0\nmax = 1.0\n"))
    prior = spec.parameters["heterogeneity"].prior
    assert (prior.dist, prior.mu, prior.sigma, prior.lower) == (
        "truncnormal", 0.0, HETEROGENEITY_PRIOR_SCALE, 0.0)
    assert spec.parameters["heterogeneity"].unit == "1"


@pytest.mark.parametrize("table, words", [
    ("value = 0.1\nmin = -0.5\nmax = 1.0\n", "heterogeneity is a relative sd: min must be >= 0"),
    ("value = -0.1\nvary = false\n", "heterogeneity is a relative sd: value must be >= 0"),
])
def test_bad_declarations_fail_in_one_line(tmp_path, table, words):
    with pytest.raises(SpecError) as caught:
        load_spec(_spec_with(tmp_path, table))
    message = str(caught.value)
    assert words in message and "parameters.heterogeneity" in message and "\n" not in message


def test_it_needs_a_features_target():
    parameters = (ParameterSpec("k3", 0.0172, 1e-4, 10.0, True, LogUniformPrior(1e-4, 10.0)),
                  ParameterSpec("heterogeneity", 0.1, 0.0, 1.0, True, None))
    with pytest.raises(SpecError, match="heterogeneity widens features targets"):
        Problem(parameters)


def test_the_misfit_warning_uses_the_total_sd():
    from types import SimpleNamespace

    from twitchfit.fit.pipeline import _features_checks

    values = _problem()._index["initial"]  # the paper's twitch, t_c 36.4 ms against 73 +- 2
    predicted = _problem().features_per_target(_problem().full_parameters(values[None, :]))[1]
    mu = float(np.ravel(predicted["t_c"])[0])
    sd = np.hypot(2.0, 0.3 * mu)
    expected = (f"misses t_c by {(mu - 73.0) / sd:+.1f} spreads (predicted {mu:.4g}, "
                f"target 73 +- {sd:.3g})")
    assert any(expected in w for w in _features_checks(_problem(0.3, vary=False),
                                                        SimpleNamespace(values=values)))
    expected = (f"misses t_c by {(mu - 73.0) / 2.0:+.1f} spreads (predicted {mu:.4g}, "
                "target 73 +- 2)")
    assert any(expected in w for w in _features_checks(_problem(), SimpleNamespace(values=values)))
