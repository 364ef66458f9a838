"""AR(p) noise of trace targets: the exact likelihood, estimation, the automatic escalation.

References: the dense multivariate normal density with the AR(p) Toeplitz covariance, whose
autocovariances come from the process's impulse response (20,000 terms, independent of the
Durbin-Levinson code under test); the AR(1) code of :mod:`twitchfit.fit.noise`; data generated
here with fixed seeds.
"""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.linalg import toeplitz
from scipy.signal import lfilter
from scipy.stats import multivariate_normal

from laplace_coverage import laplace_hits
from spec_writers import trace_spec
from test_hostile_input import assert_refused
from twitchfit.errors import DataError, SpecError
from twitchfit.fit.autoregressive import ARProcess, burg, reflection_from_coefficients, select_order
from twitchfit.fit.noise import (
    ar1_log_likelihood,
    ar1_pointwise_log_likelihood,
    autocorrelation,
    choose_noise_model,
    pre_stimulus_segment,
    simulate_ar1,
    whiten,
)
from twitchfit.fit.pipeline import build_problem, run_fit
from twitchfit.inputs.spec import load_spec
from twitchfit.inputs.traces import write_trace_csv
from twitchfit.model.features import twitch_features
from twitchfit.model.parameters import PAPER_PARAMETERS as P
from twitchfit.model.synthetic import instrument_noise, synthetic_twitch
from twitchfit.results.report.document import write_report
from twitchfit.results.summary import read_summary

#: Stationary AR(p) processes of orders 1..5 (one with a spectral line: poles at radius 0.97).
PROCESSES = [(0.6,), (0.9, -0.5), (1.2, -0.7, 0.2), (2 * 0.97 * math.cos(0.3), -0.97 ** 2),
             (0.5, 0.2, -0.1, 0.05, 0.1)]


def _autocovariance(coefficients, n, sigma):
    """Autocovariances 0..n-1 from the impulse response ``psi`` (MA(infinity) weights)."""
    impulse = np.zeros(20000)
    impulse[0] = 1.0
    psi = lfilter([1.0], np.concatenate([[1.0], -np.asarray(coefficients)]), impulse)
    return sigma ** 2 * np.array([psi[:psi.size - h] @ psi[h:] for h in range(n)])


@pytest.mark.parametrize("coefficients", PROCESSES)
def test_the_likelihood_is_the_dense_gaussian_density(coefficients):
    rng = np.random.default_rng(21)
    n, sigma = 40, 0.3
    e = rng.normal(0.0, 0.6, (3, n))
    gamma = _autocovariance(coefficients, n, sigma)
    reference = multivariate_normal(np.zeros(n), toeplitz(gamma)).logpdf(e)
    process = ARProcess(coefficients)
    value = process.log_likelihood(e, sigma)
    assert np.allclose(value, reference, rtol=1e-10, atol=0.0)
    pointwise = process.pointwise_log_likelihood(e, sigma)
    assert pointwise.shape == (3, n)
    assert np.allclose(pointwise.sum(axis=1), value, rtol=1e-12)
    # The first term is the stationary density of e_1; v_0 is the marginal variance ratio.
    assert process.marginal_variance_ratio * sigma ** 2 == pytest.approx(gamma[0], rel=1e-10)
    assert pointwise[:, 0] == pytest.approx(
        -0.5 * np.log(2 * math.pi * gamma[0]) - 0.5 * e[:, 0] ** 2 / gamma[0], rel=1e-12)
    # A series shorter than p still gets its exact density.
    short = e[:, :2]
    assert np.allclose(process.log_likelihood(short, sigma),
                       multivariate_normal(np.zeros(2), toeplitz(gamma[:2])).logpdf(short),
                       rtol=1e-10)


