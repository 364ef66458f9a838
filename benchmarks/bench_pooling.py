"""Benchmark of partial pooling's parameterisation and emcee's moves on the shipped pooled fit:
tau, ESS, steps, acceptance, wall time; checks nothing.

Usage (from the repository root)::

    python benchmarks/bench_pooling.py --parameterisation centred --moves stretch
    python benchmarks/bench_pooling.py --parameterisation non_centred --moves DE+snooker

The whole fit (``run_fit``) of ``fits/frog_tibialis_pooled.toml`` with ``[pooling]
parameterisation`` set as asked (a copy of the spec in a temporary folder) and emcee's moves:
``stretch`` (twitchfit's default) or ``de_snooker`` (the spec key ``[mcmc] moves``, replaced in
the loaded spec). Prints the steps, whether the spec's rule
(``min_tau_multiple`` autocorrelation times and a settled estimate) held, the mean acceptance, tau
and ESS (``nwalkers (steps - burn) / tau``) of every varied parameter, the sampling and wall time,
and tau at every check. One combination per run (each is up to ``max_steps`` = 40000 steps, about
3 minutes on a loaded 2-core machine); ``--max-steps`` shortens it.
"""
from __future__ import annotations

import argparse
import json
import os
import tempfile
from pathlib import Path

import numpy as np
from bench_sampler import fit_with  # this folder: the spec's moves replaced the same way

from twitchfit.fit import sampling
from twitchfit.fit.moves import MOVE_SETS

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "fits" / "frog_tibialis_pooled.toml"


def spec_copy(folder: Path, parameterisation: str, max_steps: int | None,
              spec: Path = SPEC) -> Path:
    """The pooled spec with the given parameterisation (and max_steps), data paths absolute."""
    text = spec.read_text(encoding="utf-8").replace("../data/", f"{ROOT / 'data'}/")
    lines = [line for line in text.splitlines() if not line.startswith("parameterisation")]
    text = "\n".join(lines) + "\n"
    text = text.replace("[pooling]\n", f'[pooling]\nparameterisation = "{parameterisation}"\n')
    if max_steps is not None:
        text = "\n".join(f"max_steps = {max_steps}" if line.startswith("max_steps") else line
                         for line in text.splitlines()) + "\n"
    path = folder / "pooled.toml"
    path.write_text(text, encoding="utf-8")
    return path


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--parameterisation", choices=("centred", "non_centred"),
                        default="centred")
    parser.add_argument("--moves", choices=tuple(MOVE_SETS), default="stretch")
    parser.add_argument("--max-steps", type=int, default=None)
    parser.add_argument("--json", type=Path, default=None, help="also write the numbers here")
    args = parser.parse_args(argv)
    print(f"load average {os.getloadavg()[0]:.1f}; {args.parameterisation}, {args.moves}")
    with tempfile.TemporaryDirectory() as folder:
        path = spec_copy(Path(folder), args.parameterisation, args.max_steps)
        wall, result = fit_with(path, sampling.START, args.moves)
    post = result.posterior
    acceptance = float(np.mean(post.acceptance_fraction))
    print(f"status {result.status}; steps {post.n_steps}; converged {post.converged}; "
          f"acceptance {acceptance:.3f}; max tau {np.max(post.tau):.0f}; min ESS "
          f"{np.min(post.ess):.0f}; sampling {result.timings['sampling_s']:.0f} s; wall "
          f"{wall:.0f} s")
    for name, tau, ess in zip(post.names, post.tau, post.ess):
        print(f"  {name:20s} tau {tau:8.1f}  ESS {ess:8.0f}")
    print("max tau at each check: " + ", ".join(f"{step}: {max(taus):.0f}"
                                                for step, taus in post.tau_history))
    if args.json is not None:
        args.json.write_text(json.dumps({
            "parameterisation": args.parameterisation, "moves": args.moves,
            "status": result.status, "steps": post.n_steps, "converged": post.converged,
            "acceptance": acceptance, "sampling_s": result.timings["sampling_s"], "wall_s": wall,
            "tau": dict(zip(post.names, map(float, post.tau))),
            "ess": dict(zip(post.names, map(float, post.ess))),
            "load": os.getloadavg()[0]}, indent=1), encoding="utf-8")


if __name__ == "__main__":
    main()
