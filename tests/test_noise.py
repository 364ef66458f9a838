"""Noise models of trace targets: the exact AR(1) likelihood, the automatic choice, residual checks.

References: scipy's multivariate normal density with the exact AR(1) covariance
``sigma^2 / (1 - phi^2) phi^|i - j|``; data generated here with fixed seeds.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import multivariate_normal

from laplace_coverage import laplace_hits
from spec_writers import trace_spec
from twitchfit.errors import SpecError
from twitchfit.fit.least_squares import fit_least_squares, residual_diagnostics
from twitchfit.fit.noise import (
    ar1_log_likelihood,
    ar1_pointwise_log_likelihood,
    autocorrelation,
    choose_noise_model,
    ljung_box,
    simulate_ar1,
    whiten,
)
from twitchfit.fit.pipeline import build_problem, run_fit
from twitchfit.fit.problem import Problem, TraceData
from twitchfit.inputs.priors import LogUniformPrior, UniformPrior
from twitchfit.inputs.spec import ParameterSpec, load_spec
from twitchfit.inputs.traces import write_trace_csv
from twitchfit.model.closed_form import shape_matrix
from twitchfit.model.features import twitch_features
from twitchfit.model.parameters import PAPER_PARAMETERS as P
from twitchfit.model.synthetic import synthetic_twitch

PHIS = (-0.8, -0.3, 0.0, 0.5, 0.95)
TRACE_SPEC = Path(__file__).resolve().parents[1] / "fits" / "frog_tibialis_10C_trace.toml"


def _ar1_covariance(n, sigma, phi):
    lags = np.abs(np.subtract.outer(np.arange(n), np.arange(n)))
    return sigma ** 2 / (1.0 - phi ** 2) * phi ** lags


@pytest.mark.parametrize("phi", PHIS)
def test_ar1_log_likelihood_is_the_exact_gaussian_density(phi):
    rng = np.random.default_rng(11)
    n, sigma = 50, 0.3
    e = rng.normal(0.0, 0.5, n)
    reference = multivariate_normal(np.zeros(n), _ar1_covariance(n, sigma, phi)).logpdf(e)
    value = ar1_log_likelihood(e, sigma, phi)[0]
    assert value == pytest.approx(reference, rel=1e-10)
    pointwise = ar1_pointwise_log_likelihood(e, sigma, phi)
    assert pointwise.shape == (1, n)
    assert pointwise.sum() == pytest.approx(value, rel=1e-12)
    # The first term is the stationary density of e_1.
    marginal = sigma / math.sqrt(1.0 - phi ** 2)
    assert pointwise[0, 0] == pytest.approx(
        -0.5 * math.log(2.0 * math.pi * marginal ** 2) - 0.5 * (e[0] / marginal) ** 2, rel=1e-12)


def test_phi_zero_is_white_noise():
    rng = np.random.default_rng(3)
    e = rng.normal(0.0, 1.0, 40)
    white = np.sum(-0.5 * (e / 0.7) ** 2 - math.log(0.7) - 0.5 * math.log(2.0 * math.pi))
    assert ar1_log_likelihood(e, 0.7, 0.0)[0] == pytest.approx(white, rel=1e-13)
    assert np.array_equal(whiten(e, 0.0)[0], e)


def test_the_ensemble_is_evaluated_as_a_loop_would():
    rng = np.random.default_rng(5)
    m, n = 7, 60
    e = rng.normal(0.0, 1.0, (m, n))
    sigma = rng.uniform(0.5, 2.0, m)
    phi = rng.uniform(-0.95, 0.95, m)
    together = ar1_log_likelihood(e, sigma, phi)
    pointwise = ar1_pointwise_log_likelihood(e, sigma, phi)
    for i in range(m):
        assert together[i] == pytest.approx(ar1_log_likelihood(e[i], sigma[i], phi[i])[0],
                                            rel=1e-13)
        assert np.allclose(pointwise[i], ar1_pointwise_log_likelihood(e[i], sigma[i], phi[i])[0],
                           rtol=1e-13)


def test_simulation_inverts_whitening():
    rng = np.random.default_rng(8)
    eps = rng.standard_normal((3, 30))
    sigma, phi = np.array([0.1, 1.0, 2.0]), np.array([0.9, -0.5, 0.0])
    noise = simulate_ar1(eps, sigma, phi)
    assert np.allclose(whiten(noise, phi) / sigma[:, None], eps, atol=1e-12)


def _ar1_series(n, phi, seed):
    rng = np.random.default_rng(seed)
    return simulate_ar1(rng.standard_normal(n), 1.0, phi)[0]


def test_auto_picks_white_on_white_noise_and_ar1_on_ar1_noise():
    white = [choose_noise_model(_ar1_series(200, 0.0, seed))["model"] for seed in range(10)]
    # |r1| < 2.5 / sqrt(n) fails for white noise about once in 80: all ten seeds here pass.
    assert white == ["white"] * 10
    correlated = choose_noise_model(_ar1_series(200, 0.7, 0))
    assert correlated["model"] == "ar1"
    assert correlated["pre_stimulus_lag1"] == pytest.approx(0.7, abs=0.15)
    assert correlated["n"] == 200 and correlated["threshold"] == pytest.approx(2.5 / math.sqrt(200))
    assert "AR(1)" in correlated["reason"]


def test_auto_without_a_pre_stimulus_segment_assumes_white_and_says_so():
    choice = choose_noise_model(_ar1_series(5, 0.9, 1))
    assert choice["model"] == "white" and "cannot be tested" in choice["reason"]
    assert choose_noise_model(None)["model"] == "white"
    # An explicit model is kept, with the statistics recorded.
    assert choose_noise_model(_ar1_series(200, 0.0, 1), "ar1")["model"] == "ar1"


def test_ljung_box_accepts_white_and_rejects_correlated_series():
    white = ljung_box(_ar1_series(400, 0.0, 2), 10)
    assert white["p_value"] > 0.01 and white["dof"] == 10
    correlated = ljung_box(_ar1_series(400, 0.5, 2), 10)
    assert correlated["p_value"] < 1e-6
    assert correlated["autocorrelation"][0] == pytest.approx(0.5, abs=0.12)
    assert autocorrelation(np.ones(10), 2).tolist() != [0.0, 0.0]  # NaN for a constant series


# -- the problem ---------------------------------------------------------------------------------
def _problem(phi_parameter, noise="ar1", seed=4, n=300, phi=0.6):
    rng = np.random.default_rng(seed)
    time = np.arange(0.0, float(n), 1.0)
    clean = shape_matrix(time, np.array([P.k1]), np.array([P.k2]), np.array([P.k3]),
                         np.array([0.0]))[0] * 60.0
    signal = clean + simulate_ar1(rng.standard_normal(n), 0.01, phi)[0]
    parameters = (
        ParameterSpec("k1", 0.15, 1e-3, 1.0, True, LogUniformPrior(1e-3, 1.0)),
        ParameterSpec("k2", 0.06, 1e-3, 1.0, True, LogUniformPrior(1e-3, 1.0)),
        ParameterSpec("k3", 0.02, 1e-3, 1.0, True, LogUniformPrior(1e-3, 1.0)),
        ParameterSpec("amplitude", 60.0, 1.0, 100.0, True, LogUniformPrior(1.0, 100.0)),
        ParameterSpec("noise_sd", 0.02, 1e-5, 1.0, True, LogUniformPrior(1e-5, 1.0)),
        *((phi_parameter,) if phi_parameter is not None else ()))
    return Problem(parameters, traces=(TraceData(time, signal, None, noise=noise),),
                   order=("k1", "k2", "k3")), signal - clean


def _varied_ar1():
    return ParameterSpec("noise_ar1", 0.0, -0.99, 0.99, True, UniformPrior(-0.99, 0.99),
                         log_scale=False)


def test_the_problem_uses_the_exact_ar1_likelihood():
    problem, noise = _problem(_varied_ar1())
    theta = np.array([[P.k1, P.k2, P.k3, 60.0, 0.011, 0.55],
                      [P.k1, P.k2, P.k3, 60.0, 0.009, -0.2]])
    total = problem.log_likelihood(theta)
    for row, value in zip(theta, total):
        assert value == pytest.approx(ar1_log_likelihood(noise, row[4], row[5])[0], rel=1e-10)
    pointwise = problem.pointwise_log_likelihood(theta)["trace"]
    assert np.allclose(pointwise.sum(axis=1), total, rtol=1e-12)
    # Least squares' residuals: their sum of squares is -2 log L up to terms in the noise alone.
    residuals = problem.residuals(theta[0])
    n = noise.size
    constant = n * math.log(0.011) - 0.5 * math.log(1 - 0.55 ** 2) + 0.5 * n * math.log(2 * math.pi)
    assert -0.5 * np.sum(residuals ** 2) - constant == pytest.approx(total[0], rel=1e-10)


def test_a_fixed_coefficient_of_zero_is_the_white_problem():
    fixed = ParameterSpec("noise_ar1", 0.0, -math.inf, math.inf, False, log_scale=False)
    ar1, _ = _problem(fixed)
    white, _ = _problem(None, noise="white")
    theta = np.array([[P.k1, P.k2, P.k3, 60.0, 0.011], [0.2, 0.05, 0.02, 50.0, 0.02]])
    assert np.allclose(ar1.log_likelihood(theta), white.log_likelihood(theta), rtol=1e-13)
    assert np.allclose(ar1.pointwise_log_likelihood(theta)["trace"],
                       white.pointwise_log_likelihood(theta)["trace"], rtol=1e-13)


def test_an_ar1_trace_needs_a_coefficient():
    with pytest.raises(SpecError, match="noise_ar1"):
        _problem(None, noise="ar1")


def test_least_squares_recovers_the_coefficient_and_the_innovation_sd():
    problem, _ = _problem(_varied_ar1(), n=400, phi=0.8)
    fit = fit_least_squares(problem, n_starts=2, seed=1)
    values = dict(zip(fit.names, fit.values))
    # sd of the coefficient about sqrt((1 - phi^2) / n) = 0.03, of the innovation sd 0.01/sqrt(800).
    assert values["noise_ar1"] == pytest.approx(0.8, abs=0.1)
    assert values["noise_sd"] == pytest.approx(0.01, abs=0.0015)
    [check] = fit.residual_diagnostics
    assert check["noise_model"] == "ar1" and check["ljung_box"]["dof"] == check["ljung_box"][
        "max_lag"] - 1
    assert check["passed"]
    assert check["raw_autocorrelation"][0] > 0.6  # the raw residuals are correlated ...
    assert abs(check["ljung_box"]["autocorrelation"][0]) < 0.15  # ... the innovations are not


def test_the_white_model_on_correlated_noise_fails_the_residual_check():
    problem, _ = _problem(None, noise="white", n=400, phi=0.8)
    fit = fit_least_squares(problem, n_starts=2, seed=1)
    [check] = residual_diagnostics(problem, fit.values)
    assert not check["passed"] and check["ljung_box"]["p_value"] < 1e-10


def test_simulated_data_follow_the_noise_model():
    fixed = ParameterSpec("noise_ar1", 0.9, -math.inf, math.inf, False, log_scale=False)
    problem, _ = _problem(fixed, n=2000)
    theta = np.tile([P.k1, P.k2, P.k3, 60.0, 0.01], (20, 1))
    simulated = problem.simulate(theta, np.random.default_rng(1))["trace"]
    mean, _ = problem.predictions(theta)["trace"]
    noise = simulated - mean
    r1 = np.mean([autocorrelation(row, 1)[0] for row in noise])
    assert r1 == pytest.approx(0.9, abs=0.02)
    assert noise.std() == pytest.approx(0.01 / math.sqrt(1 - 0.81), rel=0.1)


# -- specs and the pipeline ----------------------------------------------------------------------
def _ar1_trace_csv(folder, phi, seed=3, noise_sd=0.005, pre_stimulus_ms=100.0):
    scale = 1.0 / twitch_features(**P.as_dict()).f_peak
    return write_trace_csv(synthetic_twitch(scale=scale, noise_sd=noise_sd, seed=seed,
                                            noise_ar1=phi, pre_stimulus_ms=pre_stimulus_ms,
                                            duration_ms=300.0), folder / f"ar1_{seed}.csv")


def test_the_spec_reads_and_checks_the_noise_model(tmp_path):
    csv = _ar1_trace_csv(tmp_path, 0.7)
    spec = load_spec(trace_spec(tmp_path, "ar1", csv.name, {"noise": "ar1"}))
    assert spec.targets[0].noise == "ar1"
    assert load_spec(trace_spec(tmp_path, "auto", csv.name)).targets[0].noise == "auto"
    with pytest.raises(SpecError, match="noise"):
        load_spec(trace_spec(tmp_path, "bad", csv.name, {"noise": "pink"}))
    path = trace_spec(tmp_path, "bounds", csv.name, {"noise": "ar1"})
    path.write_text(path.read_text() + "\n[parameters.noise_ar1]\nvalue = 0.5\nmin = -1.0\n"
                    "max = 0.99\n")
    with pytest.raises(SpecError, match=r"\(-1, 1\)"):
        load_spec(path)
    path = trace_spec(tmp_path, "white", csv.name, {"noise": "white"})
    path.write_text(path.read_text() + "\n[parameters.noise_ar1]\nvalue = 0.5\nmin = -0.9\n"
                    "max = 0.9\n")
    with pytest.raises(SpecError, match="noise_ar1"):
        load_spec(path)


def test_auto_chooses_ar1_from_the_pre_stimulus_segment_and_adds_the_coefficient(tmp_path):
    csv = _ar1_trace_csv(tmp_path, 0.8)
    prepared = build_problem(load_spec(trace_spec(tmp_path, "auto", csv.name)))
    choice = prepared.targets[0]["noise"]
    assert choice["model"] == "ar1" and choice["n"] == 100
    assert prepared.problem.traces[0].noise == "ar1"
    added = prepared.parameters["noise_ar1"]
    assert added.prior_defaulted and (added.min, added.max) == (-0.99, 0.99)
    assert added.value == pytest.approx(choice["pre_stimulus_lag1"])
    assert "noise_ar1" in prepared.problem.varied_names


def test_a_fixed_coefficient_from_the_spec_is_used(tmp_path):
    csv = _ar1_trace_csv(tmp_path, 0.8)
    path = trace_spec(tmp_path, "fixed", csv.name, {"noise": "ar1"})
    path.write_text(path.read_text() + "\n[parameters.noise_ar1]\nvalue = 0.8\nvary = false\n")
    prepared = build_problem(load_spec(path))
    assert prepared.parameters is None and "noise_ar1" not in prepared.problem.varied_names
    fit = fit_least_squares(prepared.problem, n_starts=2, seed=1)
    # The innovations of AR(0.8) noise with innovation sd 0.005, 301 samples.
    assert dict(zip(fit.names, fit.values))["noise_sd"] == pytest.approx(0.005, abs=0.0007)
    assert fit.residual_diagnostics[0]["ljung_box"]["dof"] == fit.residual_diagnostics[0][
        "ljung_box"]["max_lag"]  # no coefficient fitted


def test_auto_on_white_noise_leaves_a_declared_coefficient_out(tmp_path):
    csv = write_trace_csv(synthetic_twitch(pre_stimulus_ms=100.0), tmp_path / "white.csv")
    path = trace_spec(tmp_path, "auto_white", csv.name)
    path.write_text(path.read_text() + "\n[parameters.noise_ar1]\nvalue = 0.5\nmin = -0.9\n"
                    "max = 0.9\n")
    prepared = build_problem(load_spec(path))
    assert prepared.targets[0]["noise"]["model"] == "white"
    assert "noise_ar1" not in prepared.parameters
    assert "not used" in prepared.targets[0]["noise"]["reason"]


def test_the_shipped_white_trace_keeps_white_noise():
    prepared = build_problem(load_spec(TRACE_SPEC))
    choice = prepared.targets[0]["noise"]
    assert choice["model"] == "white" and choice["requested"] == "auto"
    assert prepared.parameters is None
    assert "noise_ar1" not in prepared.problem.varied_names


def test_a_fit_with_ar1_noise_reports_its_choice_and_writes_a_consistent_posterior(tmp_path):
    csv = _ar1_trace_csv(tmp_path, 0.8)
    spec = trace_spec(tmp_path, "ar1fit", csv.name, {"noise": "ar1"}, max_steps=600,
                      check_every=300)
    result = run_fit(spec, progress=False)
    summary = result.summary()
    assert summary["targets"][0]["noise"]["model"] == "ar1"
    assert summary["parameters"]["noise_ar1"]["prior"] is not None
    assert summary["least_squares"]["residual_diagnostics"][0]["passed"]
    assert summary["posterior"]["parameters"]["noise_ar1"]["median"] == pytest.approx(0.8,
                                                                                     abs=0.1)
    idata = result.idata
    log_likelihood = idata.log_likelihood["force"].values
    draws = idata.log_likelihood.draw.values
    theta = np.stack([idata.posterior[name].sel(draw=draws).values
                      for name in result.prepared.problem.varied_names], axis=-1)
    expected = result.prepared.problem.log_likelihood(theta.reshape(-1, theta.shape[-1]))
    assert np.allclose(log_likelihood.sum(axis=-1).ravel(), expected, rtol=1e-9)
    predictive = idata.posterior_predictive["force"].values
    observed = idata.observed_data["force"].values
    r1 = np.mean([autocorrelation(row, 1)[0]
                  for row in (predictive - predictive.mean(axis=(0, 1))).reshape(
                      -1, observed.size)[:50]])
    assert r1 > 0.5  # the predictive noise is AR(1), not white
    path = result.write(tmp_path / "out")
    written = json.loads((path / "summary.json").read_text())
    assert written["targets"][0]["noise"]["model"] == "ar1"


@pytest.mark.slow
def test_white_intervals_undercover_on_ar1_noise_while_ar1_intervals_hold(tmp_path):
    """Coverage of 90 % intervals over 30 replicates of AR(0.9) noise (innovation sd 0.005, 1 kHz,
    300 ms fitted after a 100 ms pre-stimulus segment).

    Intervals are the Laplace approximation of each posterior: least-squares estimate +- 1.645
    standard errors in log k1, log k2, log k3, log amplitude (the shipped trace spec with n_starts
    2), once with ``noise = "white"`` and once with ``noise = "ar1"``. Measured (seeds 100-129,
    k1, k2, k3, amplitude): white 9, 7, 12, 9 hits of 30 (23-40 %), AR(1) 25, 26, 28, 27 (83-93 %).
    Asserted: white at most 20 of 30 for every parameter, AR(1) at least 23 (binomial(30, 0.9)
    gives fewer than 23 with probability 0.8 %). About 5 s.
    """
    amplitude = 1.0 / twitch_features(P.k1, 1.0, P.k2, 1.0, P.k3, 1.0).f_peak
    truth = np.log([P.k1, P.k2, P.k3, amplitude])
    hits = {"white": np.zeros(4, dtype=int), "ar1": np.zeros(4, dtype=int)}
    for seed in range(100, 130):
        csv = _ar1_trace_csv(tmp_path, 0.9, seed=seed)
        for model in hits:
            hits[model] += laplace_hits(tmp_path, csv, model, 300.0, truth)
    assert np.all(hits["white"] <= 20), hits
    assert np.all(hits["ar1"] >= 23), hits


def test_calibration_simulates_the_traces_noise_model(tmp_path):
    from twitchfit.fit.calibration import simulate_problem

    csv = _ar1_trace_csv(tmp_path, 0.8)
    prepared = build_problem(load_spec(trace_spec(tmp_path, "sim", csv.name, {"noise": "ar1"})))
    problem = prepared.problem
    values = {"k1": P.k1, "k2": P.k2, "k3": P.k3, "amplitude": 0.0166, "noise_sd": 0.005,
              "noise_ar1": 0.8}
    theta = np.array([values[name] for name in problem.varied_names])
    mean = problem.predicted_trace(problem.full_parameters(theta[None, :]), problem.traces[0])[0]
    r1 = [autocorrelation(simulate_problem(prepared, theta, np.random.default_rng(seed))
                          .problem.traces[0].signal - mean, 1)[0] for seed in range(10)]
    # The mean of ten lag-1 autocorrelations of 301 samples: within 0.03 of 0.8 (less its bias).
    assert np.mean(r1) == pytest.approx(0.8, abs=0.04)
    assert simulate_problem(prepared, theta, np.random.default_rng(0)).problem.traces[0].noise == \
        "ar1"
