"""Benchmark of the fitting pipeline: prints its figures, checks nothing (not a test).

Usage (from the repository root)::

    python benchmarks/bench_fit.py            # all three figures
    python benchmarks/bench_fit.py --quick    # skip the all-specs batch

Figures, all measured in this run:

(a) the frog 10 °C fit (fits/frog_tibialis_10C.toml): least squares and a converged posterior
    together, seconds (target: under 10 s on a 2-core machine). Numba's JIT is warmed up first.
(b) the 20 specs of the batch issue 11 timed (:data:`ISSUE_BATCH`) fitted and written (figures,
    NetCDF) with ``--jobs 2``, seconds (target: under 30 s); (b1) the same with each fit's
    ``report.html`` (``twitchfit fit``'s default since it draws them); (b2) every spec in fits/
    without reports (target: under 3 minutes).
(c) cost per posterior sample of twitchfit's sampler against lmfit's built-in ``Minimizer.emcee``
    driving a ``solve_ivp`` residual on the same spec (RK45 at ode45's default tolerances, features
    read off a 0.1 ms grid: what a port of the paper's MATLAB script would do), extrapolated from a
    short run of the baseline; and the ratio (target: at least 100x).
(c2) the same against ``Minimizer.emcee`` driving a NumPy closed-form residual (the force on a
    0.1 ms grid, features read off it: what a user with the closed form writes; target: at least
    60x).
(c3) (c2) measured in turns, 7 rounds of each (twitchfit: 300 steps of the fit's sampler on the
    frog problem, without the fit's convergence checks; lmfit: :data:`BASELINE_STEPS` steps),
    medians: the ratio holds when the load changes.
(d) the frog fit without and with the chain checkpoint.
(e) writing the frog fit's result folder (``write_result``: figures, ``predictive.csv``,
    ``posterior.nc``, ``summary.json``) with every chain step drawn in ``chains.png`` (before
    :data:`twitchfit.plots.CHAIN_POINTS`) and now, best of 2 interleaved runs, and the ratio.
(f) with ``--before SRC`` only (and then alone): the frog fit against another checkout's ``src``,
    in a fresh interpreter per run, the checkouts in turns (``--rounds``, medians): ``run_fit``
    after a warm-up fit (least squares and posterior, what (a) times), and ``twitchfit fit --out``
    as a user runs it (wall time of the whole command: start-up, imports, the fit, the result
    folder with its figures).
"""
from __future__ import annotations

import argparse
import contextlib
import glob
import io
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
FROG = ROOT / "fits" / "frog_tibialis_10C.toml"


def frog_fit_seconds() -> tuple[float, object]:
    from twitchfit.fit.pipeline import run_fit

    run_fit(FROG, progress=False)  # warm-up: numba JIT caches, imports
    start = time.perf_counter()
    result = run_fit(FROG, progress=False)
    return time.perf_counter() - start, result


def checkpoint_overhead(repeats: int = 3) -> tuple[float, float]:
    """Best of ``repeats`` frog fits without and with the chain checkpoint, seconds (interleaved
    runs)."""
    from twitchfit.fit.pipeline import run_fit

    plain, checkpointed = [], []
    for _ in range(repeats):
        start = time.perf_counter()
        run_fit(FROG, progress=False)
        plain.append(time.perf_counter() - start)
        with tempfile.TemporaryDirectory() as folder:
            start = time.perf_counter()
            run_fit(FROG, progress=False, checkpoint_dir=folder)
            checkpointed.append(time.perf_counter() - start)
    return min(plain), min(checkpointed)


def write_seconds(result, repeats: int = 2) -> tuple[float, float]:
    """Best of ``repeats`` interleaved ``write_result`` calls with every chain step drawn and with
    :data:`twitchfit.plots.CHAIN_POINTS`, seconds."""
    import twitchfit.plots as plots
    from twitchfit.results.folder import write_result

    points = plots.CHAIN_POINTS
    every, now = [], []
    for _ in range(repeats):
        for store, value in ((every, 10**9), (now, points)):
            plots.CHAIN_POINTS = value
            with tempfile.TemporaryDirectory() as folder:
                start = time.perf_counter()
                write_result(result, folder)
                store.append(time.perf_counter() - start)
    plots.CHAIN_POINTS = points
    return min(every), min(now)


