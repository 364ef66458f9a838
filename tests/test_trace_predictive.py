"""The posterior predictive check of trace targets (twitchfit.fit.trace_predictive).

References: the tail probability by hand; with every posterior draw at one parameter set the
replicated chi-square discrepancy is exactly chi-square with n dof (scipy.stats.chi2), so the
simulated tail probability must match scipy's within its binomial error. Misspecified data are
generated here with fixed seeds: the shipped AR(0.9) trace fitted with white noise, and a twitch
made as the sum of a fast and a slow cascade (the paper's rates, and the same divided by 5) fitted
with one.
"""
from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.stats import chi2

from spec_writers import trace_spec
from twitchfit.fit.pipeline import build_problem, run_fit
from twitchfit.fit.predictive import TAIL_PROBABILITY_LIMIT
from twitchfit.fit.trace_predictive import (
    CHECK_NAME,
    TRACE_PREDICTIVE_DRAWS,
    tail_probability,
    trace_predictive_checks,
)
from twitchfit.inputs.spec import load_spec
from twitchfit.inputs.traces import write_trace_csv
from twitchfit.model.parameters import PAPER_PARAMETERS
from twitchfit.model.synthetic import synthetic_twitch

ROOT = Path(__file__).resolve().parents[1]
WHITE_CSV = ROOT / "data" / "synthetic_frog_tibialis_10C.csv"
AR1_CSV = ROOT / "data" / "synthetic_frog_tibialis_10C_ar1.csv"
#: The paper's parameters of the shipped traces (data/make_synthetic_trace.py).
TRUTH = {"k1": 0.1578, "k2": 0.0628, "k3": 0.0172, "amplitude": 0.01662, "baseline": 0.0,
         "noise_ar1": 0.9}
WINDOW = {"window": [0.0, 400.0]}


def _posterior(problem, centre: dict, n_draws=200, nwalkers=16, jitter=0.002, seed=0):
    """A stand-in posterior: draws within a relative ``jitter`` of ``centre`` (natural values)."""
    theta = np.array([centre[name] for name in problem.varied_names])
    rng = np.random.default_rng(seed)
    samples = theta * (1.0 + jitter * rng.standard_normal((n_draws, nwalkers, theta.size)))
    return SimpleNamespace(flat_samples=lambda: samples.reshape(-1, theta.size))


def _problem(tmp_path, name, path, target=None):
    spec = trace_spec(tmp_path, name, path, {**WINDOW, **(target or {})})
    if "noise_sd" in (target or {}):  # a stated noise level: no noise_sd parameter
        text = spec.read_text(encoding="utf-8")
        spec.write_text(text.replace("[parameters.noise_sd]\nvalue = 0.02\nmin = 0.0001\n"
                                     "max = 1.0\n", ""), encoding="utf-8")
    return build_problem(load_spec(spec))


def _by_subject(checks):
    return {c.subject: c for c in checks}


def test_tail_probability_by_hand():
    # 1 of 4 replicates >= the observed, 3 of 4 <= it: 2 min(1/4, 3/4) = 0.5.
    assert tail_probability([2.0] * 4, [1.0, 1.5, 2.0 - 1e-9, 3.0]) == 0.5
    assert tail_probability([2.0, 2.0], [1.0, 2.0]) == 1.0  # a tie counts on both sides: capped
    assert tail_probability([5.0] * 3, [1.0, 2.0, 3.0]) == 0.0
    # Non-finite pairs are left out; none left gives NaN.
    assert tail_probability([1.0, np.nan], [0.0, 5.0]) == 0.0
    assert math.isnan(tail_probability([np.nan], [1.0]))


def test_chi_square_tail_matches_the_exact_distribution(tmp_path):
    """All draws at one parameter set with a stated noise_sd: T(y, theta) is one number and the
    replicates' T is chi-square with n dof, so the check's tail probability is scipy's up to the
    Monte Carlo error of 1000 replicates (4 binomial sds)."""
    prepared = _problem(tmp_path, "stated", WHITE_CSV, {"noise_sd": 0.0099})
    problem = prepared.problem
    posterior = _posterior(problem, TRUTH, jitter=0.0)
    checks = _by_subject(trace_predictive_checks(problem, posterior, 1234))
    check = checks["targets[0].chi_square"]
    n = problem.traces[0].signal.size
    observed = check.details["observed_mean"]
    one_sided = min(chi2.sf(observed, n), chi2.cdf(observed, n))
    exact = min(1.0, 2.0 * one_sided)
    sd = 2.0 * math.sqrt(one_sided * (1.0 - one_sided) / TRACE_PREDICTIVE_DRAWS)
    assert 0.01 < exact < 0.5  # the test is informative: a tail that is neither 0 nor 1
    assert check.value == pytest.approx(exact, abs=4 * sd)
    assert check.details["replicated_mean"] == pytest.approx(n, abs=4 * math.sqrt(2 * n / 1000))
    assert check.details["n_draws"] == TRACE_PREDICTIVE_DRAWS and check.details["n_samples"] == n


