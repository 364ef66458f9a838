"""The spec key ``[mcmc] moves`` (inputs/spec.py) and the move sets it names (fit/moves.py).

References (that the vectorised moves reproduce emcee's own chains bit for bit is
``tests/test_sampler_speed.py``'s): emcee's sampler given the mixture from the documented start,
which :func:`twitchfit.fit.sampling.sample_posterior` must reproduce as a spec drives it; a
Gaussian of known covariance, which the corrected snooker move must leave invariant (variances of
the whitened draws at a tolerance that follows from their effective number; emcee 3.1.6's own
snooker move shrinks them to about 0.63); and, for a resumed chain, the same spec sampled without
interruption in the same test (equal sample for sample).
"""
from __future__ import annotations

from dataclasses import replace

import emcee
import numpy as np
import pytest

from interrupts import InterruptAfter
from spec_writers import features_spec
from twitchfit.cli import main
from twitchfit.errors import DataError, SpecError
from twitchfit.fit.checkpoint import Checkpoint
from twitchfit.fit.moves import MOVE_SETS, DESnookerMove, make_moves
from twitchfit.fit.pipeline import build_problem, chain_fingerprint
from twitchfit.fit.sampling import initial_ball, sample_posterior
from twitchfit.inputs.spec import MCMC_MOVES, McmcSettings, load_spec

NWALKERS = 16
SEED = 1234




