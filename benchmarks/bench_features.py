"""Benchmark of twitchfit.model.features.twitch_features against the naive ODE-and-grid baseline.

Prints three figures (see benchmarks/README.md):

(a) feature evaluations per second for one batch of ``--n`` parameter sets (default 10^6), best of
    3;
(b) microseconds per call for a batch of 32 parameter sets (an emcee ensemble), median over many
    calls;
(c) seconds per parameter set of the baseline ``twitchfit.model.reference.features_from_grid``
    (solve_ivp RK45 at ode45's default tolerances, features read on a 0.1 ms grid) on a small
    sample, and the speed-up.

Rates are log-uniform in [1e-4, 10] 1/ms (seeded); k1_star, k2_star and p0 log-uniform in [0.1, 10].
The numba kernels are serial (``njit`` without ``parallel``), so NUMBA_NUM_THREADS plays no part; on
Linux the process is also pinned to one CPU so that every figure is for one core.

Usage::

    python benchmarks/bench_features.py            # full run (about a minute)
    python benchmarks/bench_features.py --quick    # smaller sizes, a few seconds
    python benchmarks/bench_features.py --n 200000 --baseline-n 5
"""
from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import sys
import time

import numpy as np

from twitchfit import PAPER_PARAMETERS, twitch_features
from twitchfit.model.reference import features_from_grid, paper_script_features

RATE_RANGE = (1e-4, 10.0)
AMPLITUDE_RANGE = (0.1, 10.0)
TARGET_PER_SECOND = 1_000_000
TARGET_BATCH_32_US = 50.0


def parameter_sets(n, rng):
    """``n`` parameter sets as six float arrays (k1, k1_star, k2, k2_star, k3, p0)."""
    def log_uniform(bounds):
        return np.exp(rng.uniform(math.log(bounds[0]), math.log(bounds[1]), n))

    return (log_uniform(RATE_RANGE), log_uniform(AMPLITUDE_RANGE), log_uniform(RATE_RANGE),
            log_uniform(AMPLITUDE_RANGE), log_uniform(RATE_RANGE), log_uniform(AMPLITUDE_RANGE))


def pin_to_one_cpu():
    """Pin the process to one CPU where the OS allows it; return a description."""
    if hasattr(os, "sched_setaffinity"):
        cpu = min(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {cpu})
        return f"pinned to CPU {cpu}"
    return "not pinned (no sched_setaffinity)"


def large_batch_rate(parameters, repeats):
    """Best-of-``repeats`` evaluations per second of one call on the whole batch."""
    n = parameters[0].shape[0]
    best = math.inf
    for _ in range(repeats):
        start = time.perf_counter()
        twitch_features(*parameters)
        best = min(best, time.perf_counter() - start)
    return n / best, best


def small_batch_times(rng, calls, size=32, distinct=64):
    """Per-call times (s) of twitch_features on batches of ``size``, cycling ``distinct``
    batches."""
    batches = [parameter_sets(size, rng) for _ in range(distinct)]
    for batch in batches:  # warm caches
        twitch_features(*batch)
    times = []
    for i in range(calls):
        batch = batches[i % distinct]
        start = time.perf_counter_ns()
        twitch_features(*batch)
        times.append((time.perf_counter_ns() - start) * 1e-9)
    return times


