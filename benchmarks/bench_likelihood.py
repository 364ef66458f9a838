"""Benchmark of the trace likelihood: prints its figures, checks nothing (not a test).

Usage (from the repository root)::

    python benchmarks/bench_likelihood.py            # 100 rounds of 20 calls per figure
    python benchmarks/bench_likelihood.py --rounds 50 --seed 2

The problem is a real recording's: a 150 ms window at 10 kHz (1,500 samples, the stimulus at
t = 0, the onset latency inside the window), the linear cascade with onset, baseline, amplitude and
noise sd varied, and either white noise or AR(1) noise (``noise_ar1`` varied too). The ensemble is
32 walkers scattered around the truth (seeded, ``--seed``). Figures, per posterior sample (one
walker of one call, in microseconds), all timed in this run: the median over ``--rounds`` rounds,
in which the three take turns, of the mean of 20 consecutive calls:

(a) the baseline: a naive NumPy evaluation of the same 32-walker log-likelihood on the same grid
    (the force as a sum of three exponentials over rate differences, residuals, whitening, sum of
    squares; no prior);
(b) ``Problem.log_posterior`` of (32, ndim) walkers as the pipeline evaluated it before the fast
    path (the closed-form kernel at every sample, residuals and whitening in NumPy): the fast path
    switched off in the same process;
(c) ``Problem.log_posterior`` now (the transition-matrix recurrence and one compiled pass over the
    residuals; target: at least 5 times cheaper than (a));
(d) ``Problem.log_posterior`` as (c) but with the prior, bounds and order checks in NumPy, one
    parameter at a time, as before the compiled ensemble prior (``fit/ensemble_prior.py``);
(e) ``Problem.log_posterior`` as (c) but with the model's shape stored in an (n, 32) buffer and
    summed in a second compiled pass (before the fused pass of
    :func:`twitchfit.model.uniform_grid.sum_of_squares_uniform`);
and the ratios (a)/(c), (b)/(c), (d)/(c), (e)/(c), plus the largest relative difference between
(b) and (c) and whether (c) equals (e) bit for bit.
(b) and (c) both use the compiled prior.
The numba kernels are warmed up first; on Linux the script pins itself to one CPU.
"""
from __future__ import annotations

import argparse
import functools
import math
import os
import time

import numpy as np

from twitchfit.fit.problem import Problem, TraceData
from twitchfit.inputs.priors import LogUniformPrior, NormalPrior, UniformPrior
from twitchfit.inputs.spec import ParameterSpec
from twitchfit.model.closed_form import shape_matrix

#: The truth: the paper's rates, peak about 1, a 2.37 ms latency, noise sd 0.01.
TRUTH = {"k1": 0.1578, "k2": 0.0628, "k3": 0.0172, "amplitude": 0.01662, "onset": 2.37,
         "baseline": 0.0, "noise_sd": 0.01, "noise_ar1": 0.6}
STEP_MS = 0.1
SAMPLES = 1500


def _parameter(name, low, high, prior, log_scale=True):
    return ParameterSpec(name, TRUTH[name], low, high, True, prior, log_scale=log_scale)


def build(noise: str, rng) -> tuple[Problem, np.ndarray]:
    """The problem with a simulated trace and a (32, ndim) ensemble in fitting coordinates."""
    time_ms = STEP_MS * np.arange(SAMPLES)
    rates = np.array([[TRUTH["k1"]], [TRUTH["k2"]], [TRUTH["k3"]]])
    clean = TRUTH["amplitude"] * shape_matrix(time_ms, *rates, np.array([TRUTH["onset"]]))[0]
    eps = rng.standard_normal(SAMPLES) * TRUTH["noise_sd"]
    if noise == "ar1":
        for i in range(1, SAMPLES):
            eps[i] += TRUTH["noise_ar1"] * eps[i - 1]
    parameters = [_parameter(name, 1e-3, 10.0, LogUniformPrior(1e-3, 10.0))
                  for name in ("k1", "k2", "k3")]
    parameters += [
        _parameter("amplitude", 1e-4, 10.0, LogUniformPrior(1e-4, 10.0)),
        _parameter("onset", 0.0, 10.0, UniformPrior(0.0, 10.0), log_scale=False),
        _parameter("baseline", -0.1, 0.1, NormalPrior(0.0, 0.02), log_scale=False),
        _parameter("noise_sd", 1e-4, 1.0, LogUniformPrior(1e-4, 1.0)),
    ]
    if noise == "ar1":
        parameters.append(_parameter("noise_ar1", -0.99, 0.99, UniformPrior(-0.99, 0.99),
                                     log_scale=False))
    trace = TraceData(time_ms, clean + eps, None, noise=noise)
    problem = Problem(tuple(parameters), traces=(trace,), order=("k1", "k2", "k3"))
    centre = problem.to_coordinates(np.array([TRUTH[p.name] for p in problem.varied]))
    walkers = centre + 1e-3 * rng.standard_normal((32, centre.size))
    return problem, walkers