def _spec_path(folder, name="moves_frog", moves=None, max_steps=300, check_every=100):
    """The paper's twitch times as a small features spec, with ``moves`` when given."""
    path = features_spec(folder, name, 36.2, 0.5, 58.4, 0.5, max_steps=max_steps,
                         check_every=check_every, n_starts=1)
    if moves is not None:
        text = path.read_text(encoding="utf-8")
        path.write_text(text.replace("progress = false\n", f"progress = false\nmoves = {moves}\n"),
                        encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def frog(tmp_path_factory):
    """The spec (de_snooker), its problem and a start point inside the order constraint."""
    spec = load_spec(_spec_path(tmp_path_factory.mktemp("moves"), moves='"de_snooker"'))
    prepared = build_problem(spec)
    centre = prepared.problem.initial_coordinates()
    return spec, prepared, centre


def test_move_sets_are_the_names_a_spec_may_give():
    assert tuple(MOVE_SETS) == MCMC_MOVES
    assert McmcSettings().moves == "stretch"
    assert isinstance(make_moves("stretch"), emcee.moves.StretchMove)
    mixture = make_moves("de_snooker")
    assert [weight for _, weight in mixture] == [0.8, 0.2]
    assert isinstance(mixture[0][0], emcee.moves.DEMove)
    assert isinstance(mixture[1][0], emcee.moves.DESnookerMove)


@pytest.mark.slow
def test_spec_key_reaches_emcee(frog):
    spec, prepared, centre = frog
    problem = prepared.problem
    settings = replace(spec.mcmc, progress=False)
    assert settings.moves == "de_snooker"
    posterior = sample_posterior(problem, centre, settings, progress=False)
    # The same run with emcee's own sampler from the start sample_posterior documents.
    initial, _ = initial_ball(problem, centre, NWALKERS, np.random.default_rng(SEED))
    reference = emcee.EnsembleSampler(NWALKERS, problem.ndim, problem.log_posterior,
                                      vectorize=True, moves=make_moves("de_snooker"))
    reference.random_state = np.random.RandomState(SEED).get_state()
    reference.run_mcmc(initial, posterior.n_steps, progress=False)
    np.testing.assert_array_equal(posterior.full_chain,
                                  problem.to_natural(reference.get_chain()))
    again = sample_posterior(problem, centre, settings, progress=False)
    np.testing.assert_array_equal(again.full_chain, posterior.full_chain)
    stretch = sample_posterior(problem, centre, replace(settings, moves="stretch"),
                               progress=False)
    assert stretch.full_chain.shape[1:] == posterior.full_chain.shape[1:]
    assert not np.any(stretch.full_chain[0] == posterior.full_chain[0])  # other moves


@pytest.mark.slow
def test_snooker_move_leaves_a_gaussian_invariant():
    ndim, nwalkers, steps = 4, 16, 1500
    rng = np.random.default_rng(3)
    factor = rng.standard_normal((ndim, ndim)) + 2.0 * np.eye(ndim)
    covariance = factor @ factor.T
    precision = np.linalg.inv(covariance)
    cholesky = np.linalg.cholesky(covariance)

    def log_prob(x):
        return -0.5 * np.einsum("ij,jk,ik->i", x, precision, x)

    sampler = emcee.EnsembleSampler(nwalkers, ndim, log_prob, vectorize=True,
                                    moves=DESnookerMove())
    sampler.random_state = np.random.RandomState(4).get_state()
    sampler.run_mcmc(rng.standard_normal((nwalkers, ndim)) @ cholesky.T, steps, progress=False)
    whitened = np.linalg.solve(cholesky, sampler.get_chain().reshape(-1, ndim).T).T
    tau = float(np.max(sampler.get_autocorr_time(tol=0)))
    # Started from exact draws, every step is a draw from the Gaussian: the whitened coordinates
    # have variance 1, each estimate with sd sqrt(2 / ess), their mean over ndim that / sqrt(ndim).
    ess = nwalkers * steps / tau
    tolerance = 4.0 * np.sqrt(2.0 / ess) / np.sqrt(ndim)
    assert abs(np.mean(np.var(whitened, axis=0)) - 1.0) < tolerance < 0.2
    assert abs(np.mean(whitened)) < 4.0 / np.sqrt(ess)


def test_moves_are_read_and_recorded(tmp_path, frog):
    assert load_spec(_spec_path(tmp_path, "default")).mcmc.moves == "stretch"
    spec, prepared, _ = frog
    assert spec.summary()["mcmc"]["moves"] == "de_snooker"
    assert chain_fingerprint(spec, prepared)["mcmc"]["moves"] == "de_snooker"


@pytest.mark.parametrize("value, shown", [('"de"', "'de'"), ('"Stretch"', "'Stretch'"),
                                          ("1", "got 1 "), ('["stretch"]', "['stretch']")])
def test_bad_moves_are_one_line_naming_the_key(tmp_path, capsys, value, shown):
    path = _spec_path(tmp_path, moves=value)
    with pytest.raises(SpecError) as info:
        load_spec(path)
    message = str(info.value)
    assert len(message.splitlines()) == 1
    assert str(path) in message and "mcmc.moves" in message and shown in message
    assert main(["fit", str(path), "--out", str(tmp_path / "out"), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("twitchfit: error:")
    assert "mcmc.moves" in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_de_snooker_chain_resumes_to_the_uninterrupted_result_and_refuses_other_moves(
        frog, tmp_path):
    spec, prepared, centre = frog
    problem = prepared.problem
    settings = replace(spec.mcmc, max_steps=600, progress=False)
    whole = sample_posterior(problem, centre, settings, progress=False)
    checkpoint = Checkpoint(tmp_path / "chain.h5", chain_fingerprint(spec, prepared))
    # Two evaluations per step (the half-ensembles): this one is in the middle of step 237.
    with pytest.raises(KeyboardInterrupt):
        sample_posterior(InterruptAfter(problem, 2 * 237 + 1), centre, settings,
                         progress=False, checkpoint=checkpoint)
    assert 0 < checkpoint.load().n_steps < 237
    resumed = sample_posterior(problem, centre, settings, progress=False, checkpoint=checkpoint,
                               resume=True)
    np.testing.assert_array_equal(resumed.full_chain, whole.full_chain)
    np.testing.assert_array_equal(resumed.acceptance_fraction, whole.acceptance_fraction)
    assert resumed.tau_history == whole.tau_history
    # The same chain under other moves is refused, naming the sampler settings.
    stretch = replace(spec, mcmc=replace(spec.mcmc, moves="stretch"))
    other = Checkpoint(checkpoint.path, chain_fingerprint(stretch, prepared))
    with pytest.raises(DataError) as info:
        other.load()
    assert "mcmc changed" in str(info.value) and "'moves': 'de_snooker'" in str(info.value)
