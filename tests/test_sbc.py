"""Simulation-based calibration and recovery studies (twitchfit.fit.calibration, ``twitchfit
validate``).

The statistics are checked against scipy and against an exactly known posterior (a conjugate normal
model) where calibrated and miscalibrated rank draws are made on purpose; the prior draws against an
independent sampler (scipy.stats); the CLI runs a small study end to end. The full studies (N = 200)
are ``validation/sbc_studies.py``; their numbers are in the README.
"""
from __future__ import annotations

import json

import numpy as np
import pytest
from scipy import stats

from spec_writers import features_spec
from twitchfit.cli import main
from twitchfit.fit.calibration import (
    RANK_DRAWS,
    coverage,
    draw_from_prior,
    rank_histogram,
    simulate_problem,
)
from twitchfit.fit.pipeline import build_problem
from twitchfit.inputs.spec import load_spec

#: Every test here runs fits or subprocesses (minutes in all): ``-m "not slow"`` skips them.
pytestmark = pytest.mark.slow

SEED = 20261213
#: Significance level of each goodness-of-fit test of the prior draws.
KS_ALPHA = 1e-3


@pytest.fixture(scope="module")
def spec_path(tmp_path_factory):
    folder = tmp_path_factory.mktemp("sbc_spec")
    return features_spec(folder, "sbc_frog", 36.2, 0.5, 58.4, 0.5, max_steps=2000, check_every=250)


@pytest.fixture(scope="module")
def prepared(spec_path):
    return build_problem(load_spec(spec_path))


def test_rank_histogram_matches_scipy():
    ranks = np.array([0, 5, 9, 10, 10, 55, 99, 99, 42, 73, 18, 88])
    histogram = rank_histogram(ranks)
    assert histogram["counts"] == [3, 3, 0, 0, 1, 1, 0, 1, 1, 2]  # by hand: bins of 10 ranks
    expected = stats.chisquare(histogram["counts"])
    assert histogram["chi_square"] == pytest.approx(expected.statistic, rel=1e-12)
    assert histogram["p_value"] == pytest.approx(expected.pvalue, rel=1e-12)
    assert histogram["dof"] == 9 and histogram["expected"] == pytest.approx(1.2)
    assert histogram["band_99"] == [int(v) for v in stats.binom(12, 0.1).ppf([0.005, 0.995])]


def test_coverage_binomial_test():
    inside = np.array([True] * 170 + [False] * 30)
    result = coverage(inside, 0.9)
    assert result["observed"] == pytest.approx(0.85)
    assert result["p_value"] == pytest.approx(stats.binomtest(170, 200, 0.9).pvalue, rel=1e-12)
    assert result["sd"] == pytest.approx(np.sqrt(0.09 / 200))


def _normal_model_ranks(n, posterior_sd_factor, rng):
    """Ranks of truths under a conjugate normal model: theta ~ N(0, 1), y ~ N(theta, 1).

    The exact posterior is N(y / 2, 1 / 2); ``posterior_sd_factor`` != 1 makes it wrong on purpose.
    """
    ranks = []
    for _ in range(n):
        theta = rng.standard_normal()
        y = theta + rng.standard_normal()
        draws = y / 2 + posterior_sd_factor * np.sqrt(0.5) * rng.standard_normal(RANK_DRAWS)
        ranks.append(int(np.sum(draws < theta)))
    return np.array(ranks)


def test_ranks_are_uniform_for_the_exact_posterior_and_not_for_a_wrong_one():
    """The test can fail: a posterior 40 % too narrow or too wide is caught at N = 400."""
    rng = np.random.default_rng(SEED)
    assert rank_histogram(_normal_model_ranks(400, 1.0, rng))["p_value"] > 0.01
    assert rank_histogram(_normal_model_ranks(400, 0.6, rng))["p_value"] < 1e-6   # too narrow: a U
    assert rank_histogram(_normal_model_ranks(400, 1.4, rng))["p_value"] < 1e-6   # too wide: a hump


