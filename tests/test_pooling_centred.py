"""Centred partial pooling: the same model as the non-centred form (their densities differ by the
Jacobian of the change of variables), the recordings' rates log-normal around the population
(scipy's log-normal density), the conditional posterior of a population value and of a spread
by hand, the prior draws, and the sampler's start from the recordings' rates."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from twitchfit.errors import SpecError
from twitchfit.fit.pipeline import build_problem
from twitchfit.fit.pooling import offset_name, recording_rate_name, spread_name
from twitchfit.fit.prior_draws import draws_from_prior
from twitchfit.inputs.spec import load_spec

ROOT = Path(__file__).resolve().parents[1]
PARTIAL = ROOT / "fits" / "frog_tibialis_pooled.toml"
RECORDINGS = ("twitch_1", "twitch_2", "twitch_3", "twitch_4")


def _spec(tmp_path, parameterisation: str | None, mode: str = "partial") -> Path:
    text = PARTIAL.read_text(encoding="utf-8").replace("../data/", f"{ROOT / 'data'}/")
    text = text.replace('mode = "partial"', f'mode = "{mode}"')
    shipped = 'parameterisation = "centred"\n'
    assert shipped in text
    text = text.replace(shipped, "" if parameterisation is None
                        else f'parameterisation = "{parameterisation}"\n')
    path = tmp_path / f"pooled_{parameterisation}_{mode}.toml"
    path.write_text(text, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def problems(tmp_path_factory):
    """(centred, non-centred) problems of the shipped spec's data."""
    folder = tmp_path_factory.mktemp("centred")
    return tuple(build_problem(load_spec(_spec(folder, form))).problem
                 for form in ("centred", "non_centred"))


def _point(problem, rng):
    """A natural-value point of the centred problem near the recordings' posterior: rates 0.16,
    0.06, 0.018 1/ms times e^(0.1 N(0, 1)) per recording, population and spreads drawn too."""
    values = {"amplitude": 0.0166, "baseline": 0.001, "noise_sd": 0.0105}
    for rate, centre in zip(problem.pooling.rates, (0.16, 0.06, 0.018)):
        values[rate] = centre * math.exp(0.05 * rng.standard_normal())
        values[spread_name(rate)] = rng.uniform(0.08, 0.4)
        for recording in RECORDINGS:
            values[recording_rate_name(rate, recording)] = centre * math.exp(
                0.1 * rng.standard_normal())
    return np.array([values[name] for name in problem.varied_names])


def test_the_shipped_spec_is_centred_and_the_default_says_so(problems, tmp_path):
    centred, non_centred = problems
    assert load_spec(_spec(tmp_path, None)).pooling.parameterisation == "centred"
    assert centred.pooling.parameterisation == "centred"
    assert non_centred.pooling.parameterisation == "non_centred"
    assert centred.ndim == non_centred.ndim == 21
    names = set(centred.varied_names)
    for rate in centred.pooling.rates:
        for recording in RECORDINGS:
            assert recording_rate_name(rate, recording) in names
            assert offset_name(rate, recording) in non_centred.varied_names
    # the recordings' rates keep the declared rate's bounds; the population gives their prior
    first = centred.pooling.rates[0]
    declared = next(p for p in centred.varied if p.name == first)
    own = next(p for p in centred.varied if p.name == recording_rate_name(first, RECORDINGS[0]))
    assert (own.min, own.max, own.log_scale, own.prior) == (declared.min, declared.max, True, None)


