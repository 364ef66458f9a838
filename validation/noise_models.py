"""Which noise model for a recording whose noise AR(1) does not describe (issue 10)?

Synthetic 10 kHz force traces of the paper's twitch (peak 1.0, 100 ms before the stimulus, 150 ms
fitted: 1,501 samples) with the issue's instrument noise
(:func:`twitchfit.model.synthetic.instrument_noise`: a slow AR(1) of time constant 47.5 ms, a fast
AR(1), mains 50/100/150 Hz with random phases and white noise; marginal sd 0.01, lag-1
autocorrelation 0.66, 0.47 at 5 ms). Each replicate is fitted by least squares with every
candidate noise model:

- ``white``; ``ar1`` (the coefficient fitted);
- ``ar`` with the order by AIC (the default of ``noise = "ar"``), and with the order by BIC
  (``noise_order`` set to the BIC order of the pre-stimulus segment);
- ``ar-oracle``: AR(40) with Burg coefficients from 200,000 samples of the same noise (another
  seed), in place of the pre-stimulus estimate: what AR(p) can do when its coefficients are known,
  which separates the model's adequacy from the error of estimating it from a short segment;
- ``ar-refit`` (an experiment, not a noise model of twitchfit): the ``ar-aic`` fit, then the AR
  coefficients re-estimated (Burg over two segments, order by AIC) from the pre-stimulus segment
  together with the least-squares residuals of the fitted window, and least squares again.

Measured per model: the Ljung-Box p of the whitened pre-stimulus segment (in-sample for the
coefficients) and of the whitened fit residuals (out of sample), the coverage of 90 % Laplace
intervals (least-squares estimate +- 1.645 standard errors in log k1, log k2, log k3,
log amplitude), what ``auto`` chooses, and the cost of one log-likelihood evaluation for a
32-walker ensemble on 1,500 samples. Run::

    python validation/noise_models.py --models white ar1 ar-aic ar-bic ar-oracle \
        --out validation/noise_models_results/pre_stimulus_100ms.json
    python validation/noise_models.py --pre-ms 300 --models white ar1 ar-aic ar-bic ar-oracle \
        --out validation/noise_models_results/pre_stimulus_300ms.json
    python validation/noise_models.py --models ar-aic ar-refit \
        --out validation/noise_models_results/pre_stimulus_100ms_refit.json

The celerite2 comparison (a Gaussian process with SHO terms) needs ``pip install celerite2`` in
the environment and is skipped otherwise; only its cost is measured.
"""
from __future__ import annotations

import argparse
import json
import re
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from twitchfit.fit.autoregressive import burg, select_order
from twitchfit.fit.least_squares import fit_least_squares, residual_diagnostics
from twitchfit.fit.noise import default_max_lag, ljung_box, pre_stimulus_segment, whiten
from twitchfit.fit.pipeline import build_problem
from twitchfit.inputs.spec import load_spec
from twitchfit.inputs.traces import write_trace_csv
from twitchfit.model.features import twitch_features
from twitchfit.model.parameters import PAPER_PARAMETERS as P
from twitchfit.model.synthetic import instrument_noise, synthetic_twitch

ROOT = Path(__file__).resolve().parents[1]
TEMPLATE = ROOT / "fits" / "frog_tibialis_10C_trace.toml"
RATE_HZ, FIT_MS, SD = 10000.0, 150.0, 0.01
NAMES = ("k1", "k2", "k3", "amplitude")
MODELS = ("white", "ar1", "ar-aic", "ar-bic", "ar-oracle", "ar-refit")
ORACLE_ORDER, ORACLE_SAMPLES = 40, 200_000


def mixed_trace(folder: Path, seed: int, pre_ms: float) -> Path:
    """A 10 kHz twitch with instrument noise and ``pre_ms`` before the stimulus, as CSV."""
    amplitude = 1.0 / twitch_features(**P.as_dict()).f_peak
    frame = synthetic_twitch(scale=amplitude, noise_sd=0.0, sample_rate_hz=RATE_HZ,
                             pre_stimulus_ms=pre_ms, duration_ms=FIT_MS)
    frame["force"] += instrument_noise(len(frame), RATE_HZ, SD, np.random.default_rng(seed))
    return write_trace_csv(frame, folder / f"mixed_{seed}.csv")


def spec_for(folder: Path, csv: Path, model: str, order: int | None = None) -> Path:
    """The shipped trace spec on ``csv`` with the given noise model, window 0-150 ms."""
    noise = f'noise = "{model}"' + (f"\nnoise_order = {order}" if order else "")
    text = re.sub(r'^path = ".*"$', f'path = "{csv.name}"\n{noise}', TEMPLATE.read_text(),
                  flags=re.MULTILINE)
    text = text.replace("window = [0.0, 400.0]", f"window = [0.0, {FIT_MS}]")
    text = text.replace("n_starts = 8", "n_starts = 2")
    path = folder / f"{csv.stem}_{model}_{order or 0}.toml"
    path.write_text(text, encoding="utf-8")
    return path