def test_prior_draws_follow_the_truncated_prior(prepared):
    """Against an independent sampler: scipy.stats marginals, order k1 >= k2 >= k3 imposed by
    rejection."""
    problem = prepared.problem
    rng = np.random.default_rng(SEED)
    draws = np.array([draw_from_prior(problem, rng) for _ in range(3000)])
    assert draws.shape == (3000, 3)
    assert np.all(draws[:, 0] >= draws[:, 1]) and np.all(draws[:, 1] >= draws[:, 2])
    reference_rng = np.random.default_rng(SEED + 1)
    size = 200000
    k1 = stats.lognorm(s=0.5, scale=0.1578).rvs(size, random_state=reference_rng)
    k2 = stats.lognorm(s=0.5, scale=0.0628).rvs(size, random_state=reference_rng)
    k3 = stats.loguniform(1e-4, 10.0).rvs(size, random_state=reference_rng)
    reference = np.stack([k1, k2, k3], axis=1)
    keep = ((k1 >= k2) & (k2 >= k3) & (k1 <= 10) & (k2 <= 10) & (k1 >= 1e-3) & (k2 >= 1e-3))
    # Each marginal by a two-sample KS test at 0.001 (three tests: family-wise false alarms 0.3 %).
    for j in range(3):
        assert stats.ks_2samp(draws[:, j], reference[keep, j]).pvalue > KS_ALPHA, j
    # The same test does reject the prior without the order constraint (it can fail).
    assert stats.ks_2samp(draws[:, 1], reference[:3000, 1]).pvalue < KS_ALPHA


def test_simulated_features_have_the_stated_spreads(prepared):
    problem = prepared.problem
    theta = np.array([0.1578, 0.0628, 0.0172])
    predicted = problem.predicted_features(problem.full_parameters(theta[None, :]))
    rng = np.random.default_rng(SEED)
    samples = np.array([[simulated.problem.features[0].t_c, simulated.problem.features[0].t_half]
                        for simulated in (simulate_problem(prepared, theta, rng)
                                          for _ in range(4000))])
    centre = np.array([predicted["t_c"][0], predicted["t_half"][0]])
    # Mean within 4 standard errors (0.5 / sqrt(4000)), sd within 5 % (its sampling sd is about 1.1
    # %).
    np.testing.assert_allclose(samples.mean(axis=0), centre, atol=4 * 0.5 / np.sqrt(4000))
    np.testing.assert_allclose(samples.std(axis=0, ddof=1), [0.5, 0.5], rtol=0.05)
    assert simulate_problem(prepared, theta, rng).problem.features[0].t_c_sd == 0.5


def _white_trace_replicate(noise_sd: float):
    """The shipped white-noise trace spec's problem, its spec values with ``noise_sd`` changed, and
    one replicate simulated there."""
    spec = load_spec("fits/frog_tibialis_10C_trace.toml")
    ready = build_problem(spec)
    names = ready.problem.varied_names
    theta = np.array([spec.parameters[name].value for name in names])
    theta[names.index("noise_sd")] = noise_sd
    return ready, theta, simulate_problem(ready, theta, np.random.default_rng(SEED))


def test_simulated_trace_noise_is_the_drawn_noise_sd():
    ready, theta, simulated = _white_trace_replicate(noise_sd=0.05)
    problem = ready.problem
    trace = simulated.problem.traces[0]
    model = problem.predicted_trace(problem.full_parameters(theta[None, :]), trace)[0]
    residual = trace.signal - model
    assert residual.size == problem.traces[0].signal.size
    # sd within 4 sampling sds (0.05 / sqrt(2 n)) of the drawn 0.05; mean within 4 standard errors.
    assert abs(residual.std(ddof=1) - 0.05) < 4 * 0.05 / np.sqrt(2 * residual.size)
    assert abs(residual.mean()) < 4 * 0.05 / np.sqrt(residual.size)
    np.testing.assert_array_equal(trace.time_ms, problem.traces[0].time_ms)


