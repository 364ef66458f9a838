"""The compiled log posterior and stretch steps equal the Python ones bit for bit (no timing).

References: :meth:`twitchfit.fit.problem.Problem.log_posterior` for the compiled log posterior
(twitchfit.fit.compiled_posterior); emcee's own :class:`emcee.EnsembleSampler` with its
:class:`emcee.moves.StretchMove`, from the same seed, for the compiled steps
(twitchfit.fit.compiled_stretch): the same chain, log posteriors, acceptances and final random
state.
"""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import emcee
import numpy as np
import pytest

from twitchfit.fit import sampling
from twitchfit.fit.least_squares import fit_least_squares
from twitchfit.fit.moves import make_moves
from twitchfit.fit.pipeline import build_problem
from twitchfit.fit.sampling import EnsembleSampler, advance, initial_ball, sample_posterior
from twitchfit.inputs.spec import load_spec

ROOT = Path(__file__).resolve().parents[1]
FROG = ROOT / "fits" / "frog_tibialis_10C.toml"

#: The frog spec with a varied onset (normal prior), a fixed scale of 2 and a second target of
#: two values, so every quantity of the compiled form comes from a column or a fixed value.
VARIANT = FROG.read_text().replace('''[[targets]]''', '''[[targets]]
kind = "features"
t_c = 40.0
t_c_sd = 2.0
t_half = 55.0
t_half_sd = 3.0

[[targets]]''', 1).replace('''[constraints]''', '''[parameters.onset]
value = 1.0
min = -5.0
max = 5.0
prior = { dist = "normal", mu = 1.0, sigma = 1.0 }

[parameters.scale]
value = 2.0
vary = false

[constraints]''')


#: The amplitude computed from a varied k1_star (p0 and k2_star fixed).
K1_STAR = '''[parameters.p0]
value = 1.0
vary = false

[parameters.k2_star]
value = 0.0572
vary = false

[parameters.k1_star]
value = 0.29'''


@pytest.fixture(scope="module")
def frog():
    problem = build_problem(load_spec(FROG)).problem
    least = fit_least_squares(problem, n_starts=2, seed=1)
    start, _ = initial_ball(problem, least.coordinates, 32, np.random.default_rng(1))
    return problem, start


def _ensemble(problem, count, seed, width):
    """Walkers around the spec's values, wide enough that some leave the bounds or the order."""
    rng = np.random.default_rng(seed)
    return problem.initial_coordinates() + rng.normal(0.0, width, (count, problem.ndim))


@pytest.mark.parametrize("text", ["frog", "variant", "frog_tibialis_10C_trace",
                                  "frog_tibialis_10C_trace_ar1"])
def test_the_compiled_log_posterior_is_the_problem_s_bit_for_bit(tmp_path, text):
    # The trace's n log(sigma) may differ in the last bit (NumPy's vectorised logarithm against
    # the C library's); on the machines this was written on it does not, so equality is asked.
    path = FROG if text == "frog" else ROOT / "fits" / f"{text}.toml"
    if text == "variant":
        path = tmp_path / "variant.toml"
        path.write_text(VARIANT)
    problem = build_problem(load_spec(path)).problem
    compiled = problem.compiled_log_posterior()
    assert compiled is not None
    u = _ensemble(problem, 400, 3, 0.3 if problem.traces else 1.5)
    expected = problem.log_posterior(u.copy())
    assert 20 < np.sum(np.isfinite(expected)) < 400  # inside and outside the prior's support
    np.testing.assert_array_equal(compiled.evaluate(u), expected)


@pytest.mark.parametrize("path, change", [
    ("fits/frog_tibialis_pooled.toml", None),  # partial pooling
    ("fits/synthetic_tetanus_cooperative.toml", None),  # a pulse train, another model
    ("fits/models/table1_cat_anterior_tibialis_37c_ruch1965_chain_4.toml", None),  # another model
    ("fits/frog_anterior_tibialis_temperature.toml", None),  # conditions of their own
    ("fits/frog_tibialis_10C.toml", ("[parameters.amplitude]\nvalue = 0.016588", K1_STAR)),
])
def test_problems_without_the_compiled_form(tmp_path, path, change):
    if change is not None:
        text = (ROOT / path).read_text()
        assert change[0] in text
        path = tmp_path / "k1_star.toml"
        path.write_text(text.replace(*change))
    problem = build_problem(load_spec(ROOT / path)).problem
    assert problem.compiled_log_posterior() is None