#: The 20 specs of the batch issue 11 timed (``fits/`` when it was filed): the two frog specs and
#: the 18 Table 1 rows; the specs added since (AR(1) trace, temperature, pooling, tetanus) are in
#: (b2).
ISSUE_BATCH = ("frog_tibialis_10C.toml", "frog_tibialis_10C_trace.toml", "table1_*.toml")


def all_specs_seconds(jobs: int, patterns=("*.toml",), report=False) -> tuple[float, list]:
    """``run_batch`` of the specs in ``fits/`` matching ``patterns`` into a temporary folder (every
    result folder written; with ``report`` each with its ``report.html``, as ``twitchfit fit``
    writes it by default), seconds."""
    from twitchfit.fit.batch import run_batch

    specs = sorted({path for pattern in patterns
                    for path in glob.glob(str(ROOT / "fits" / pattern))})
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        items = run_batch(specs, out, jobs=jobs, progress=False, report=report)
        return time.perf_counter() - start, items


def _frog_lmfit_parameters():
    """The frog spec's targets, spreads and lmfit Parameters of its four varied parameters."""
    import lmfit

    from twitchfit.inputs.spec import load_spec

    spec = load_spec(FROG)
    target = spec.features_targets[0]
    data = np.array([target.t_c, target.t_half, target.f_peak])
    spread = np.array([target.t_c_sd, target.t_half_sd, target.f_peak_sd])
    params = lmfit.Parameters()
    for name in ("k1", "k2", "k3", "amplitude"):
        p = spec.parameters[name]
        params.add(name, value=p.value, min=p.min, max=p.max)
    return data, spread, params


def _lmfit_emcee_seconds_per_sample(residual, params, n_steps: int, nwalkers: int) -> float:
    """Seconds per posterior sample of ``lmfit.Minimizer(residual, params).emcee``."""
    import lmfit

    minimizer = lmfit.Minimizer(residual, params)
    start = time.perf_counter()
    with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()):
        # lmfit warns (and prints) that a short chain is short: it is
        warnings.simplefilter("ignore")
        minimizer.emcee(steps=n_steps, nwalkers=nwalkers, burn=0, thin=1, progress=False, seed=1234)
    return (time.perf_counter() - start) / (n_steps * nwalkers)


def lmfit_baseline_seconds_per_sample(n_steps: int = 6, nwalkers: int = 32) -> float:
    """lmfit Minimizer.emcee with a solve_ivp residual on the frog spec: seconds per posterior
    sample."""
    from twitchfit.model.reference import features_from_grid

    data, spread, params = _frog_lmfit_parameters()

    def residual(values):
        v = values.valuesdict()
        t_c, t_half, f_peak = features_from_grid(v["k1"], v["amplitude"], v["k2"], 1.0, v["k3"],
                                                 1.0)
        return (np.array([t_c, t_half, f_peak]) - data) / spread

    return _lmfit_emcee_seconds_per_sample(residual, params, n_steps, nwalkers)


#: Steps of each run of the NumPy lmfit baseline: lmfit's set-up and result processing are about
#: 2 ms a run, so a 3-step run costs twice the 40-step run's 57 us a sample (idle, 2026-12-25) and
#: a 40-step run is within 5 % of a 100-step one.
BASELINE_STEPS = 40