def test_simulated_record_has_simulated_pre_stimulus_noise():
    """The study's replicate also replaces the record's pre-stimulus segment, so the checks that
    compare a fit with the pre-stimulus noise see the drawn noise level; the fitted samples' noise
    is drawn as before (the pre-stimulus noise comes from a child stream)."""
    from twitchfit.fit.noise import autocorrelation, pre_stimulus_segment
    from twitchfit.fit.plausibility import trace_residual_checks

    ready, theta, simulated = _white_trace_replicate(noise_sd=0.05)
    problem = ready.problem
    replicate = simulated.prepared_traces[0]
    segment = pre_stimulus_segment(replicate) - replicate.baseline
    assert segment.size == pre_stimulus_segment(ready.prepared_traces[0]).size == 20
    assert replicate.baseline == ready.prepared_traces[0].baseline
    # Its sd is the baseline_sd the checks use (no down-sampling here), near the drawn 0.05
    # (within 4 sampling sds, 0.05 / sqrt(2 * 19)), not the record's 0.0096.
    assert replicate.baseline_sd == pytest.approx(segment.std(ddof=1), rel=1e-12)
    assert abs(replicate.baseline_sd - 0.05) < 4 * 0.05 / np.sqrt(2 * 19)
    # The fitted samples' noise is that of a generator without the child stream.
    rng = np.random.default_rng(SEED)
    expected = 0.05 * rng.standard_normal(problem.traces[0].time_ms.size)
    model = problem.predicted_trace(problem.full_parameters(theta[None, :]), problem.traces[0])[0]
    np.testing.assert_allclose(simulated.problem.traces[0].signal - model, expected, atol=1e-15)

    # At the truth, the residual check passes (rms / pre-stimulus noise near 1; it failed at
    # 5.5 against the record's own noise before the segment was simulated).
    class AtTruth:
        values = theta

    check = trace_residual_checks(simulated, AtTruth())[0]
    assert check.passed and 0.6 < check.value < 1.5

    # AR(1) traces get AR(1) pre-stimulus noise with the drawn coefficient.
    spec = load_spec("fits/frog_tibialis_10C_trace_ar1.toml")
    ready = build_problem(spec)
    problem = ready.problem
    theta = np.array([ready.parameters[name].value if ready.parameters else
                      spec.parameters[name].value for name in problem.varied_names])
    theta[problem.varied_names.index("noise_ar1")] = 0.5
    lags = [autocorrelation(pre_stimulus_segment(
        simulate_problem(ready, theta, np.random.default_rng(seed)).prepared_traces[0]), 1)[0]
        for seed in range(40)]
    # Mean lag-1 of 40 segments of 100 samples: 0.5 less its small-sample bias (about
    # (1 + 4 phi) / n = 0.03), within 4 standard errors (sd about 0.09 / sqrt(40)).
    assert abs(np.mean(lags) - (0.5 - 0.03)) < 4 * 0.09 / np.sqrt(40)


def test_cli_sbc_smoke(spec_path, tmp_path, capsys):
    """A small study end to end: every replicate fitted, ranks in range, files written, same seed
    same numbers with one or two processes."""
    out = tmp_path / "sbc"
    assert main(["validate", "sbc", str(spec_path), "--n", "4", "--out", str(out), "--no-progress",
                 "--seed", "3"]) == 0
    text = capsys.readouterr().out
    assert "SBC of" in text and "k3" in text
    summary = json.loads((out / "sbc.json").read_text(encoding="utf-8"))
    assert sorted(p.name for p in out.iterdir()) == ["report.html", "sbc.json", "sbc_ranks.png"]
    assert summary["n"] == 4 and summary["n_failed"] == 0 and summary["n_ranked"] == 4
    assert "smoke test" in summary["warnings"][0] and "warning: only 4 ranked" in text
    for entry in summary["parameters"].values():
        assert len(entry["ranks"]) == 4 and all(0 <= r <= RANK_DRAWS for r in entry["ranks"])
        assert sum(entry["histogram"]["counts"]) == 4
        assert entry["coverage"]["90"]["n"] == 4
    html = (out / "report.html").read_text(encoding="utf-8")
    assert "Simulation-based calibration" in html and "data:image/png;base64," in html
    assert main(["validate", "sbc", str(spec_path), "--n", "4", "--out", str(tmp_path / "again"),
                 "--no-progress", "--seed", "3", "--jobs", "2"]) == 0
    again = json.loads((tmp_path / "again" / "sbc.json").read_text(encoding="utf-8"))
    assert again["replicates"] == [{**r, "seconds": a["seconds"]} for r, a in
                                   zip(summary["replicates"], again["replicates"])]