def baseline_times(parameters, count):
    """Per-set times (s) and worst relative feature errors of features_from_grid on ``count``
    sets."""
    times, error_t_c, error_t_half = [], 0.0, 0.0
    exact = twitch_features(*(p[:count] for p in parameters))
    for i in range(count):
        values = [float(p[i]) for p in parameters]
        start = time.perf_counter()
        t_c, t_half, _ = features_from_grid(*values)
        times.append(time.perf_counter() - start)
        error_t_c = max(error_t_c, abs(t_c / exact.t_c[i] - 1.0))
        error_t_half = max(error_t_half, abs(t_half / exact.t_half[i] - 1.0))
    return times, error_t_c, error_t_half


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=None,
                        help="parameter sets in the large batch (default 1000000; 100000 with "
                             "--quick)")
    parser.add_argument("--quick", action="store_true", help="small sizes for a fast smoke run")
    parser.add_argument("--calls", type=int, default=None,
                        help="calls timed for the 32-batch figure (default 20000; 2000 with "
                             "--quick)")
    parser.add_argument("--baseline-n", type=int, default=None,
                        help="parameter sets timed for the baseline (default 20; 5 with --quick)")
    parser.add_argument("--seed", type=int, default=12345, help="random seed (default 12345)")
    args = parser.parse_args(argv)
    n = args.n if args.n is not None else (100_000 if args.quick else 1_000_000)
    calls = args.calls if args.calls is not None else (2_000 if args.quick else 20_000)
    baseline_n = args.baseline_n if args.baseline_n is not None else (5 if args.quick else 20)
    repeats = 3
    for name, value in (("--n", n), ("--calls", calls), ("--baseline-n", baseline_n)):
        if value < 1:
            parser.error(f"{name} must be a positive integer, got {value}")

    pinning = pin_to_one_cpu()
    rng = np.random.default_rng(args.seed)
    parameters = parameter_sets(n, rng)

    start = time.perf_counter()
    twitch_features(*(p[:1000] for p in parameters))  # numba JIT (or cache load)
    warm_up = time.perf_counter() - start

    print("twitchfit feature benchmark")
    print(f"  python {platform.python_version()}, numpy {np.__version__}, {platform.machine()}, "
          f"{pinning}; seed {args.seed}; kernels are serial, NUMBA_NUM_THREADS is irrelevant")
    print(f"  rates log-uniform in [{RATE_RANGE[0]:g}, {RATE_RANGE[1]:g}] 1/ms; "
          f"JIT warm-up {warm_up:.2f} s (excluded)")

    per_second, seconds = large_batch_rate(parameters, repeats)
    verdict = "meets" if per_second >= TARGET_PER_SECOND else "MISSES"
    print(f"(a) batch of {n:,}: {per_second:,.0f} evaluations/s (best of {repeats}: {seconds:.3f} "
          f"s); target >= {TARGET_PER_SECOND:,}/s: {verdict}")

    small = small_batch_times(rng, calls)
    median_us = statistics.median(small) * 1e6
    p90_us = float(np.percentile(small, 90)) * 1e6
    verdict = "meets" if median_us <= TARGET_BATCH_32_US else "MISSES"
    print(f"(b) batch of 32: {median_us:.1f} us per call (median of {calls:,}; 90th percentile "
          f"{p90_us:.1f} us); target <= {TARGET_BATCH_32_US:g} us: {verdict}")

    base, error_t_c, error_t_half = baseline_times(parameters, baseline_n)
    mean_base = statistics.fmean(base)
    exact_per_set = 1.0 / per_second
    print(f"(c) baseline features_from_grid (RK45 rtol 1e-3 atol 1e-6, 0.1 ms grid), {baseline_n} "
          f"sets of the same sample: {mean_base * 1e3:.1f} ms per set on average (median "
          f"{statistics.median(base) * 1e3:.1f} ms, max {max(base) * 1e3:.1f} ms)")
    print(f"    its worst relative errors on these sets: t_c {error_t_c:.2g}, t_half "
          f"{error_t_half:.2g}")
    print(f"    speed-up of twitch_features (large batch) over the baseline: "
          f"{mean_base / exact_per_set:,.0f}x")

    p = PAPER_PARAMETERS
    paper_base = []
    for _ in range(5):
        start = time.perf_counter()
        paper_script_features()
        paper_base.append(time.perf_counter() - start)
    paper_exact = []
    for _ in range(2000):
        start = time.perf_counter_ns()
        twitch_features(p.k1, p.k1_star, p.k2, p.k2_star, p.k3, p.p0)
        paper_exact.append((time.perf_counter_ns() - start) * 1e-9)
    print("    at the paper's parameters (tspan [0, 400] ms): baseline "
          f"{min(paper_base) * 1e3:.2f} ms, one scalar twitch_features call "
          f"{statistics.median(paper_exact) * 1e6:.1f} us (speed-up "
          f"{min(paper_base) / statistics.median(paper_exact):,.0f}x, call overhead included)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