def pre_stimulus_whiteness(prepared, model: str) -> float:
    """Ljung-Box p of the pre-stimulus segment whitened by the model (white: as it is)."""

    x = pre_stimulus_segment(prepared.prepared_traces[0])
    x = x - x.mean()
    trace = prepared.problem.traces[0]
    lags = default_max_lag(x.size)
    if trace.noise == "ar":
        return ljung_box(trace.ar_process().whiten(x)[0], lags, trace.ar_process().order)[
            "p_value"]
    if trace.noise == "ar1":
        return ljung_box(whiten(x, prepared.targets[0]["noise"]["pre_stimulus_lag1"])[0], lags,
                         1)["p_value"]
    return ljung_box(x, lags)["p_value"]


def likelihood_cost(problem, theta, repeats: int = 200) -> float:
    """Median wall time (ms) of one log-likelihood of a 32-walker ensemble near ``theta``."""
    rng = np.random.default_rng(0)
    ensemble = theta * (1.0 + 1e-3 * rng.standard_normal((32, theta.size)))
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        problem.log_likelihood(ensemble)
        times.append(time.perf_counter() - start)
    return 1000.0 * float(np.median(times))


def noise_cost(problem, theta, repeats: int = 200) -> float:
    """Median wall time (ms) of the noise part alone: the log-likelihood of fixed residuals."""
    rng = np.random.default_rng(0)
    trace = problem.traces[0]
    residuals = rng.standard_normal((32, 1500))
    sigma = np.full(32, 0.01)
    process = trace.ar_process()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        if process is not None:
            process.log_likelihood(residuals, sigma)
        elif trace.noise == "ar1":
            from twitchfit.fit.noise import ar1_log_likelihood
            ar1_log_likelihood(residuals, sigma, 0.7)
        else:
            np.sum(-0.5 * (residuals / sigma[:, None]) ** 2, axis=1)
        times.append(time.perf_counter() - start)
    return 1000.0 * float(np.median(times))


def celerite_cost(repeats: int = 50) -> float | None:
    """Median wall time (ms) of 32 celerite2 log-likelihoods (two SHO terms plus a mains line
    term, as the mixed noise would need) on 1,500 samples, or None without celerite2."""
    try:
        import celerite2
        from celerite2 import terms
    except ImportError:
        return None
    t = np.arange(1500) / RATE_HZ * 1000.0
    kernel = (terms.SHOTerm(sigma=0.007, rho=300.0, Q=0.5) + terms.SHOTerm(sigma=0.005, rho=1.0,
                                                                            Q=0.5)
              + terms.SHOTerm(sigma=0.002, rho=20.0, Q=50.0))
    process = celerite2.GaussianProcess(kernel, mean=0.0)
    y = np.random.default_rng(0).standard_normal((32, 1500)) * 0.01
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        for row in y:  # celerite2 factorises one kernel per parameter set: no ensemble axis
            process.compute(t, diag=1e-6)
            process.log_likelihood(row)
        times.append(time.perf_counter() - start)
    return 1000.0 * float(np.median(times))


def oracle_coefficients() -> tuple:
    """AR(40) coefficients of the instrument noise from a long series (seed 1)."""
    series = instrument_noise(ORACLE_SAMPLES, RATE_HZ, SD, np.random.default_rng(1))
    return tuple(burg(series, ORACLE_ORDER)["coefficients"][ORACLE_ORDER])


def segment_burg(segments, max_order: int) -> tuple:
    """AR coefficients by Burg's method over several segments (their sums pooled), the order by
    AIC over 0..max_order."""
    forward = [np.asarray(x, dtype=float)[1:] for x in segments]
    backward = [np.asarray(x, dtype=float)[:-1] for x in segments]
    n = sum(np.size(x) for x in segments)
    variance = [sum(float(np.dot(x, x)) for x in segments) / n]
    coefficients = [np.zeros(0)]
    for _ in range(max_order):
        numerator = sum(float(np.dot(f, b)) for f, b in zip(forward, backward))
        denominator = sum(float(np.dot(f, f) + np.dot(b, b)) for f, b in zip(forward, backward))
        kappa = 2.0 * numerator / denominator
        previous = coefficients[-1]
        coefficients.append(np.concatenate([previous - kappa * previous[::-1], [kappa]]))
        variance.append(variance[-1] * (1.0 - kappa * kappa))
        forward, backward = ([(f - kappa * b)[1:] for f, b in zip(forward, backward)],
                             [(b - kappa * f)[:-1] for f, b in zip(forward, backward)])
    scores = n * np.log(variance) + 2.0 * np.arange(max_order + 1)
    return tuple(coefficients[int(np.argmin(scores))])