def test_ar1_is_the_existing_ar1_code():
    rng = np.random.default_rng(5)
    e = rng.normal(0.0, 1.0, (4, 50))
    sigma = np.array([0.5, 1.0, 1.5, 2.0])
    for phi in (-0.8, 0.0, 0.5, 0.95):
        process = ARProcess((phi,))
        assert np.allclose(process.log_likelihood(e, sigma), ar1_log_likelihood(e, sigma, phi),
                           rtol=1e-13)
        assert np.allclose(process.pointwise_log_likelihood(e, sigma),
                           ar1_pointwise_log_likelihood(e, sigma, phi), rtol=1e-12, atol=1e-13)
        assert np.allclose(process.whiten(e), whiten(e, phi), rtol=1e-13, atol=1e-15)
        assert np.allclose(process.simulate(e, sigma), simulate_ar1(e, sigma, phi), rtol=1e-12)


@pytest.mark.parametrize("coefficients", PROCESSES)
def test_simulation_inverts_whitening(coefficients):
    eps = np.random.default_rng(8).standard_normal((3, 60))
    sigma = np.array([0.1, 1.0, 2.0])
    process = ARProcess(coefficients)
    noise = process.simulate(eps, sigma)
    assert np.allclose(process.whiten(noise) / sigma[:, None], eps, atol=1e-11)


def test_the_simulated_noise_has_the_process_autocovariance():
    process = ARProcess((0.9, -0.5))
    noise = process.simulate(np.random.default_rng(2).standard_normal((4, 50000)), 1.0)
    gamma = _autocovariance(process.coefficients, 3, 1.0)
    # Sample autocovariances of 200,000 samples: standard error about 0.01 x gamma_0 here.
    measured = [np.mean(noise[:, :noise.shape[1] - h] * noise[:, h:]) for h in range(3)]
    assert np.allclose(measured, gamma, atol=0.03 * gamma[0])


def test_non_stationary_coefficients_are_refused():
    with pytest.raises(ValueError, match="not stationary"):
        ARProcess((1.0,))
    with pytest.raises(ValueError, match="not stationary"):
        ARProcess((0.5, 0.6))  # a root inside the unit circle: 1 - 0.5 z - 0.6 z^2 at z = 0.93
    with pytest.raises(ValueError):
        ARProcess(())
    kappa = reflection_from_coefficients((0.9, -0.5))
    assert kappa == pytest.approx([0.9 / 1.5, -0.5])  # kappa_1 = rho_1 = a_1 / (1 - a_2)


@pytest.mark.parametrize("coefficients", [(0.9, -0.5), (1.2, -0.7, 0.2)])
def test_order_selection_recovers_a_known_process(coefficients):
    """From 20,000 samples BIC finds the order; AIC (not consistent: it overfits by one order
    about one time in six) finds at least it, at most 3 more, with the extra coefficients near
    zero. Burg's coefficients are within 0.03 (about four standard errors,
    ``sqrt((1 - a_p^2) / n)`` < 0.007) of the truth."""
    p = len(coefficients)
    series = ARProcess(coefficients).simulate(np.random.default_rng(3).standard_normal(20000),
                                              0.5)[0]
    bic = select_order(series, criterion="bic")
    assert bic["order"] == p
    assert bic["coefficients"] == pytest.approx(coefficients, abs=0.03)
    assert bic["innovation_sd"] == pytest.approx(0.5, rel=0.02)
    chosen = select_order(series)
    assert p <= chosen["order"] <= p + 3
    padded = list(coefficients) + [0.0] * (chosen["order"] - p)
    assert chosen["coefficients"] == pytest.approx(padded, abs=0.03)
    assert select_order(np.random.default_rng(4).standard_normal(5000))["order"] <= 2
    estimate = burg(series, 3)
    assert np.all(np.abs(estimate["reflection"]) < 1.0)
    assert np.all(np.diff(estimate["variance"]) <= 0.0)


def _mixed(n, seed):
    return instrument_noise(n, 10000.0, 1.0, np.random.default_rng(seed))


