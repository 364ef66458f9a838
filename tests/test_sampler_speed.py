"""The Gaussian start (fit/start_ball.py), the blob-free sampler (fit/sampling.py) and the
vectorised stretch and differential-evolution moves (fit/moves.py).

References: a problem whose posterior is exactly Gaussian (amplitude and baseline of a trace with
fixed rates, normal priors, sampled as they are), whose curvature is ``X^T X / sigma^2`` plus the
prior precisions by hand; draws from it against that covariance at a tolerance that follows from
their number; and emcee's own ``EnsembleSampler``, ``StretchMove`` and ``DEMove``, whose chain the
subclasses must reproduce bit for bit. No timing.
"""
from __future__ import annotations

import emcee
import numpy as np
import pytest

from twitchfit.fit.moves import DEMove, StretchMove
from twitchfit.fit.problem import Problem, TraceData
from twitchfit.fit.sampling import EnsembleSampler
from twitchfit.fit.start_ball import gaussian_ball, posterior_curvature
from twitchfit.inputs.priors import LogNormalPrior, LogUniformPrior, NormalPrior
from twitchfit.inputs.spec import FeaturesTarget, ParameterSpec
from twitchfit.model.closed_form import shape_matrix

SIGMA = 0.01
PRIOR_SD = {"amplitude": 0.01, "baseline": 0.02}
RATES = {"k1": 0.1578, "k2": 0.0628, "k3": 0.0172}


def _gaussian_problem():
    time_ms = 0.5 * np.arange(400)
    shape = shape_matrix(time_ms, *(np.array([RATES[name]]) for name in RATES),
                         np.array([1.5]))[0]
    rng = np.random.default_rng(11)
    signal = 0.0166 * shape + 0.002 + SIGMA * rng.standard_normal(time_ms.size)
    parameters = [ParameterSpec(name, value, 1e-4, 10.0, False, None, log_scale=True)
                  for name, value in RATES.items()]
    parameters += [
        ParameterSpec("onset", 1.5, 0.0, 10.0, False, None, log_scale=False),
        ParameterSpec("amplitude", 0.0166, -1.0, 1.0, True,
                      NormalPrior(0.02, PRIOR_SD["amplitude"]), log_scale=False),
        ParameterSpec("baseline", 0.0, -1.0, 1.0, True, NormalPrior(0.0, PRIOR_SD["baseline"]),
                      log_scale=False),
    ]
    trace = TraceData(time_ms, signal, SIGMA)
    problem = Problem(tuple(parameters), traces=(trace,))
    design = np.stack([shape, np.ones_like(shape)], axis=1)
    curvature = design.T @ design / SIGMA ** 2 + np.diag(
        [PRIOR_SD["amplitude"] ** -2, PRIOR_SD["baseline"] ** -2])
    return problem, curvature


def test_curvature_of_a_gaussian_posterior():
    problem, expected = _gaussian_problem()
    centre = np.array([0.0166, 0.002])
    np.testing.assert_allclose(posterior_curvature(problem, centre), expected, rtol=1e-6)


def test_draws_have_the_inverse_curvature_as_covariance():
    problem, curvature = _gaussian_problem()
    centre = np.array([0.0166, 0.002])
    n = 4000
    draws = gaussian_ball(problem, centre, n, np.random.default_rng(5))
    covariance = np.linalg.inv(curvature)
    sd = np.sqrt(np.diag(covariance))
    # the mean of n draws is within 4 of its standard errors; the sd within 4 of theirs
    np.testing.assert_array_less(np.abs(draws.mean(axis=0) - centre), 4.0 * sd / np.sqrt(n))
    np.testing.assert_array_less(np.abs(draws.std(axis=0) / sd - 1.0), 4.0 / np.sqrt(2.0 * n))
    correlation = covariance[0, 1] / (sd[0] * sd[1])
    assert abs(np.corrcoef(draws.T)[0, 1] - correlation) < 4.0 * (1 - correlation ** 2) / np.sqrt(n)


def test_no_gaussian_start_on_a_bound():
    problem, _ = _gaussian_problem()
    assert gaussian_ball(problem, np.array([1.0, 0.002]), 8, np.random.default_rng(1)) is None


def _frog_problem():
    parameters = (
        ParameterSpec("k1", 0.1578, 1e-3, 10.0, True, LogNormalPrior(0.1578, 0.3)),
        ParameterSpec("k2", 0.0628, 1e-3, 10.0, True, LogNormalPrior(0.0628, 0.3)),
        ParameterSpec("k3", 0.0172, 1e-4, 10.0, True, LogUniformPrior(1e-4, 10.0)),
        ParameterSpec("amplitude", 0.0166, 1e-4, 10.0, True, LogUniformPrior(1e-4, 10.0)),
    )
    target = FeaturesTarget(t_c=36.2, t_c_sd=0.5, t_half=58.4, t_half_sd=0.5, f_peak=1.0,
                            f_peak_sd=0.05)
    return Problem(parameters, features=(target,), order=("k1", "k2", "k3"))


@pytest.mark.parametrize("theirs, ours", [(emcee.moves.StretchMove, StretchMove),
                                           (emcee.moves.DEMove, DEMove)])
def test_sampler_reproduces_emcee_chain(theirs, ours):
    problem = _frog_problem()
    centre = problem.initial_coordinates()
    start = centre + 1e-3 * np.random.default_rng(2).standard_normal((16, centre.size))
    chains = []
    for sampler_class, move in ((emcee.EnsembleSampler, theirs), (EnsembleSampler, ours)):
        sampler = sampler_class(16, problem.ndim, problem.log_posterior, vectorize=True,
                                moves=move())
        sampler.random_state = np.random.RandomState(7).get_state()
        sampler.run_mcmc(start, 40, progress=False)
        chains.append((sampler.get_chain(), sampler.get_log_prob()))
    np.testing.assert_array_equal(chains[0][0], chains[1][0])
    np.testing.assert_array_equal(chains[0][1], chains[1][1])
    assert 0.2 < np.mean(np.diff(chains[1][1], axis=0) != 0) < 0.9  # both outcomes occur
