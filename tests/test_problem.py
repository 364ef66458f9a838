"""The objective and the least-squares stage on hand-built problems (no spec files).

References are hand-derived: prior supports, exact symmetries of the model, and noise levels of
synthetic data generated here with fixed seeds.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from twitchfit.errors import SpecError
from twitchfit.fit.least_squares import _sort_ordered, fit_least_squares
from twitchfit.fit.pipeline import _check_feasibility
from twitchfit.fit.problem import Problem, TraceData
from twitchfit.inputs.priors import LogUniformPrior, NormalPrior, UniformPrior
from twitchfit.inputs.spec import FeaturesTarget, ParameterSpec
from twitchfit.model.closed_form import shape_matrix
from twitchfit.model.features import twitch_features
from twitchfit.model.parameters import PAPER_PARAMETERS as P


def rate(name, value, prior=None, lower=1e-3, upper=1.0):
    return ParameterSpec(name, value, lower, upper, True,
                               prior if prior is not None else LogUniformPrior(lower, upper))


def test_a_prior_narrower_than_the_bounds_narrows_them():
    problem = Problem((rate("k1", 0.15, UniformPrior(0.1, 0.2)), rate("k2", 0.06),
                       rate("k3", 0.02)),
                      features=(FeaturesTarget(36.2, 0.5, 58.4, 0.5),))
    inside = problem.log_prior(np.array([[0.15, 0.06, 0.02]]))
    outside = problem.log_prior(np.array([[0.5, 0.06, 0.02]]))
    assert math.isfinite(inside[0]) and outside[0] == -math.inf
    assert problem.varied[0].min == 0.1 and problem.varied[0].max == 0.2


def test_log_posterior_adds_the_log_jacobian_of_log_coordinates():
    problem = Problem((rate("k1", 0.15), rate("k2", 0.06), rate("k3", 0.02)),
                      features=(FeaturesTarget(36.2, 0.5, 58.4, 0.5),))
    theta = np.array([[0.15, 0.06, 0.02]])
    u = np.log(theta)
    expected = problem.log_prior(theta) + problem.log_likelihood(theta) + np.sum(u)
    assert problem.log_posterior(u)[0] == pytest.approx(expected[0], rel=1e-13)


def test_order_constraint_rejects_misordered_rates():
    problem = Problem((rate("k1", 0.15), rate("k2", 0.06), rate("k3", 0.02)),
                      features=(FeaturesTarget(36.2, 0.5, 58.4, 0.5),), order=("k1", "k2", "k3"))
    assert problem.inside(np.array([[0.15, 0.06, 0.02]]))[0]
    assert not problem.inside(np.array([[0.06, 0.15, 0.02]]))[0]


def _calcium_problem(order):
    time = np.arange(0.0, 200.0, 1.0)
    truth = (0.0628, 0.1578, 0.5)
    signal = P.p0 * P.k1_star * shape_matrix(time, np.array([truth[0]]), np.array([truth[1]]),
                                             np.array([truth[2]]), np.array([0.0]), "calcium")[0]
    parameters = (rate("k1", truth[0]), rate("k2", truth[1]), rate("k3", truth[2]),
                  ParameterSpec("k1_star", P.k1_star, 0.0, math.inf, False),
                  ParameterSpec("k2_star", P.k2_star, 0.0, math.inf, False),
                  ParameterSpec("p0", 1.0, 0.0, math.inf, False))
    trace = TraceData(time, signal, 0.001, kind="calcium")
    return Problem(parameters, traces=(trace,), order=order), np.array(truth)


def test_ordering_is_applied_only_where_it_is_a_symmetry():
    # Calcium depends on k1, k2 but not on k3: sorting (k1, k2, k3) would change the fit.
    problem, truth = _calcium_problem(("k1", "k2", "k3"))
    assert np.array_equal(_sort_ordered(problem, truth), truth)
    # Sorting k1 >= k2 alone is an exact symmetry of the calcium shape.
    problem, truth = _calcium_problem(("k1", "k2"))
    swapped = _sort_ordered(problem, truth)
    assert swapped[0] >= swapped[1]
    chi_truth = np.sum(problem.residuals(truth) ** 2)
    chi_swapped = np.sum(problem.residuals(swapped) ** 2)
    assert chi_swapped == pytest.approx(chi_truth, abs=1e-12)


def test_noise_is_estimated_only_from_the_traces_that_fit_it():
    rng = np.random.default_rng(7)
    time = np.arange(0.0, 300.0, 1.0)
    k = np.array([[P.k1], [P.k2], [P.k3]])
    clean = shape_matrix(time, k[0], k[1], k[2], np.array([0.0]))[0] * 60.0
    quiet = clean + rng.normal(0.0, 0.001, time.size)     # stated noise 0.001
    noisy = clean + rng.normal(0.0, 0.02, time.size)      # noise to be fitted, true sd 0.02
    parameters = (rate("k1", 0.15), rate("k2", 0.06), rate("k3", 0.02),
                  rate("amplitude", 60.0 * P.p0, LogUniformPrior(1.0, 100.0), 1.0, 100.0),
                  ParameterSpec("noise_sd", 0.005, 1e-5, 1.0, True, LogUniformPrior(1e-5, 1.0)))
    problem = Problem(parameters, traces=(TraceData(time, quiet, 0.001),
                                          TraceData(time, noisy, None)),
                      order=("k1", "k2", "k3"))
    fit = fit_least_squares(problem, n_starts=3, seed=1)
    noise = fit.values[list(fit.names).index("noise_sd")]
    # The sample sd of 300 N(0, 0.02) draws is 0.02 within about 3 * 0.02 / sqrt(600) = 0.0025.
    assert abs(noise - 0.02) < 0.0025


def test_only_noise_varied_is_refused():
    with pytest.raises(SpecError) as error:
        Problem((ParameterSpec("noise_sd", 0.01, 1e-4, 1.0, True, LogUniformPrior(1e-4, 1.0)),),
                traces=(TraceData(np.arange(3.0), np.zeros(3), None),))
    assert error.value.field == "parameters.noise_sd.vary"


def test_reachability_accounts_for_a_fixed_onset():
    # t_half / t_c = 45 / 44 is below the minimum 1.078; a fixed 5 ms latency makes the cascade's
    # own time to peak 39 ms, and 45 / 39 = 1.154 is reachable.
    features = (FeaturesTarget(44.0, 0.5, 45.0, 0.5),)
    rates = (rate("k1", 0.15), rate("k2", 0.06), rate("k3", 0.02))
    without = _check_feasibility(Problem(rates, features=features))
    onset = ParameterSpec("onset", 5.0, 0.0, 10.0, False, None, log_scale=False)
    with_onset = _check_feasibility(Problem(rates + (onset,), features=features))
    assert not without[0]["feasible"] and with_onset[0]["feasible"]


def test_identifiability_measures_linear_parameters_in_prior_sds():
    rng = np.random.default_rng(3)
    time = np.arange(0.0, 300.0, 1.0)
    amplitude = 1.0 / twitch_features(P.k1, 1.0, P.k2, 1.0, P.k3, 1.0).f_peak
    k = [np.array([v]) for v in (P.k1, P.k2, P.k3)]
    signal = amplitude * shape_matrix(time, *k, np.array([0.0]))[0] + rng.normal(0.0, 0.01,
                                                                                 time.size)
    parameters = (rate("k1", 0.15), rate("k2", 0.06), rate("k3", 0.02),
                  rate("amplitude", 0.02, LogUniformPrior(1e-4, 1.0), 1e-4, 1.0),
                  ParameterSpec("baseline", 0.0, -1.0, 1.0, True, NormalPrior(0.0, 0.02),
                                      log_scale=False))
    problem = Problem(parameters, traces=(TraceData(time, signal, 0.01),), order=("k1", "k2", "k3"))
    fit = fit_least_squares(problem, n_starts=3, seed=1)
    # A 300-point trace with 1 % noise determines everything, the baseline to well under its prior
    # sd.
    assert fit.identifiability["undetermined"] == []
    assert all(entry["determined_by_data"] for entry in fit.identifiability["parameters"].values())


def test_a_features_target_the_fit_cannot_meet_is_reported():
    from twitchfit.fit.pipeline import _features_checks

    # A clean 10 degree C trace and a features target twice as slow: the trace wins, the target is
    # missed.
    time = np.arange(0.0, 300.0, 1.0)
    k = [np.array([v]) for v in (P.k1, P.k2, P.k3)]
    signal = 60.0 * shape_matrix(time, *k, np.array([0.0]))[0]
    parameters = (rate("k1", 0.15), rate("k2", 0.06), rate("k3", 0.02),
                  rate("amplitude", 60.0, LogUniformPrior(1.0, 100.0), 1.0, 100.0))
    problem = Problem(parameters, features=(FeaturesTarget(72.7, 3.6, 127.3, 3.6,
                                                         label="targets[1]"),),
                      traces=(TraceData(time, signal, 1e-3),), order=("k1", "k2", "k3"))
    fit = fit_least_squares(problem, n_starts=2, seed=1)
    warnings = _features_checks(problem, fit)
    assert len(warnings) == 2 and all("targets[1]: the fit misses" in w for w in warnings)
    # A target the fit meets raises nothing.
    met = Problem(parameters, features=(FeaturesTarget(36.43, 0.5, 58.09, 0.5),),
                  order=("k1", "k2", "k3"))
    assert _features_checks(met, fit_least_squares(met, n_starts=2, seed=1)) == []
