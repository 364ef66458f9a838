"""Why the cooperative model's tetanus mixes badly, and what fixes it: a run, not a test.

Usage (from the repository root)::

    python validation/tetanus_mixing.py                        # the shipped record, both move sets
    python validation/tetanus_mixing.py --record tetanus_only  # the train alone (shipped before)
    python validation/tetanus_mixing.py --moves stretch --steps 10000

The record is the shipped one (``data/make_synthetic_tetanus.py``: a twitch, then 15 stimuli at
100 Hz) or, with ``--record tetanus_only``, the same generator's train alone from 0 ms (the record
shipped before), written to a temporary folder and fitted with the shipped spec
(``fits/synthetic_tetanus_cooperative.toml``). Printed:

- the least-squares stage: estimates, the correlations of the least-squares covariance and the
  Laplace sd of each fitting coordinate (log of every positive parameter) from the curvature of the
  log posterior (:func:`twitchfit.fit.start_ball.posterior_curvature`);
- for each move set, a chain of ``--steps`` steps from the spec's start (its convergence rule
  applied, so it may stop earlier): the integrated autocorrelation time tau of every parameter at
  each check, whether and when it converged, each parameter's 5/50/95 % quantiles beside the
  generator's true value, and the median log posterior of the kept draws (for a posterior near a
  Gaussian in d dimensions it lies about d/2 below the highest; a chain whose draws sit higher has
  not explored the posterior's tails);
- the posterior's ridge: the medians of the other rates, c50 and n_hill in eight bins of k1.

Each chain of 10000 steps costs about 1-3 minutes on this machine (single process).
"""
from __future__ import annotations

import argparse
import importlib.util
import os
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "fits" / "synthetic_tetanus_cooperative.toml"
GENERATOR = ROOT / "data" / "make_synthetic_tetanus.py"


def _generator():
    spec = importlib.util.spec_from_file_location("make_synthetic_tetanus", GENERATOR)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _spec_for(record: str, folder: Path):
    """The shipped spec, fitting the shipped record or the train alone (written into ``folder``)."""
    from twitchfit.inputs.spec import load_spec
    from twitchfit.inputs.traces import write_trace_csv

    if record == "shipped":
        return load_spec(SPEC)
    generator = _generator()
    csv = write_trace_csv(generator.make_trace(twitch=False), folder / f"{generator.NAME}.csv")
    text = SPEC.read_text(encoding="utf-8").replace(
        f"../data/{generator.NAME}.csv", csv.as_posix())
    path = folder / SPEC.name
    path.write_text(text, encoding="utf-8")
    return load_spec(path)


def _truth(names) -> dict:
    generator = _generator()
    truth = dict(generator.PARAMETERS, amplitude=generator.amplitude(),
                 noise_ar1=generator.AR1_COEFFICIENT, noise_sd=generator.INNOVATION_SD,
                 baseline=0.0)
    return {name: truth.get(name) for name in names}


def _least_squares(problem):
    from twitchfit.fit.least_squares import fit_least_squares
    from twitchfit.fit.start_ball import posterior_curvature

    least = fit_least_squares(problem, n_starts=8, seed=1)
    names = problem.varied_names
    print("least squares: " + ", ".join(f"{n} {v:.4g}" for n, v in zip(names, least.values)))
    print("correlations of the least-squares covariance (rows and columns: "
          + " ".join(names) + ")")
    with np.printoptions(precision=2, suppress=True, linewidth=160):
        print(least.correlations)
    covariance = np.linalg.inv(posterior_curvature(problem, least.coordinates))
    print("Laplace sd of each fitting coordinate: " + ", ".join(
        f"{n} {s:.3f}" for n, s in zip(names, np.sqrt(np.diag(covariance)))))
    return least


def _chain(problem, least, settings, truth):
    from twitchfit.fit.sampling import sample_posterior

    begin = time.perf_counter()
    posterior = sample_posterior(problem, least.coordinates, settings, progress=False)
    seconds = time.perf_counter() - begin
    print(f"moves {settings.moves}: {posterior.n_steps} steps, converged {posterior.converged}, "
          f"acceptance {np.mean(posterior.acceptance_fraction):.2f}, {seconds:.0f} s")
    print("  tau at each check (steps): " + " ".join(problem.varied_names))
    for step, taus in posterior.tau_history:
        print(f"  {step:6d} " + " ".join(f"{t:.0f}" for t in taus))
    flat = posterior.flat_samples()
    for index, name in enumerate(posterior.names):
        low, median, high = np.quantile(flat[:, index], [0.05, 0.5, 0.95])
        value = truth[name]
        inside = "" if value is None else (" inside" if low <= value <= high else " OUTSIDE")
        shown = "" if value is None else f"{value:.4g}"
        print(f"  {name:10s} {low:.4g} {median:.4g} {high:.4g}  truth {shown}{inside}")
    log_prob = posterior.log_prob.ravel()
    print(f"  median log posterior of the draws {np.median(log_prob):.1f}, highest "
          f"{np.max(log_prob):.1f} (a Gaussian in {problem.ndim} dimensions: "
          f"{problem.ndim / 2:.1f} below)")
    return flat


def _ridge(names, flat):
    logs = np.log(np.abs(flat))
    k = names.index("k1")
    edges = np.quantile(logs[:, k], np.linspace(0.0, 1.0, 9))
    bins = np.digitize(logs[:, k], edges[1:-1])
    print("  the ridge: medians in eight bins of k1")
    for b in range(8):
        chosen = bins == b
        print("   " + " ".join(f"{name} {np.exp(np.median(logs[chosen, i])):.4g}"
                               for i, name in enumerate(names) if name != "baseline"))


def main(argv=None) -> None:
    from twitchfit.fit.pipeline import build_problem
    from twitchfit.inputs.spec import MCMC_MOVES

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--record", choices=("shipped", "tetanus_only"), default="shipped")
    parser.add_argument("--moves", nargs="+", choices=MCMC_MOVES, default=list(MCMC_MOVES))
    parser.add_argument("--steps", type=int, default=10000)
    args = parser.parse_args(argv)
    print(f"load average {os.getloadavg()[0]:.1f}; record {args.record}")
    with tempfile.TemporaryDirectory() as folder:
        spec = _spec_for(args.record, Path(folder))
        problem = build_problem(spec).problem
        least = _least_squares(problem)
        truth = _truth(problem.varied_names)
        for moves in args.moves:
            settings = replace(spec.mcmc, moves=moves, max_steps=args.steps, progress=False)
            flat = _chain(problem, least, settings, truth)
            _ridge(problem.varied_names, flat)


if __name__ == "__main__":
    main()