def lmfit_numpy_baseline_seconds_per_sample(n_steps: int = BASELINE_STEPS,
                                            nwalkers: int = 32) -> float:
    """lmfit Minimizer.emcee with a NumPy closed-form residual on the frog spec: seconds per
    posterior sample.

    The residual is what a user writes with the closed form at hand: the force as a sum of three
    exponentials on a 0.1 ms grid over 0-400 ms, t_c at its largest sample, t_half where it
    falls below half the peak (linear interpolation between the two samples around it).
    """
    data, spread, params = _frog_lmfit_parameters()
    time_ms = np.arange(0.0, 400.0, 0.1)

    def residual(values):
        v = values.valuesdict()
        k1, k2, k3 = v["k1"], v["k2"], v["k3"]
        force = v["amplitude"] * (np.exp(-k1 * time_ms) / ((k2 - k1) * (k3 - k1))
                                  + np.exp(-k2 * time_ms) / ((k1 - k2) * (k3 - k2))
                                  + np.exp(-k3 * time_ms) / ((k1 - k3) * (k2 - k3)))
        peak = int(np.argmax(force))
        below = peak + int(np.argmax(force[peak:] <= 0.5 * force[peak]))
        f0, f1 = force[below - 1], force[below]
        t_half_point = time_ms[below - 1] + 0.1 * (f0 - 0.5 * force[peak]) / (f0 - f1)
        model = np.array([time_ms[peak], t_half_point - time_ms[peak], force[peak]])
        return (model - data) / spread

    return _lmfit_emcee_seconds_per_sample(residual, params, n_steps, nwalkers)


def interleaved_per_sample(rounds: int = 7, our_steps: int = 300) -> tuple[float, float]:
    """Seconds per posterior sample of twitchfit's sampler and of the NumPy lmfit baseline,
    measured in turns (``rounds`` rounds; medians), so that a change of the machine's load
    affects both alike.

    twitchfit's figure is the fit's sampler (:func:`twitchfit.fit.sampling.advance`: the
    default ``[mcmc] moves``, compiled steps where the problem allows, as here) on the frog
    problem, ``our_steps`` steps of 32 walkers from the least-squares optimum's ball: the
    sampling of the fit without its convergence checks.
    """
    from twitchfit.fit.least_squares import fit_least_squares
    from twitchfit.fit.moves import make_moves
    from twitchfit.fit.pipeline import build_problem
    from twitchfit.fit.sampling import EnsembleSampler, advance, initial_ball
    from twitchfit.inputs.spec import McmcSettings, load_spec

    problem = build_problem(load_spec(FROG)).problem
    least = fit_least_squares(problem, n_starts=2, seed=1)
    start, _ = initial_ball(problem, least.coordinates, 32, np.random.default_rng(1))
    ours, theirs = [], []
    for _ in range(rounds):
        sampler = EnsembleSampler(32, problem.ndim, problem.log_posterior, vectorize=True,
                                  moves=make_moves(McmcSettings().moves))
        begin = time.perf_counter()
        for _ in advance(sampler, problem, start, our_steps, check_every=500):
            pass  # the fit's own steps: compiled for this problem (fit/compiled_stretch.py)
        ours.append((time.perf_counter() - begin) / (our_steps * 32))
        theirs.append(lmfit_numpy_baseline_seconds_per_sample())
    return float(np.median(ours)), float(np.median(theirs))


_FIT_CHILD = r"""
import json, sys, time
from twitchfit.fit.pipeline import run_fit
run_fit(sys.argv[1], progress=False)
begin = time.perf_counter()
result = run_fit(sys.argv[1], progress=False)
print(json.dumps({"fit_s": time.perf_counter() - begin, "steps": result.posterior.n_steps,
                  "sampling_s": result.timings["sampling_s"]}))
"""


def _fit_and_command(src: str) -> dict:
    """One round of (f) for the checkout ``src``: the in-process fit, then the command."""
    import os
    import subprocess

    from checkouts import run_child

    figures = run_child(src, _FIT_CHILD, FROG, MPLBACKEND="Agg")
    environment = dict(os.environ, PYTHONPATH=src, MPLBACKEND="Agg")
    with tempfile.TemporaryDirectory() as out:
        begin = time.perf_counter()
        subprocess.run([sys.executable, "-m", "twitchfit", "fit", str(FROG), "--out", out],
                       env=environment, capture_output=True, check=True)
        figures["command_s"] = time.perf_counter() - begin
    return figures