def _emcee_run(problem, start, steps, seed=11):
    sampler = emcee.EnsembleSampler(len(start), problem.ndim, problem.log_posterior,
                                    vectorize=True, moves=emcee.moves.StretchMove())
    sampler.random_state = np.random.RandomState(seed).get_state()
    state = sampler.run_mcmc(start, steps, progress=False)
    return sampler, state


def _ours(problem, start, seed=11):
    sampler = EnsembleSampler(len(start), problem.ndim, problem.log_posterior, vectorize=True,
                              moves=make_moves("stretch"))
    sampler.random_state = np.random.RandomState(seed).get_state()
    return sampler


def _assert_same_run(ours, theirs, their_state):
    np.testing.assert_array_equal(ours.get_chain(), theirs.get_chain())
    np.testing.assert_array_equal(ours.get_log_prob(), theirs.get_log_prob())
    np.testing.assert_array_equal(ours.backend.accepted, theirs.backend.accepted)
    for mine, expected in zip(ours.random_state, their_state.random_state):
        np.testing.assert_array_equal(mine, expected)


def test_compiled_steps_are_emcee_s_chain(frog):
    problem, start = frog
    theirs, their_state = _emcee_run(problem, start, 120)
    ours = _ours(problem, start)
    assert sampling.COMPILED
    blocks = list(advance(ours, problem, start, 120, check_every=50))
    assert blocks == [50, 50, 20]  # compiled blocks up to each check, not one step at a time
    _assert_same_run(ours, theirs, their_state)
    assert 0.2 < np.mean(theirs.acceptance_fraction) < 0.8  # the chain moved, not always


def test_a_run_continued_mid_block_is_the_uninterrupted_one(frog):
    problem, start = frog
    theirs, their_state = _emcee_run(problem, start, 120)
    ours = _ours(problem, start)
    assert list(advance(ours, problem, start, 37, check_every=50)) == [37]
    continued = list(advance(ours, problem, ours.get_last_sample(), 83, check_every=50,
                             skip_initial_state_check=True))
    assert continued == [13, 50, 20]
    _assert_same_run(ours, theirs, their_state)


def test_unequal_halves_of_an_odd_ensemble(frog):
    problem, start = frog
    odd = np.vstack([start, start[:1] + 1e-4])
    theirs, their_state = _emcee_run(problem, odd, 40)
    ours = _ours(problem, odd)
    list(advance(ours, problem, odd, 40, check_every=500))
    _assert_same_run(ours, theirs, their_state)


def test_an_overflowing_proposal_raises_emcee_s_error(frog):
    problem, start = frog
    huge = np.where(np.arange(32)[:, None] % 2 == 0, 1e308, -1e308) * np.ones((32, 4))
    huge = huge * (1.0 + 0.01 * np.random.default_rng(0).random((32, 4)))
    with pytest.raises(ValueError, match="infinite"), np.errstate(over="ignore"):
        _emcee_run(problem, huge, 1)
    with pytest.raises(ValueError, match="infinite"):
        list(advance(_ours(problem, huge), problem, huge, 1, check_every=500,
                     skip_initial_state_check=True))


def test_the_fit_s_posterior_does_not_depend_on_the_compiled_path(frog, monkeypatch):
    problem, start = frog
    settings = replace(load_spec(FROG).mcmc, max_steps=1500)
    centre = np.mean(start, axis=0)
    compiled = sample_posterior(problem, centre, settings, progress=False)
    monkeypatch.setattr(sampling, "COMPILED", False)
    python = sample_posterior(problem, centre, settings, progress=False)
    np.testing.assert_array_equal(compiled.full_chain, python.full_chain)
    np.testing.assert_array_equal(compiled.log_prob, python.log_prob)
    assert compiled.tau_history == python.tau_history
    assert (compiled.n_steps, compiled.burn, compiled.thin) == (
        python.n_steps, python.burn, python.thin)


def test_compiled_steps_of_a_trace_fit_are_emcee_s_chain():
    # AR(1) noise, varied baseline, noise sd and coefficient: the trace part of the compiled
    # posterior in every step.
    problem = build_problem(load_spec(ROOT / "fits" / "frog_tibialis_10C_trace_ar1.toml")).problem
    least = fit_least_squares(problem, n_starts=1, seed=1)
    start, _ = initial_ball(problem, least.coordinates, 32, np.random.default_rng(2))
    theirs, their_state = _emcee_run(problem, start, 60)
    ours = _ours(problem, start)
    assert list(advance(ours, problem, start, 60, check_every=25)) == [25, 25, 10]
    _assert_same_run(ours, theirs, their_state)
    assert 0.1 < np.mean(theirs.acceptance_fraction) < 0.9