@pytest.mark.parametrize("path, noise_sd", [(WHITE_CSV, 0.01), (AR1_CSV, 0.004359)])
def test_right_model_passes(tmp_path, path, noise_sd):
    """The shipped traces at their true parameters and noise model (auto picks white, AR(1))."""
    problem = _problem(tmp_path, "right", path, {"noise": "auto"}).problem
    checks = trace_predictive_checks(problem, _posterior(problem, {**TRUTH, "noise_sd": noise_sd}),
                                     1234)
    assert [c.subject for c in checks] == ["targets[0].chi_square",
                                           "targets[0].lag1_autocorrelation"]
    assert all(c.name == CHECK_NAME and c.passed for c in checks), [c.sentence for c in checks]
    assert all(c.value >= TAIL_PROBABILITY_LIMIT and c.threshold == TAIL_PROBABILITY_LIMIT
               for c in checks)


def test_correlated_noise_fitted_as_white_fails(tmp_path):
    """AR(0.9) noise of marginal sd 0.01 with noise = "white": the residuals' lag-1
    autocorrelation is about 0.9, against about 0 (sd 0.035) in white replicates."""
    problem = _problem(tmp_path, "white_on_ar1", AR1_CSV, {"noise": "white"}).problem
    assert problem.traces[0].noise == "white"
    checks = _by_subject(trace_predictive_checks(
        problem, _posterior(problem, {**TRUTH, "noise_sd": 0.01}), 1234))
    lag1 = checks["targets[0].lag1_autocorrelation"]
    assert not lag1.passed and lag1.value == 0.0 and lag1.details["observed_mean"] > 0.8
    assert "does not reproduce this trace" in lag1.sentence and "noise model" in lag1.sentence


def _two_cascades(folder: Path) -> Path:
    """A twitch of another shape: 0.6 x the paper's twitch + 0.4 x one 5 times slower (each peak
    normalised to 1), white noise sd 0.01, seed 7."""
    fast = synthetic_twitch(PAPER_PARAMETERS, noise_sd=0.0)
    slower = {name: value / 5.0 for name, value in PAPER_PARAMETERS.as_dict().items()
              if name != "p0"}
    slow = synthetic_twitch(slower, noise_sd=0.0)
    frame = fast.copy()
    frame["force"] = (0.6 * fast.force / fast.force.max() + 0.4 * slow.force / slow.force.max()
                      + 0.01 * np.random.default_rng(7).standard_normal(len(frame)))
    return write_trace_csv(frame, folder / "two_cascades.csv")


def test_twitch_of_another_shape_fails(tmp_path):
    """One cascade fitted (least squares) to the sum of two: the posterior stand-in sits at the
    least-squares optimum, and runs of residuals of one sign make the lag-1 check fail."""
    from twitchfit.fit.least_squares import fit_least_squares

    problem = _problem(tmp_path, "two", _two_cascades(tmp_path)).problem
    least = fit_least_squares(problem, n_starts=2, seed=1)
    posterior = _posterior(problem, dict(zip(problem.varied_names, least.values)))
    checks = _by_subject(trace_predictive_checks(problem, posterior, 1234))
    lag1 = checks["targets[0].lag1_autocorrelation"]
    assert not lag1.passed and lag1.details["observed_mean"] > 0.3


def test_check_is_reproducible_and_seeded(tmp_path):
    problem = _problem(tmp_path, "seeded", WHITE_CSV).problem
    posterior = _posterior(problem, {**TRUTH, "noise_sd": 0.01}, jitter=0.01)
    first = trace_predictive_checks(problem, posterior, 1234, n_draws=200)
    assert first == trace_predictive_checks(problem, posterior, 1234, n_draws=200)
    assert first != trace_predictive_checks(problem, posterior, 1235, n_draws=200)
    assert trace_predictive_checks(problem, None, 1234) == []


@pytest.fixture(scope="module")
def misspecified_fits(tmp_path_factory):
    """Whole fits (2000 steps, 16 walkers) of the two misspecified traces."""
    folder = tmp_path_factory.mktemp("misspecified")
    white = run_fit(trace_spec(folder, "white_on_ar1", AR1_CSV, {**WINDOW, "noise": "white"},
                               max_steps=2000))
    shape = run_fit(trace_spec(folder, "two_cascades", _two_cascades(folder), WINDOW,
                               max_steps=2000))
    return white, shape


@pytest.mark.slow
def test_whole_fits_of_wrong_models_fail_the_check(misspecified_fits):
    for result in misspecified_fits:
        failed = {c.subject for c in result.checks if c.name == CHECK_NAME and not c.passed}
        assert "targets[0].lag1_autocorrelation" in failed, result.spec.name
        assert result.status != "ok"
        summary = result.typed_summary
        assert any(c.name == CHECK_NAME for c in summary.failed_checks)
