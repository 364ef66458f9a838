"""Benchmark of a recording's posterior at 10 kHz: prints its figures, checks nothing (not a test).

Usage (from the repository root)::

    python benchmarks/bench_recording.py             # white and AR(1) noise, both samplers
    python benchmarks/bench_recording.py --noise ar1 --seed 2

The problem of ``bench_likelihood.py``: a simulated 150 ms window at 10 kHz (1,500 samples), the
linear cascade with onset (2.37 ms), baseline, amplitude and noise sd varied (and ``noise_ar1``
with AR(1) noise), the order k1 >= k2 >= k3, wide priors. After least squares (4 starts, not
timed), the fit's sampler (``sample_posterior`` with the default ``[mcmc]`` settings: 32 walkers,
the stretch move, converged at 50 tau with tau stable to 1 %, checks every 500 steps) is timed to
convergence twice in this run:

(a) emcee's loop, a step at a time (``sampling.COMPILED = False``: the sampler before
    ``fit/compiled_stretch.py``);
(b) the compiled steps (the default): target, converged in under 5 s of sampling;

with the steps, the largest tau, the seconds per posterior sample, the ratio (a)/(b), and whether
both chains are equal bit for bit (they must be: the same random stream and arithmetic). The
numba kernels are compiled in a warm-up run first.
"""
from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np
from bench_likelihood import build

from twitchfit.fit import sampling
from twitchfit.fit.least_squares import fit_least_squares
from twitchfit.inputs.spec import McmcSettings


def timed_posterior(problem, centre, settings, compiled: bool):
    """The fit's posterior with or without the compiled steps, and its seconds."""
    sampling.COMPILED = compiled
    try:
        begin = time.perf_counter()
        posterior = sampling.sample_posterior(problem, centre, settings, progress=False)
        return posterior, time.perf_counter() - begin
    finally:
        sampling.COMPILED = True


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--noise", choices=("white", "ar1"), nargs="+", default=["white", "ar1"])
    parser.add_argument("--seed", type=int, default=1, help="seed of the simulated noise")
    args = parser.parse_args(argv)
    settings = McmcSettings()
    for noise in args.noise:
        problem, _ = build(noise, np.random.default_rng(args.seed))
        least = fit_least_squares(problem, n_starts=4, seed=1)
        warm = McmcSettings(max_steps=20, check_every=10)
        for compiled in (True, False):  # 10 steps can leave a walker unmoved: tau is NaN then
            with np.errstate(divide="ignore", invalid="ignore"):
                timed_posterior(problem, least.coordinates, warm, compiled)
        print(f"{noise} noise, {problem.traces[0].signal.size} samples at 10 kHz, "
              f"{problem.ndim} parameters; load average {os.getloadavg()[0]:.1f}")
        runs = {}
        for label, compiled in (("(a) emcee's loop", False), ("(b) compiled steps", True)):
            posterior, seconds = timed_posterior(problem, least.coordinates, settings, compiled)
            runs[compiled] = (posterior, seconds)
            per_sample = seconds / (posterior.n_steps * settings.nwalkers)
            print(f"  {label:20s}: {seconds:6.2f} s of sampling, {posterior.n_steps} steps, "
                  f"converged {posterior.converged}, max tau {np.max(posterior.tau):.0f}, "
                  f"{per_sample * 1e6:.2f} us per posterior sample")
        (slow, slow_s), (fast, fast_s) = runs[False], runs[True]
        print(f"  ratio (a)/(b) {slow_s / fast_s:.2f}x; chains equal bit for bit: "
              f"{np.array_equal(slow.full_chain, fast.full_chain)}; load average "
              f"{os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
