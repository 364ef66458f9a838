"""Is a synthetic twitch attributed to the model that made it (issue 12)?

For every model in ``--models`` (default: every registered model): its "truth" is its own
least-squares fit to the shipped trace with correlated noise (``data/synthetic_frog_tibialis_10C_ar1
.csv``: the paper's twitch at 2 kHz, 50 ms before the stimulus, peak 1.0), so every model makes a
twitch of the same scale and timing as it best can. For each seed, a synthetic trace is that
model's noise-free twitch plus stationary AR(1) noise like the shipped file's (lag-1 coefficient
0.9 per sample, innovation sd 0.004359: marginal sd 0.01), on the same time grid. Every trace is
fitted with every model (noise = "ar1", least squares then emcee), and the fits are ranked by
PSIS-LOO with :func:`twitchfit.results.compare.compare_results`. The goal: the generating model
ranks first in at least 9 of 10 seeds.

A model's spec comes from ``fits/``: ``biomimetic`` uses ``fits/frog_tibialis_10C_trace_ar1.toml``,
any other the first ``fits/*.toml`` that names it and fits a trace; ``fuglevand_test`` (the test
model of ``tests/test_model_interface.py``, registered with ``--test-model``) gets that spec with
its two parameters. The spec's sampler settings are replaced by ``--nwalkers`` and ``--max-steps``
(a comparison need not wait for the spec's convergence rule; the status of every fit is recorded).
Run, for instance::

    python validation/model_attribution.py --test-model --seeds 10
    python validation/model_attribution.py --models biomimetic fuglevand_test --test-model \\
        --seeds 3 --out validation/model_attribution_results/biomimetic_fuglevand_3seeds

Writes ``<out>.csv`` (one row per generating model, seed and fitted model: rank, elpd_loo and its
se, elpd_diff and its se, Pareto k > 0.7 count, AIC, BIC, status) and ``<out>.md`` (per generating
model: how often it ranks first by LOO, by AIC and by BIC).
"""
from __future__ import annotations

import argparse
import csv
import re
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "data" / "synthetic_frog_tibialis_10C_ar1.csv"
CASCADE_SPEC = ROOT / "fits" / "frog_tibialis_10C_trace_ar1.toml"
#: The shipped file's noise (data/make_synthetic_trace.py): AR(1), coefficient and innovation sd.
NOISE_AR1, NOISE_SD = 0.9, 0.004359
#: The Fuglevand test model's parameters, in place of the cascade's rates and amplitude.
FUGLEVAND_PARAMETERS = '''
[parameters.contraction_time]
value = 30.0
min = 1.0
max = 500.0
prior = { dist = "loguniform", lower = 1.0, upper = 500.0 }

[parameters.peak_force]
value = 0.5
min = 0.01
max = 10.0
prior = { dist = "loguniform", lower = 0.01, upper = 10.0 }

'''
FIELDS = ("generator", "seed", "fitted", "rank", "elpd_loo", "elpd_loo_se", "elpd_diff",
          "elpd_diff_se", "p_loo", "n_pareto_k_high", "aic", "bic", "status")


def register_test_model() -> None:
    """Register the Fuglevand model of tests/test_model_interface.py (``fuglevand_test``)."""
    sys.path.insert(0, str(ROOT / "tests"))
    from test_model_interface import Fuglevand
    from twitchfit.model.registry import model_names, register_model

    if Fuglevand.name not in model_names():
        register_model(Fuglevand())


def template(model: str) -> str:
    """A trace spec of ``model`` (see the module docstring), its trace path still the shipped
    one's."""
    cascade = CASCADE_SPEC.read_text(encoding="utf-8")
    if model == "biomimetic":
        return cascade
    if model == "fuglevand_test":
        head, _, rest = cascade.partition("[parameters.k1]")
        nuisance = rest[rest.index("[parameters.baseline]"):rest.index("[constraints]")]
        settings = rest[rest.index("[least_squares]"):]
        return (head.replace('model = "biomimetic"', 'model = "fuglevand_test"')
                + FUGLEVAND_PARAMETERS.lstrip() + nuisance + settings)
    for path in sorted((ROOT / "fits").glob("*.toml")):
        text = path.read_text(encoding="utf-8")
        if re.search(rf'^model = "{re.escape(model)}"', text, re.M) and 'kind = "trace"' in text:
            return text
    raise SystemExit(f"model_attribution: no trace spec of model {model!r} in fits/; add one")