def test_auto_escalates_white_ar1_ar():
    """White noise stays white, AR(1) noise AR(1) (its whitened segment passes Ljung-Box), the
    issue's instrument noise gets AR(p); the AR(p)-whitened segment passes. 1,000 samples each."""
    for seed in range(3):
        white = np.random.default_rng(seed).standard_normal(1000)
        assert choose_noise_model(white)["model"] == "white"
        ar1 = choose_noise_model(simulate_ar1(white, 1.0, 0.7)[0])
        assert ar1["model"] == "ar1", ar1["reason"]
        assert ar1["ar1_ljung_box"]["p_value"] >= 0.01 and "passes Ljung-Box" in ar1["reason"]
        mixed = choose_noise_model(_mixed(1000, seed))
        assert mixed["model"] == "ar", mixed["reason"]
        assert mixed["ar1_ljung_box"]["p_value"] < 1e-10
        assert 2 <= mixed["order"] <= 40 and len(mixed["coefficients"]) == mixed["order"]
        assert mixed["ljung_box"]["p_value"] >= 0.01
        assert f"AR({mixed['order']})" in mixed["reason"] and "AIC" in mixed["reason"]
    # Below 200 pre-stimulus samples AR(1) is kept, and its record is what it was before AR(p).
    short = choose_noise_model(_mixed(150, 0))
    assert short["model"] == "ar1" and "ar1_ljung_box" not in short
    assert set(short) == {"model", "requested", "reason", "pre_stimulus_lag1", "n", "threshold"}


def test_an_explicit_ar_model_and_order():
    mixed = _mixed(1000, 7)
    choice = choose_noise_model(mixed, "ar", order=6)
    assert choice["model"] == "ar" and choice["order"] == 6
    assert choice["coefficients"] == pytest.approx(burg(mixed - mixed.mean(), 6)
                                                   ["coefficients"][6], rel=1e-12)
    assert "noise_order" in choice["reason"]
    # On white noise AIC prefers order 0; an explicit "ar" then gets order 1 and says so.
    white = choose_noise_model(np.random.default_rng(9).standard_normal(500), "ar")
    assert white["model"] == "ar" and white["order"] == 1 and "prefers order 0" in white["reason"]
    assert abs(white["coefficients"][0]) < 3.0 / math.sqrt(500)
    with pytest.raises(ValueError, match="at least 60"):
        choose_noise_model(mixed[:50], "ar", order=6)
    with pytest.raises(ValueError, match="between 1 and 40"):
        choose_noise_model(mixed, "ar", order=41)


# -- specs and the pipeline ----------------------------------------------------------------------
def _mixed_trace_csv(folder, seed=3, pre_stimulus_ms=100.0, rate_hz=10000.0, duration_ms=150.0,
                     sd=0.01):
    amplitude = 1.0 / twitch_features(**P.as_dict()).f_peak
    frame = synthetic_twitch(scale=amplitude, noise_sd=0.0, sample_rate_hz=rate_hz,
                             pre_stimulus_ms=pre_stimulus_ms, duration_ms=duration_ms)
    frame["force"] += instrument_noise(len(frame), rate_hz, sd, np.random.default_rng(seed))
    return write_trace_csv(frame, folder / f"mixed_{seed}.csv")


def test_auto_on_instrument_noise_fits_ar_noise_on_the_fitted_grid(tmp_path):
    csv = _mixed_trace_csv(tmp_path)
    prepared = build_problem(load_spec(trace_spec(tmp_path, "auto", csv.name,
                                                  {"downsample": 2})))
    choice = prepared.targets[0]["noise"]
    trace = prepared.problem.traces[0]
    assert choice["model"] == "ar" and trace.noise == "ar" and choice["n"] == 500
    # The coefficients are those of the down-sampled (block-averaged) pre-stimulus segment.
    segment = pre_stimulus_segment(prepared.prepared_traces[0])
    assert trace.ar_coefficients == pytest.approx(select_order(segment)["coefficients"], rel=1e-12)
    assert "noise_ar1" not in prepared.problem.varied_names
    # The problem's likelihood is the process's on the residuals.
    problem = prepared.problem
    theta = np.array([[P.k1, P.k2, P.k3, 0.0166, 0.004]])
    full = problem.full_parameters(theta)
    residuals = trace.signal - problem.predicted_trace(full, trace)
    expected = trace.ar_process().log_likelihood(residuals, 0.004)
    assert problem.log_likelihood(theta) == pytest.approx(expected, rel=1e-12)
    pointwise = problem.pointwise_log_likelihood(theta)["targets[0]"]
    assert pointwise.sum() == pytest.approx(expected[0], rel=1e-12)


