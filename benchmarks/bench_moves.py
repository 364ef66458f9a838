"""Benchmark of emcee's moves: steps to convergence and wall time; prints, checks nothing.

Usage (from the repository root)::

    python benchmarks/bench_moves.py                 # the frog times fit and the frog trace fit
    python benchmarks/bench_moves.py --specs fits/frog_tibialis_10C.toml

For each spec, the whole fit (``run_fit``, after a warm-up fit for numba's caches) with emcee's
default ``StretchMove`` (twitchfit's default) and with the mixture ``[(DEMove(), 0.8),
(DESnookerMove(), 0.2)]``, taking turns: the integrated autocorrelation time tau of every varied
parameter (steps), the steps to convergence (the spec's own rule: ``min_tau_multiple`` times tau,
tau stable to ``tau_rtol``), whether it converged, the acceptance fraction and the fit's wall time.
It changes nothing: the moves are swapped in this process only.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import emcee
import numpy as np

from twitchfit.fit import sampling
from twitchfit.fit.pipeline import run_fit

ROOT = Path(__file__).resolve().parents[1]
SPECS = (ROOT / "fits" / "frog_tibialis_10C.toml", ROOT / "fits" / "frog_tibialis_10C_trace.toml")
MOVES = {
    "stretch (default)": emcee.moves.StretchMove,
    "DE 0.8 + snooker 0.2": lambda: [(emcee.moves.DEMove(), 0.8),
                                     (emcee.moves.DESnookerMove(), 0.2)],
}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--specs", nargs="+", default=[str(s) for s in SPECS])
    args = parser.parse_args(argv)
    default = sampling.MOVES
    for spec in args.specs:
        run_fit(spec, progress=False)  # warm-up
        print(Path(spec).name)
        for label, moves in MOVES.items():
            sampling.MOVES = moves
            try:
                start = time.perf_counter()
                result = run_fit(spec, progress=False)
                seconds = time.perf_counter() - start
            finally:
                sampling.MOVES = default
            post = result.posterior
            taus = ", ".join(f"{name} {tau:.0f}" for name, tau in zip(post.names, post.tau))
            print(f"  {label:22s} steps {post.n_steps:6d} converged {post.converged!s:5s} "
                  f"acceptance {np.mean(post.acceptance_fraction):.2f}  fit {seconds:5.1f} s  "
                  f"tau: {taus}")


if __name__ == "__main__":
    main()