def spec_text(model: str, name: str, trace: Path, nwalkers: int, max_steps: int) -> str:
    """``model``'s spec on ``trace``: AR(1) noise, few least-squares starts, the given sampler."""
    text = template(model)
    text = re.sub(r'^name = ".*"$', f'name = "{name}"', text, count=1, flags=re.M)
    text = re.sub(r'^path = ".*"$', f'path = "{trace.as_posix()}"', text, count=1, flags=re.M)
    text = re.sub(r'^noise = ".*"$', 'noise = "ar1"', text, flags=re.M)
    text = re.sub(r"^n_starts = \d+$", "n_starts = 3", text, flags=re.M)
    text = text[:text.index("[mcmc]")]
    return text + (f"[mcmc]\nnwalkers = {nwalkers}\nmax_steps = {max_steps}\nseed = 1234\n"
                   f"check_every = {min(500, max_steps)}\nprogress = false\n")


def read_grid(path: Path):
    """Time (ms), force and stimulus columns of a trace CSV."""
    table = np.genfromtxt(path, delimiter=",", names=True)
    return table["time_ms"], table["force"], table["stimulus"].astype(int)


def truth(model: str, work: Path) -> tuple:
    """``model``'s least-squares fit to the shipped trace: the model object and its full
    parameter values."""
    from twitchfit.fit.least_squares import fit_least_squares
    from twitchfit.fit.pipeline import build_problem
    from twitchfit.inputs.spec import load_spec

    spec = work / f"truth_{model}.toml"
    spec.write_text(spec_text(model, f"truth_{model}", SHIPPED, 16, 100), encoding="utf-8")
    problem = build_problem(load_spec(spec)).problem
    least = fit_least_squares(problem, n_starts=8, seed=1)
    return problem.model, problem.full_parameters(least.values[None, :])


def synthetic_trace(model, values, seed: int, path: Path) -> Path:
    """The model's twitch at ``values`` on the shipped grid plus AR(1) noise (``seed``)."""
    from twitchfit.fit.noise import simulate_ar1

    time_ms, _, stimulus = read_grid(SHIPPED)
    t = time_ms - time_ms[np.flatnonzero(stimulus)[0]]
    onset = np.atleast_1d(values["onset"]).astype(float)
    shape = model.shape_matrix(t, values, onset)[0]
    clean = np.where(t >= onset[0], np.nan_to_num(shape), 0.0) * float(
        np.atleast_1d(model.gain(values))[0] * np.atleast_1d(values.get("scale", 1.0))[0])
    noise = simulate_ar1(np.random.default_rng(seed).standard_normal(t.size), NOISE_SD,
                         NOISE_AR1)[0]
    rows = "\n".join(f"{a:g},{b:.9f},{c}" for a, b, c in zip(time_ms, clean + noise, stimulus))
    path.write_text("time_ms,force,stimulus\n" + rows + "\n", encoding="utf-8")
    return path


