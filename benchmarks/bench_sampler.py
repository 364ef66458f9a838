"""Benchmark of the sampler's start and moves: tau, steps to convergence, wall time; checks nothing.

Usage (from the repository root)::

    python benchmarks/bench_sampler.py                 # the three frog specs, about 3-5 minutes
    python benchmarks/bench_sampler.py --specs fits/frog_tibialis_10C.toml

For each spec, the whole fit (``run_fit``, after a warm-up fit for numba's caches) with each
combination of

- the walkers' start: ``ball``, the small ball around the least-squares optimum
  (:func:`twitchfit.fit.sampling.initial_ball`, the start before), or ``gaussian``, drawn from the
  Gaussian approximation of the posterior at the optimum (:mod:`twitchfit.fit.start_ball`);
- emcee's moves, the spec key ``[mcmc] moves``: ``stretch`` (``StretchMove``, twitchfit's
  default) or ``de_snooker`` (``[(DEMove(), 0.8), (DESnookerMove(), 0.2)]``),

taking turns: the integrated autocorrelation time tau of every varied parameter (steps), the steps
to convergence by the spec's own rule, whether it converged, the acceptance fraction, the sampling
time, the wall time of ``run_fit`` and the cost per posterior sample (sampling time over steps
times walkers). The first combination, ``ball`` with ``stretch``, is the baseline of the ratios.
Only this process is changed (``sampling.START``, and the moves of the spec read from the file).
"""
from __future__ import annotations

import argparse
import os
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from twitchfit.fit import sampling
from twitchfit.fit.pipeline import run_fit
from twitchfit.inputs.spec import load_spec

ROOT = Path(__file__).resolve().parents[1]
SPECS = tuple(ROOT / "fits" / name for name in ("frog_tibialis_10C.toml",
                                                "frog_tibialis_10C_trace.toml",
                                                "frog_tibialis_10C_trace_ar1.toml"))
COMBINATIONS = (("ball", "stretch"), ("gaussian", "stretch"), ("ball", "de_snooker"),
                ("gaussian", "de_snooker"))


def fit_with(spec, start: str, moves: str):
    """``run_fit(spec)`` with the given start and moves; (wall seconds, FitResult)."""
    default = sampling.START
    sampling.START = start
    checked = load_spec(spec)
    checked = replace(checked, mcmc=replace(checked.mcmc, moves=moves))
    try:
        begin = time.perf_counter()
        result = run_fit(checked, progress=False)
        return time.perf_counter() - begin, result
    finally:
        sampling.START = default


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--specs", nargs="+", default=[str(s) for s in SPECS])
    parser.add_argument("--combinations", nargs="+", default=None,
                        help="start:moves pairs, e.g. ball:stretch gaussian:de_snooker")
    args = parser.parse_args(argv)
    combinations = (COMBINATIONS if args.combinations is None
                    else [tuple(c.split(":")) for c in args.combinations])
    print(f"load average {os.getloadavg()[0]:.1f}")
    for spec in args.specs:
        run_fit(spec, progress=False)  # warm-up
        print(Path(spec).name)
        baseline = None
        for start, moves in combinations:
            seconds, result = fit_with(spec, start, moves)
            post = result.posterior
            sampling_s = result.timings["sampling_s"]
            per_sample = sampling_s / (post.n_steps * post.samples.shape[1]) * 1e6
            if baseline is None:
                baseline = (post.n_steps, seconds)
            taus = ", ".join(f"{name} {tau:.0f}" for name, tau in zip(post.names, post.tau))
            print(f"  {start:8s} {moves:10s} steps {post.n_steps:6d} "
                  f"({baseline[0] / post.n_steps:4.2f}x fewer) converged {post.converged!s:5s} "
                  f"acceptance {np.mean(post.acceptance_fraction):.2f}  "
                  f"sampling {sampling_s:5.2f} s "
                  f"({per_sample:5.1f} us/sample)  fit {seconds:5.2f} s "
                  f"({baseline[1] / seconds:4.2f}x)  tau: {taus}")


if __name__ == "__main__":
    main()