def against_checkout(before: str, rounds: int) -> dict:
    """(f): medians over ``rounds`` of the in-process fit and of ``twitchfit fit --out`` with
    this checkout's ``src`` and ``before``, taking turns; seconds."""
    from checkouts import in_turns

    results = in_turns({"before": before, "now": str(ROOT / "src")}, rounds, _fit_and_command)
    return {name: {**{key: float(np.median([row[key] for row in rows]))
                      for key in ("fit_s", "sampling_s", "command_s")},
                   "steps": sorted({row["steps"] for row in rows})}
            for name, rows in results.items()}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="skip the all-specs batch")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--before", help="src folder of another checkout: figure (f) alone")
    parser.add_argument("--rounds", type=int, default=3, help="rounds of (f)")
    args = parser.parse_args(argv)
    if args.before:
        import os

        print(f"load average {os.getloadavg()[0]:.1f}")
        figures = against_checkout(args.before, args.rounds)
        for name, row in figures.items():
            print(f"(f) {name:6s}: frog fit in-process {row['fit_s']:.2f} s (posterior "
                  f"{row['sampling_s']:.2f} s, steps {row['steps']}); twitchfit fit --out "
                  f"{row['command_s']:.2f} s")
        before, now = figures["before"], figures["now"]
        print(f"(f) ratio before/now: in-process {before['fit_s'] / now['fit_s']:.2f}x, "
              f"posterior {before['sampling_s'] / now['sampling_s']:.2f}x, the command "
              f"{before['command_s'] / now['command_s']:.2f}x; load average "
              f"{os.getloadavg()[0]:.1f}")
        return 0

    seconds, result = frog_fit_seconds()
    post = result.posterior
    n_samples = post.n_steps * post.samples.shape[1]
    ours = result.timings["sampling_s"] / n_samples
    print(f"(a) frog 10 C fit: {seconds:.2f} s (least squares "
          f"{result.timings['least_squares_s']:.2f} s, posterior "
          f"{result.timings['sampling_s']:.2f} s, {post.n_steps} steps, converged "
          f"{post.converged}); target < 10 s")
    if not args.quick:
        for label, patterns, report, target in (
                ("(b) the issue's", ISSUE_BATCH, False, "30 s (issue 11)"),
                ("(b1) with reports, the issue's", ISSUE_BATCH, True, "30 s (issue 11)"),
                ("(b2) all", ("*.toml",), False, "180 s")):
            batch_seconds, items = all_specs_seconds(args.jobs, patterns, report)
            statuses = {}
            for item in items:
                statuses[item.status] = statuses.get(item.status, 0) + 1
            print(f"{label} {len(items)} specs in fits/, --jobs {args.jobs}: "
                  f"{batch_seconds:.1f} s ({statuses}); target < {target}")
    baseline = lmfit_baseline_seconds_per_sample()
    print(f"(c) per posterior sample: twitchfit {ours * 1e6:.1f} us, lmfit Minimizer.emcee + "
          f"solve_ivp {baseline * 1e6:.0f} us; speed-up {baseline / ours:.0f}x; target >= 100x")
    numpy_baseline = lmfit_numpy_baseline_seconds_per_sample()
    print(f"(c2) per posterior sample: twitchfit {ours * 1e6:.1f} us, lmfit Minimizer.emcee + "
          f"NumPy closed form {numpy_baseline * 1e6:.0f} us; speed-up "
          f"{numpy_baseline / ours:.0f}x; target >= 60x")
    ours_turns, numpy_turns = interleaved_per_sample()
    print(f"(c3) per posterior sample, in turns: twitchfit's sampler {ours_turns * 1e6:.1f} us, "
          f"lmfit Minimizer.emcee + NumPy closed form {numpy_turns * 1e6:.0f} us; speed-up "
          f"{numpy_turns / ours_turns:.0f}x; target >= 60x")
    plain, checkpointed = checkpoint_overhead()
    print(f"(d) frog fit without / with the chain checkpoint (fit --out): {plain:.2f} s / "
          f"{checkpointed:.2f} s, ratio {checkpointed / plain:.3f}")
    every, now = write_seconds(result)
    print(f"(e) writing the frog fit's result folder: {every:.2f} s with every chain step drawn, "
          f"{now:.2f} s now, ratio {every / now:.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