def run(models, seeds, first_seed, nwalkers, max_steps, work: Path) -> list[dict]:
    import twitchfit
    from twitchfit.results.compare import compare_results
    from twitchfit.results.folder import write_result

    truths = {model: truth(model, work) for model in models}
    rows = []
    for generator in models:
        model, values = truths[generator]
        for seed in range(first_seed, first_seed + seeds):
            trace = synthetic_trace(model, values, seed, work / f"{generator}_{seed}.csv")
            folders = []
            for fitted in models:
                spec = work / f"{generator}_{seed}_{fitted}.toml"
                spec.write_text(spec_text(fitted, f"{generator}_{seed}_by_{fitted}", trace,
                                          nwalkers, max_steps), encoding="utf-8")
                result = twitchfit.run_fit(str(spec), progress=False)
                folders.append(write_result(result, work / f"{generator}_{seed}", figures=False))
            comparison = compare_results(folders)
            for row in comparison.rows:
                fitted = next(model for model in models if row.name.endswith(f"_by_{model}"))
                rows.append({"generator": generator, "seed": seed, "fitted": fitted,
                             **{key: getattr(row, key) for key in FIELDS[3:]}})
            best = comparison.rows[0]
            print(f"{generator} seed {seed}: first {best.name} "
                  f"(next by {comparison.rows[1].elpd_diff:.2f} +- "
                  f"{comparison.rows[1].elpd_diff_se:.2f})", flush=True)
    return rows


def tabulate(rows, models, seeds: int) -> str:
    """Per generating model: how often it ranks first by LOO, AIC and BIC."""
    lines = ["| generating model | seeds | first by LOO | first by AIC | first by BIC | "
             "median elpd_diff of the runner-up (se) |", "|---|---|---|---|---|---|"]
    for generator in models:
        mine = [row for row in rows if row["generator"] == generator]
        by_seed = {}
        for row in mine:
            by_seed.setdefault(row["seed"], []).append(row)
        loo = sum(1 for group in by_seed.values()
                  if min(group, key=lambda row: row["rank"])["fitted"] == generator)
        aic = sum(1 for group in by_seed.values()
                  if min(group, key=lambda row: row["aic"])["fitted"] == generator)
        bic = sum(1 for group in by_seed.values()
                  if min(group, key=lambda row: row["bic"])["fitted"] == generator)
        runner = [next(row for row in group if row["rank"] == 2) for group in by_seed.values()]
        diff = np.median([row["elpd_diff"] for row in runner])
        se = np.median([row["elpd_diff_se"] for row in runner])
        lines.append(f"| {generator} | {len(by_seed)} | {loo} | {aic} | {bic} | "
                     f"{diff:.2f} ({se:.2f}) |")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--models", nargs="+", help="model names (default: every registered)")
    parser.add_argument("--test-model", action="store_true",
                        help="register the Fuglevand model of tests/test_model_interface.py")
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--first-seed", type=int, default=1)
    parser.add_argument("--nwalkers", type=int, default=24)
    parser.add_argument("--max-steps", type=int, default=3000)
    parser.add_argument("--out", default=str(ROOT / "validation" / "model_attribution_results"
                                             / "attribution"),
                        help="output path without suffix (.csv and .md are written)")
    args = parser.parse_args(argv)
    if args.test_model:
        register_test_model()
    from twitchfit.model.registry import model_names

    models = args.models or list(model_names())
    if len(models) < 2:
        parser.error(f"needs at least two models, got {models}")
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as work:
        rows = run(models, args.seeds, args.first_seed, args.nwalkers, args.max_steps, Path(work))
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with open(out.with_suffix(".csv"), "w", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, FIELDS)
        writer.writeheader()
        writer.writerows(rows)
    table = tabulate(rows, models, args.seeds)
    statuses = sorted({row["status"] for row in rows})
    out.with_suffix(".md").write_text(
        f"# Model attribution by PSIS-LOO\n\n`python validation/model_attribution.py "
        f"{' '.join(argv if argv is not None else sys.argv[1:])}`\n\n"
        f"Models {', '.join(models)}; seeds {args.first_seed}-{args.first_seed + args.seeds - 1}; "
        f"AR(1) noise phi {NOISE_AR1}, innovation sd {NOISE_SD}; {args.nwalkers} walkers, "
        f"{args.max_steps} steps at most (fit statuses: {', '.join(statuses)}); "
        f"{time.perf_counter() - start:.0f} s.\n\n{table}\n", encoding="utf-8")
    print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