def refit_coefficients(prepared, problem, fit):
    """The problem with AR coefficients from the pre-stimulus segment and the fit's residuals."""
    x = pre_stimulus_segment(prepared.prepared_traces[0])
    residuals = problem.trace_residuals(fit.values[None, :], whitened=False)
    segments = [x - x.mean(), residuals[problem.traces[0].label][0]]
    coefficients = segment_burg(segments, 40)
    if not coefficients:
        return problem
    return replace(problem, traces=(replace(problem.traces[0], ar_coefficients=coefficients),))


def run(replicates: int, first_seed: int, pre_ms: float, models=MODELS) -> dict:
    amplitude = 1.0 / twitch_features(P.k1, 1.0, P.k2, 1.0, P.k3, 1.0).f_peak
    truth = np.log([P.k1, P.k2, P.k3, amplitude])
    hits = {model: np.zeros(4, dtype=int) for model in models}
    residual_p = {model: [] for model in models}
    pre_p = {model: [] for model in models}
    orders = {model: [] for model in ("ar-aic", "ar-bic", "ar-refit") if model in models}
    auto = []
    costs = {}
    oracle = oracle_coefficients()
    with tempfile.TemporaryDirectory() as temporary:
        folder = Path(temporary)
        for seed in range(first_seed, first_seed + replicates):
            csv = mixed_trace(folder, seed, pre_ms)
            auto_choice = build_problem(load_spec(spec_for(folder, csv, "auto"))).targets[0]
            auto.append(f"{auto_choice['noise']['model']}{auto_choice['noise'].get('order', '')}")
            for model in models:
                order = None
                if model == "ar-bic":
                    segment = pre_stimulus_segment(
                        build_problem(load_spec(spec_for(folder, csv, "white"))).prepared_traces[0])
                    order = max(1, select_order(segment, criterion="bic")["order"])
                prepared = build_problem(load_spec(spec_for(folder, csv, model.split("-")[0],
                                                            order)))
                problem = prepared.problem
                if model == "ar-oracle":
                    traces = (replace(problem.traces[0], ar_coefficients=oracle),)
                    problem = replace(problem, traces=traces)
                    prepared = replace(prepared, problem=problem)
                fit = fit_least_squares(problem, n_starts=2, seed=1)
                if model == "ar-refit":
                    problem = refit_coefficients(prepared, problem, fit)
                    prepared = replace(prepared, problem=problem)
                    fit = fit_least_squares(problem, n_starts=2, seed=1)
                index = [list(fit.names).index(name) for name in NAMES]
                z = (np.log(fit.values[index]) - truth) / (fit.stderr[index] / fit.values[index])
                hits[model] += np.abs(z) < 1.645
                [check] = residual_diagnostics(problem, fit.values)
                residual_p[model].append(check["ljung_box"]["p_value"])
                pre_p[model].append(pre_stimulus_whiteness(prepared, model))
                if model in orders:
                    orders[model].append(problem.traces[0].ar_process().order)
                if model not in costs:
                    costs[model] = {"log_likelihood_ms": likelihood_cost(problem, fit.values),
                                    "noise_only_ms": noise_cost(problem, fit.values)}
            print(f"seed {seed}: auto {auto[-1]}, orders "
                  f"{[orders[m][-1] for m in orders]}", file=sys.stderr)
    return {
        "setup": {"sample_rate_hz": RATE_HZ, "pre_stimulus_ms": pre_ms, "fitted_ms": FIT_MS,
                  "noise_sd": SD, "replicates": replicates, "first_seed": first_seed},
        "coverage_90": {model: {name: int(h) for name, h in zip(NAMES, hits[model])}
                        for model in models},
        "residual_ljung_box_pass_rate": {
            model: float(np.mean(np.array(residual_p[model]) >= 0.01)) for model in models},
        "residual_ljung_box_median_p": {model: float(np.median(residual_p[model]))
                                        for model in models},
        "pre_stimulus_ljung_box_pass_rate": {
            model: float(np.mean(np.array(pre_p[model]) >= 0.01)) for model in models},
        "orders": {model: {"median": float(np.median(v)), "min": int(min(v)), "max": int(max(v))}
                   for model, v in orders.items()},
        "auto_choices": {choice: auto.count(choice) for choice in sorted(set(auto))},
        "cost_32_walkers_1500_samples": costs,
        "celerite2_cost_32_walkers_1500_samples_ms": celerite_cost(),
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--replicates", type=int, default=30)
    parser.add_argument("--seed", type=int, default=100)
    parser.add_argument("--pre-ms", type=float, default=100.0,
                        help="pre-stimulus segment, ms (default 100)")
    parser.add_argument("--models", nargs="+", choices=MODELS, default=MODELS)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args(argv)
    results = run(args.replicates, args.seed, args.pre_ms, tuple(args.models))
    text = json.dumps(results, indent=2)
    print(text)
    if args.out is not None:
        args.out.write_text(text + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