def naive_log_likelihood(problem: Problem, walkers, noise: str) -> np.ndarray:
    """The baseline: what a user writes in NumPy for the same likelihood (no prior)."""
    theta = problem.to_natural(walkers)
    k1, k2, k3, amplitude, onset, baseline, sigma = (theta[:, j, None] for j in range(7))
    trace = problem.traces[0]
    s = np.maximum(trace.time_ms - onset, 0.0)
    force = (np.exp(-k1 * s) / ((k2 - k1) * (k3 - k1)) + np.exp(-k2 * s) / ((k1 - k2) * (k3 - k2))
             + np.exp(-k3 * s) / ((k1 - k3) * (k2 - k3)))
    e = trace.signal - (amplitude * force + baseline)
    n = e.shape[1]
    if noise == "ar1":
        phi = theta[:, 7, None]
        w = np.concatenate([np.sqrt(1.0 - phi * phi) * e[:, :1], e[:, 1:] - phi * e[:, :-1]],
                           axis=1)
        extra = 0.5 * np.log(1.0 - phi[:, 0] ** 2)
    else:
        w, extra = e, 0.0
    return (-0.5 * np.sum(w * w, axis=1) / sigma[:, 0] ** 2 - n * np.log(sigma[:, 0]) + extra
            - 0.5 * n * math.log(2.0 * math.pi))


def median_us_per_sample(functions, rounds: int, walkers: int, block: int = 20) -> list[float]:
    """Median over ``rounds`` rounds of the mean time of ``block`` consecutive calls of each of
    ``functions()``, microseconds per walker. The functions take turns within a round, and each
    takes each place in turn (the first block of a round runs slower), so that neither a change of
    the machine's load nor the order biases the ratios; a block of calls is what a sampler makes,
    one after another."""
    times = np.empty((rounds, len(functions)))
    for function in functions:
        function()
    for i in range(rounds):
        for j in np.roll(np.arange(len(functions)), i):  # each takes each place in turn
            function = functions[j]
            start = time.perf_counter()
            for _ in range(block):
                function()
            times[i, j] = (time.perf_counter() - start) / block
    return [float(value) / walkers * 1e6 for value in np.median(times, axis=0)]


def _switched(problem: Problem, walkers, fast: bool):
    """``problem.log_posterior(walkers)`` with the fast path on or off (the pipeline before)."""
    steps = problem._index["steps"]
    problem._index["steps"] = steps if fast else [None] * len(steps)
    try:
        return problem.log_posterior(walkers)
    finally:
        problem._index["steps"] = steps


def _numpy_prior(problem: Problem, walkers):
    """``problem.log_posterior(walkers)`` with the fast trace path but the prior, bounds and order
    in NumPy, one parameter at a time (before fit/ensemble_prior.py)."""
    compiled = problem._index["ensemble_prior"]
    problem._index["ensemble_prior"] = None
    try:
        return problem.log_posterior(walkers)
    finally:
        problem._index["ensemble_prior"] = compiled


def _stored_shape(problem: Problem, walkers):
    """``problem.log_posterior(walkers)`` with the shape stored and summed in a second pass (the
    model's fused pass switched off on this instance)."""
    problem.model.sum_of_squares_uniform = lambda *arguments, **keywords: None
    try:
        return problem.log_posterior(walkers)
    finally:
        del problem.model.sum_of_squares_uniform


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=100)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args(argv)
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    rng = np.random.default_rng(args.seed)
    print(f"{SAMPLES} samples at {1.0 / STEP_MS:g} kHz, 32 walkers, {args.rounds} rounds of 20 "
          f"calls, load average {os.getloadavg()[0]:.1f}")
    for noise in ("white", "ar1"):
        problem, walkers = build(noise, rng)
        functions = [functools.partial(naive_log_likelihood, problem, walkers, noise),
                     functools.partial(_switched, problem, walkers, False),
                     functools.partial(_switched, problem, walkers, True),
                     functools.partial(_numpy_prior, problem, walkers),
                     functools.partial(_stored_shape, problem, walkers)]
        naive, before, now, numpy_prior, stored = median_us_per_sample(
            functions, args.rounds, walkers.shape[0])
        before_values, fast_values = functions[1](), functions[2]()
        difference = np.max(np.abs(fast_values - before_values) / np.abs(before_values))
        print(f"{noise:5s}: (a) naive NumPy {naive:6.2f} us   (b) before {before:6.2f} us   "
              f"(c) now {now:6.2f} us per sample;   (a)/(c) {naive / now:4.1f}x,   "
              f"(b)/(c) {before / now:4.1f}x;   largest relative difference {difference:.1e};   "
              f"(d) NumPy prior {numpy_prior:6.2f} us, (d)/(c) {numpy_prior / now:4.2f}x;   "
              f"(e) stored shape {stored:6.2f} us, (e)/(c) {stored / now:4.2f}x, (c) equals (e) "
              f"bit for bit: {np.array_equal(functions[2](), functions[4]())}")

if __name__ == "__main__":
    main()
