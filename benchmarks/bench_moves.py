"""Benchmark of the spec's ``[mcmc] moves``: steps to convergence and wall time; checks nothing.

Usage (from the repository root)::

    python benchmarks/bench_moves.py                 # the frog times fit and the frog trace fit
    python benchmarks/bench_moves.py --specs fits/frog_tibialis_10C.toml
    python benchmarks/bench_moves.py --specs fits/synthetic_tetanus_cooperative.toml

For each spec, the whole fit (``run_fit``, after a warm-up fit for numba's caches) with every move
set a spec can name (:data:`twitchfit.inputs.spec.MCMC_MOVES`: ``stretch``, emcee's default
``StretchMove``, and ``de_snooker``, ``[(DEMove(), 0.8), (DESnookerMove(), 0.2)]``), taking turns:
the integrated autocorrelation time tau of every varied parameter (steps), the steps to convergence
(the spec's own rule: ``min_tau_multiple`` times tau, tau stable to ``tau_rtol``), whether it
converged, the acceptance fraction and the fit's wall time, with the ratio of steps and of wall time
against the spec's own moves timed in the same run. The spec file is not changed: each fit runs the
spec read from it with ``moves`` replaced.
"""
from __future__ import annotations

import argparse
import os
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from twitchfit.fit.pipeline import run_fit
from twitchfit.inputs.spec import MCMC_MOVES, load_spec

ROOT = Path(__file__).resolve().parents[1]
SPECS = (ROOT / "fits" / "frog_tibialis_10C.toml", ROOT / "fits" / "frog_tibialis_10C_trace.toml")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--specs", nargs="+", default=[str(s) for s in SPECS])
    args = parser.parse_args(argv)
    print(f"load average {os.getloadavg()[0]:.1f}")
    for path in args.specs:
        spec = load_spec(path)
        run_fit(replace(spec, mcmc=replace(spec.mcmc, max_steps=spec.mcmc.check_every)),
                progress=False)  # warm-up
        print(f"{Path(path).name} (its own moves: {spec.mcmc.moves})")
        order = [spec.mcmc.moves] + [name for name in MCMC_MOVES if name != spec.mcmc.moves]
        baseline = None
        for name in order:
            start = time.perf_counter()
            result = run_fit(replace(spec, mcmc=replace(spec.mcmc, moves=name)), progress=False)
            seconds = time.perf_counter() - start
            post = result.posterior
            if baseline is None:
                baseline = (post.n_steps, seconds)
            taus = ", ".join(f"{n} {tau:.0f}" for n, tau in zip(post.names, post.tau))
            print(f"  {name:10s} steps {post.n_steps:6d} ({post.n_steps / baseline[0]:4.2f}x) "
                  f"converged {post.converged!s:5s} status {result.status:13s} "
                  f"acceptance {np.mean(post.acceptance_fraction):.2f}  fit {seconds:6.1f} s "
                  f"({seconds / baseline[1]:4.2f}x)  tau: {taus}")


if __name__ == "__main__":
    main()
