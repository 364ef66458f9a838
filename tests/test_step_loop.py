"""The sampling loop without per-step random-state copies equals emcee's, bit for bit (no timing).

Reference: :meth:`emcee.EnsembleSampler.sample` itself, from the same seed, on the frog times
problem (and a Gaussian for the moves emcee mixes).
"""
from __future__ import annotations

import emcee
import numpy as np
import pytest

from twitchfit.fit.checkpoint import Checkpoint
from twitchfit.fit.moves import DEMove, StretchMove
from twitchfit.fit.sampling import EnsembleSampler
from twitchfit.fit.step_loop import sample_steps


def _gaussian(u):
    return -0.5 * np.sum(u * u / np.array([1.0, 4.0, 0.25]), axis=1)


def _run(sampler_class, moves, steps=30, backend=None):
    start = 0.1 * np.random.default_rng(4).standard_normal((12, 3))
    sampler = sampler_class(12, 3, _gaussian, vectorize=True, moves=moves, backend=backend)
    sampler.random_state = np.random.RandomState(9).get_state()
    state = sampler.run_mcmc(start, steps, progress=False)
    return sampler, state


@pytest.mark.parametrize("moves", [
    lambda: emcee.moves.StretchMove(),
    lambda: [(emcee.moves.DEMove(), 0.8), (emcee.moves.DESnookerMove(), 0.2)],
])
def test_the_chain_and_the_final_random_state_are_emcee_s(moves):
    ours, our_state = _run(EnsembleSampler, moves())
    theirs, their_state = _run(emcee.EnsembleSampler, moves())
    np.testing.assert_array_equal(ours.get_chain(), theirs.get_chain())
    np.testing.assert_array_equal(ours.get_log_prob(), theirs.get_log_prob())
    np.testing.assert_array_equal(ours.backend.accepted, theirs.backend.accepted)
    for mine, emcee_s in zip(our_state.random_state, their_state.random_state):
        np.testing.assert_array_equal(mine, emcee_s)
    assert 0 < np.sum(theirs.backend.accepted) < 12 * 30  # the chain moved, not always


def test_a_checkpoint_backend_gets_emcee_s_random_state_at_every_step(tmp_path):
    checkpoint = Checkpoint(tmp_path / "run.chain.h5", {"test": 1})
    sampler = EnsembleSampler(12, 3, _gaussian, vectorize=True, backend=checkpoint)
    sampler.random_state = np.random.RandomState(9).get_state()
    start = 0.1 * np.random.default_rng(4).standard_normal((12, 3))
    theirs = emcee.EnsembleSampler(12, 3, _gaussian, vectorize=True)
    theirs.random_state = np.random.RandomState(9).get_state()
    for ours, emcee_s in zip(sampler.sample(start, iterations=5),
                             theirs.sample(start, iterations=5)):
        for mine, expected in zip(ours.random_state, emcee_s.random_state):
            np.testing.assert_array_equal(mine, expected)
        for mine, expected in zip(checkpoint.random_state, emcee_s.random_state):
            np.testing.assert_array_equal(mine, expected)


def test_other_options_take_emcee_s_loop():
    sampler = EnsembleSampler(12, 3, _gaussian, vectorize=True)
    start = 0.1 * np.random.default_rng(4).standard_normal((12, 3))
    states = list(sample_steps(sampler, start, iterations=4, thin_by=2))
    assert len(states) == 4 and sampler.iteration == 4
    assert all(state.random_state is not None for state in states)  # emcee's: every step


@pytest.mark.slow
@pytest.mark.parametrize("max_steps", [300, 350])
def test_the_posterior_s_tau_is_emcee_s_estimate_of_the_whole_chain(max_steps):
    """At a check (300 steps) the check's estimate is reused; after it (350) it is computed."""
    from emcee.autocorr import integrated_time

    from twitchfit.fit.problem import Problem
    from twitchfit.fit.sampling import sample_posterior
    from twitchfit.inputs.priors import LogUniformPrior
    from twitchfit.inputs.spec import FeaturesTarget, McmcSettings, ParameterSpec

    parameters = tuple(ParameterSpec(name, value, 1e-4, 10.0, True, LogUniformPrior(1e-4, 10.0))
                       for name, value in (("k1", 0.158), ("k2", 0.0628), ("k3", 0.0172),
                                           ("amplitude", 0.0166)))
    problem = Problem(parameters, features=(FeaturesTarget(36.2, 0.5, 58.4, 0.5, 1.0, 0.05),),
                      order=("k1", "k2", "k3"))
    settings = McmcSettings(nwalkers=16, max_steps=max_steps, seed=5, check_every=100,
                            progress=False)
    posterior = sample_posterior(problem, problem.initial_coordinates(), settings)
    assert posterior.n_steps == max_steps and not posterior.converged
    chain = problem.to_coordinates(posterior.full_chain)
    expected = integrated_time(chain, tol=0, quiet=True)
    np.testing.assert_allclose(posterior.tau, expected, rtol=1e-12, atol=0.0)


def _gaussian_with_blob(u):
    """A log probability with a blob (emcee's own sampler, one walker per call)."""
    return _gaussian(u[None, :])[0], float(u[0] + u[1])


@pytest.mark.parametrize("ours, theirs", [
    (lambda: StretchMove(), lambda: emcee.moves.StretchMove()),
    (lambda: DEMove(), lambda: emcee.moves.DEMove()),
])
def test_the_vectorised_moves_keep_emcee_s_blobs(ours, theirs):
    chains = []
    for moves in (ours(), theirs()):
        start = 0.1 * np.random.default_rng(4).standard_normal((12, 3))
        sampler = emcee.EnsembleSampler(12, 3, _gaussian_with_blob, moves=moves)
        sampler.random_state = np.random.RandomState(9).get_state()
        sampler.run_mcmc(start, 25, progress=False)
        chains.append((sampler.get_chain(), sampler.get_log_prob(), sampler.get_blobs()))
    for mine, emcee_s in zip(*chains):
        np.testing.assert_array_equal(mine, emcee_s)