def test_the_spec_reads_noise_order(tmp_path):
    csv = _mixed_trace_csv(tmp_path)
    spec = load_spec(trace_spec(tmp_path, "ord", csv.name, {"noise": "ar", "noise_order": 5}))
    assert spec.targets[0].noise == "ar" and spec.targets[0].noise_order == 5
    assert spec.targets[0].summary()["noise_order"] == 5
    prepared = build_problem(spec)
    assert len(prepared.problem.traces[0].ar_coefficients) == 5
    assert "noise_order in the spec" in prepared.targets[0]["noise"]["reason"]
    assert "noise_order" not in load_spec(trace_spec(tmp_path, "none", csv.name)).targets[0] \
        .summary()


@pytest.mark.parametrize("target, value", [({"noise": "ar", "noise_order": 0}, "0"),
                                           ({"noise": "ar", "noise_order": 41}, "41"),
                                           ({"noise": "ar", "noise_order": 2.5}, "2.5"),
                                           ({"noise": "ar", "noise_order": "3"}, "3"),
                                           ({"noise": "ar1", "noise_order": 3}, "3")])
def test_a_bad_noise_order_is_one_line_and_exit_2(tmp_path, capsys, target, value):
    csv = _mixed_trace_csv(tmp_path)
    spec = trace_spec(tmp_path, "bad", csv.name, target)
    assert_refused(capsys, tmp_path, ["fit", spec, "--out", tmp_path / "out"], spec.name,
                   "targets[0].noise_order", value)


def test_ar_noise_without_enough_pre_stimulus_samples_is_one_line_and_exit_2(tmp_path, capsys):
    csv = _mixed_trace_csv(tmp_path, pre_stimulus_ms=1.0)
    spec = trace_spec(tmp_path, "short", csv.name, {"noise": "ar"})
    with pytest.raises(SpecError, match="10 samples there, at least 20"):
        build_problem(load_spec(spec))
    assert_refused(capsys, tmp_path, ["fit", spec, "--out", tmp_path / "out"], spec.name,
                   "targets[0].noise", "at least 20")


def test_a_fit_with_ar_noise_reports_it(tmp_path):
    csv = _mixed_trace_csv(tmp_path, rate_hz=2000.0, pre_stimulus_ms=100.0, duration_ms=150.0)
    spec = trace_spec(tmp_path, "arfit", csv.name, {"noise": "ar", "noise_order": 3},
                      max_steps=300, check_every=300)
    result = run_fit(spec, progress=False)
    summary = result.summary()
    noise = summary["targets"][0]["noise"]
    assert noise["model"] == "ar" and noise["order"] == 3 and len(noise["coefficients"]) == 3
    [check] = summary["least_squares"]["residual_diagnostics"]
    assert check["noise_model"] == "ar" and check["residuals"] == "whitened (innovations)"
    assert check["ljung_box"]["dof"] == check["ljung_box"]["max_lag"]  # no fitted coefficients
    idata = result.idata
    draws = idata.log_likelihood.draw.values
    theta = np.stack([idata.posterior[name].sel(draw=draws).values
                      for name in result.prepared.problem.varied_names], axis=-1)
    expected = result.prepared.problem.log_likelihood(theta.reshape(-1, theta.shape[-1]))
    assert np.allclose(idata.log_likelihood["force"].values.sum(axis=-1).ravel(), expected,
                       rtol=1e-9)
    path = result.write(tmp_path / "out")
    written = json.loads((path / "summary.json").read_text())
    assert written["targets"][0]["noise"]["coefficients"] == noise["coefficients"]
    report = write_report(path).read_text(encoding="utf-8")
    assert "AR(p)" in report and "AR(3) coefficients" in report
    assert read_summary(path).targets[0]["noise"]["order"] == 3  # the checker accepts it
    written["targets"][0]["noise"]["coefficients"] = noise["coefficients"][:2]
    (path / "summary.json").write_text(json.dumps(written))
    with pytest.raises(DataError, match=r"targets\[0\]\.noise\.coefficients"):
        read_summary(path)