def test_centred_and_non_centred_are_one_model_up_to_the_jacobian(problems):
    """log p_centred(log k, log s, log k_r) = log p_non_centred(log k, log s, z_r) - sum log s
    over rates and recordings, with log k_r = log k + s z_r (d log k_r / d z_r = s), at 1e-9
    absolute on log posteriors of about 1900."""
    centred, non_centred = problems
    rng = np.random.default_rng(11)
    theta_c = np.array([_point(centred, rng) for _ in range(5)])
    theta_n = np.empty_like(theta_c)
    jacobian = np.zeros(len(theta_c))
    for j, name in enumerate(non_centred.varied_names):
        if name.startswith("offset_"):
            rate, recording = next((r, rec) for r in centred.pooling.rates for rec in RECORDINGS
                                   if offset_name(r, rec) == name)
            k = theta_c[:, centred.varied_names.index(rate)]
            s = theta_c[:, centred.varied_names.index(spread_name(rate))]
            k_r = theta_c[:, centred.varied_names.index(recording_rate_name(rate, recording))]
            theta_n[:, j] = np.log(k_r / k) / s
            jacobian += np.log(s)
        else:
            theta_n[:, j] = theta_c[:, centred.varied_names.index(name)]
    assert np.all(centred.inside(theta_c)) and np.all(non_centred.inside(theta_n))
    left = centred.log_posterior(centred.to_coordinates(theta_c))
    right = non_centred.log_posterior(non_centred.to_coordinates(theta_n)) - jacobian
    assert np.all(np.abs(left) > 1000.0)
    np.testing.assert_allclose(left, right, rtol=0, atol=1e-9)
    # the derived quantities of each form are the other's parameters
    derived = centred.derived(theta_c)
    for j, name in enumerate(non_centred.varied_names):
        if name.startswith("offset_"):
            np.testing.assert_allclose(derived[name], theta_n[:, j], rtol=1e-12)
    derived = non_centred.derived(theta_n)
    for rate in centred.pooling.rates:
        name = recording_rate_name(rate, RECORDINGS[2])
        np.testing.assert_allclose(derived[name], theta_c[:, centred.varied_names.index(name)],
                                   rtol=1e-12)


def test_the_recordings_rates_are_log_normal_around_the_population(problems):
    """population_log_density against scipy's log-normal density (shape s, scale k)."""
    centred, _ = problems
    theta = _point(centred, np.random.default_rng(2))
    expected = 0.0
    names = centred.varied_names
    for rate in centred.pooling.rates:
        k, s = theta[names.index(rate)], theta[names.index(spread_name(rate))]
        for recording in RECORDINGS:
            k_r = theta[names.index(recording_rate_name(rate, recording))]
            expected += stats.lognorm.logpdf(k_r, s, scale=k)
    assert centred.population_log_density(theta[None, :])[0] == pytest.approx(expected, rel=1e-13)
    # log_prior is the declared priors' product times that density
    declared = sum(p.prior.log_pdf(np.array([theta[j]]))[0]
                   for j, p in enumerate(centred.varied) if p.prior is not None)
    assert centred.log_prior(theta[None, :])[0] == pytest.approx(declared + expected, rel=1e-13)


def test_conditional_posterior_of_a_population_value_and_a_spread_by_hand(problems):
    """The data see only the recordings' rates. With those held, log k (log-uniform prior, so
    flat in log k) has the conjugate normal conditional N(mean log k_r, s / sqrt(4)); the spread
    (half-normal of scale 0.3, sampled in log s) has log density
    -s^2 / (2 0.3^2) + log s - 4 log s - S / (2 s^2), S = sum (log k_r - log k)^2."""
    centred, _ = problems
    names = centred.varied_names
    theta = _point(centred, np.random.default_rng(4))
    rate = centred.pooling.rates[1]
    logs = np.log([theta[names.index(recording_rate_name(rate, r))] for r in RECORDINGS])
    j, js = names.index(rate), names.index(spread_name(rate))
    s = theta[js]
    u = centred.to_coordinates(theta)
    # population value: a quadratic in log k with its maximum at the mean of log k_r
    steps = np.array([-0.04, -0.01, 0.02, 0.03])
    points = np.repeat(u[None, :], steps.size + 1, axis=0)
    points[1:, j] = logs.mean() + steps
    points[0, j] = logs.mean()
    assert np.all(centred.inside(centred.to_natural(points)))
    lp = centred.log_posterior(points)
    np.testing.assert_allclose(lp[1:] - lp[0], -4.0 * steps ** 2 / (2.0 * s * s), rtol=1e-9,
                               atol=1e-10)
    # spread
    spreads = np.array([0.1, 0.2, 0.35, 0.6])
    points = np.repeat(u[None, :], spreads.size, axis=0)
    points[:, js] = np.log(spreads)
    lp = centred.log_posterior(points)
    squares = float(np.sum((logs - u[j]) ** 2))
    by_hand = (-spreads ** 2 / (2 * 0.3 ** 2) - 3.0 * np.log(spreads)
               - squares / (2.0 * spreads ** 2))
    np.testing.assert_allclose(lp - lp[0], by_hand - by_hand[0], rtol=1e-10, atol=1e-9)