def test_cli_recovery_with_a_given_truth(spec_path, tmp_path, capsys):
    out = tmp_path / "recovery"
    assert main(["validate", "recovery", str(spec_path), "--n", "3", "--truth", "k3=0.02", "--out",
                 str(out), "--no-progress", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["truth"] == {"k1": 0.1578, "k2": 0.0628, "k3": 0.02}
    entry = summary["parameters"]["k3"]
    assert entry["n"] == 3 and entry["bias"] == pytest.approx(entry["mean_median"] - 0.02)
    written = json.loads((out / "recovery.json").read_text(encoding="utf-8"))
    medians = [r["posterior"]["k3"]["median"] for r in written["replicates"]]
    assert entry["mean_median"] == pytest.approx(np.mean(medians), rel=1e-12)
    assert (out / "recovery.png").is_file() and (out / "report.html").is_file()


@pytest.mark.parametrize(("argv", "needle"), [
    (["validate", "recovery", "{spec}", "--truth", "k9=1"], "--truth k9"),
    (["validate", "recovery", "{spec}", "--truth", "k3=abc"], "--truth"),
    (["validate", "recovery", "{spec}", "--truth", "k3=20"], "--truth"),   # above its max 10
    (["validate", "recovery", "{spec}", "--truth", "k1=0.001"], "--truth"),  # breaks k1 >= k2
    (["validate", "sbc", "{spec}", "--n", "0", "--out", "{out}"], "--n"),
    (["validate", "sbc", "{spec}", "--seed", "-1", "--out", "{out}"], "--seed"),
    (["validate", "sbc", "{spec}", "--n", "3"], "--out"),
    (["validate", "sbc", "{missing}", "--n", "3", "--out", "{out}"], "missing.toml"),
])
def test_cli_bad_arguments_one_line_exit_2(spec_path, tmp_path, capsys, argv, needle):
    argv = [a.format(spec=spec_path, missing=tmp_path / "missing.toml", out=tmp_path / "x")
            for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and needle in err and "Traceback" not in err
    assert not (tmp_path / "x").exists()


def test_the_sampler_without_data_draws_the_prior_that_draw_from_prior_draws(prepared):
    """SBC's premise: the posterior with no data is the prior the truths are drawn from (the same
    truncation to bounds and order, the log-Jacobian of the fitting coordinates). emcee on the
    problem without targets, thinned to one draw per autocorrelation time, against draw_from_prior,
    by KS at KS_ALPHA per marginal."""
    import dataclasses

    from twitchfit.fit.sampling import sample_posterior
    from twitchfit.inputs.spec import McmcSettings

    problem = dataclasses.replace(prepared.problem, features=())
    settings = McmcSettings(nwalkers=32, max_steps=30000, seed=7, check_every=1000, progress=False)
    centre = problem.to_coordinates(np.array([0.1578, 0.0628, 0.0172]))
    posterior = sample_posterior(problem, centre, settings, progress=False)
    assert posterior.converged
    step = int(np.ceil(np.max(posterior.tau)))
    chain = posterior.full_chain[posterior.burn::step].reshape(-1, 3)
    rng = np.random.default_rng(SEED)
    draws = np.array([draw_from_prior(problem, rng) for _ in range(4000)])
    for j in range(3):
        assert stats.ks_2samp(chain[:, j], draws[:, j]).pvalue > KS_ALPHA, j