def test_calibration_simulates_ar_noise(tmp_path):
    from twitchfit.fit.calibration import simulate_problem

    csv = _mixed_trace_csv(tmp_path)
    prepared = build_problem(load_spec(trace_spec(tmp_path, "sim", csv.name, {"noise": "ar"})))
    problem = prepared.problem
    trace = problem.traces[0]
    values = {"k1": P.k1, "k2": P.k2, "k3": P.k3, "amplitude": 0.0166, "noise_sd": 0.004}
    theta = np.array([values[name] for name in problem.varied_names])
    mean = problem.predicted_trace(problem.full_parameters(theta[None, :]), trace)[0]
    simulated = simulate_problem(prepared, theta, np.random.default_rng(0)).problem.traces[0]
    assert simulated.noise == "ar" and simulated.ar_coefficients == trace.ar_coefficients
    noise = simulated.signal - mean
    # Whitened with the trace's coefficients, the simulated noise is white with sd noise_sd:
    # lag-1 autocorrelation within 3/sqrt(1501) of 0, sd within 5 %.
    innovations = trace.ar_process().whiten(noise)[0]
    assert abs(autocorrelation(innovations, 1)[0]) < 3.0 / math.sqrt(noise.size)
    assert innovations.std() == pytest.approx(0.004, rel=0.05)


@pytest.mark.slow
def test_ar1_intervals_undercover_on_instrument_noise_while_ar_intervals_hold(tmp_path):
    """Coverage of 90 % Laplace intervals (least-squares estimate +- 1.645 standard errors in log
    k1, log k2, log k3, log amplitude) over 20 replicates of the issue's instrument noise
    (:func:`twitchfit.model.synthetic.instrument_noise`, sd 0.01, 10 kHz, 300 ms before the
    stimulus, 150 ms fitted), once with ``noise = "ar1"`` and once with ``noise = "ar"`` (order by
    AIC, coefficients from the pre-stimulus segment). The shipped trace spec, n_starts 2.

    Measured (seeds 200-219; k1, k2, k3, amplitude): AR(1) 3, 3, 2, 7 hits of 20 (10-35 %);
    AR(p) 19, 19, 13, 19 (95 %, 95 %, 65 %, 95 %). k3, the slowest rate, trades with the slow
    noise component and stays below nominal (also with the true AR(40) coefficients:
    validation/noise_models.py, README). Asserted: AR(1) at most 10 of 20 for every parameter;
    AR(p) at least 16 for k1, k2 and amplitude (binomial(20, 0.9) gives fewer than 16 with
    probability 4 %), at least 12 for k3, and at least 8 more than AR(1) for every parameter.
    About 10 s of CPU.
    """
    amplitude = 1.0 / twitch_features(P.k1, 1.0, P.k2, 1.0, P.k3, 1.0).f_peak
    truth = np.log([P.k1, P.k2, P.k3, amplitude])
    hits = {"ar1": np.zeros(4, dtype=int), "ar": np.zeros(4, dtype=int)}
    for seed in range(200, 220):
        csv = _mixed_trace_csv(tmp_path, seed=seed, pre_stimulus_ms=300.0)
        for model in hits:
            hits[model] += laplace_hits(tmp_path, csv, model, 150.0, truth)
    assert np.all(hits["ar1"] <= 10), hits
    assert np.all(hits["ar"][[0, 1, 3]] >= 16) and hits["ar"][2] >= 12, hits
    assert np.all(hits["ar"] >= hits["ar1"] + 8), hits