def test_prior_draws_of_the_recordings_rates_are_the_population(problems):
    """Centred prior draws: (log k_r - log k) / spread_k is standard normal (Kolmogorov-Smirnov,
    seed 5, 4000 draws: p > 0.001), and every draw keeps the order per recording."""
    centred, _ = problems
    draws = draws_from_prior(centred, np.random.default_rng(5), 4000)
    assert np.all(centred.inside(draws))
    names = centred.varied_names
    rate = centred.pooling.rates[0]
    z = (np.log(draws[:, names.index(recording_rate_name(rate, RECORDINGS[1]))]
                / draws[:, names.index(rate)]) / draws[:, names.index(spread_name(rate))])
    # bounds and the order constraint truncate the normal a little: test the central part
    assert stats.kstest(z, "norm").pvalue > 0.001
    assert abs(np.mean(z)) < 4 * 1.0 / math.sqrt(z.size)


def test_sampling_starts_at_the_recordings_rates(problems):
    """The start puts log k at the mean of log k_r and the spread at their sd (ddof 1); in the
    non-centred form the offsets reproduce the recordings' rates."""
    centred, non_centred = problems
    theta = _point(centred, np.random.default_rng(8))
    theta[centred.varied_names.index(spread_name(centred.pooling.rates[0]))] = 0.001
    start = centred.to_natural(centred.sampling_centre(centred.to_coordinates(theta)))
    names = centred.varied_names
    for rate in centred.pooling.rates:
        logs = np.log([theta[names.index(recording_rate_name(rate, r))] for r in RECORDINGS])
        assert start[names.index(rate)] == pytest.approx(math.exp(logs.mean()), rel=1e-13)
        assert start[names.index(spread_name(rate))] == pytest.approx(np.std(logs, ddof=1),
                                                                       rel=1e-12)
    assert centred.log_posterior(centred.to_coordinates(start)[None, :])[0] > \
        centred.log_posterior(centred.to_coordinates(theta)[None, :])[0]
    u = non_centred.initial_coordinates()
    moved = non_centred.sampling_centre(u)
    full = non_centred.full_parameters(non_centred.to_natural(u)[None, :])
    after = non_centred.full_parameters(non_centred.to_natural(moved)[None, :])
    for recording in RECORDINGS:
        for rate, value in non_centred.recording_rates(full, recording).items():
            assert non_centred.recording_rates(after, recording)[rate][0] == pytest.approx(
                value[0], rel=1e-12)


def test_a_parameterisation_needs_partial_pooling_and_a_known_name(tmp_path):
    with pytest.raises(SpecError) as caught:
        load_spec(_spec(tmp_path, "non_centred", mode="none"))
    assert "pooling.parameterisation" in caught.value.one_line()
    with pytest.raises(SpecError) as caught:
        load_spec(_spec(tmp_path, "centered"))
    assert "pooling.parameterisation" in caught.value.one_line()
    assert "'centred', 'non_centred'" in caught.value.one_line()


def test_pooling_with_a_temperature_model_is_refused_in_one_line(tmp_path, capsys):
    """[pooling] and [temperature] in one spec are not built: one line naming [pooling]."""
    from twitchfit.cli.main import main

    text = _spec(tmp_path, None).read_text(encoding="utf-8").replace(
        "[pooling]\n", '[temperature]\nreference_c = 10.0\nform = "q10"\nrates = ["k1", "k2", '
        '"k3"]\n\n[pooling]\n')
    path = tmp_path / "pooled_temperature.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(SpecError) as caught:
        load_spec(path)
    messages = [error.one_line() for error in getattr(caught.value, "errors", [caught.value])]
    assert any("pooling" in line and "cannot be combined with [temperature]" in line
               for line in messages), messages
    assert main(["fit", str(path), "--out", str(tmp_path / "out")]) == 2
    assert not (tmp_path / "out").exists()
    assert "cannot be combined with [temperature]" in capsys.readouterr().err
