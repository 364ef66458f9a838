"""Is a synthetic twitch attributed to the model that made it (issue 12)?

The candidates: ``biomimetic`` (the paper's cascade), ``chain_4`` (a chain with n != 3: ``chain_3``
*is* the cascade's shape, identical elpd, so it cannot be told apart and is left out;
``chain_3_vs_biomimetic.md``), ``two_component``, ``cooperative``, ``ding2003``, ``raikova`` and
``fuglevand``. Each model's truth (:data:`TRUTHS`) is a twitch of the frog's timing (contraction
time 33-78 ms) that shows the model's own physiology:

- biomimetic: the paper's frog tibialis rates at 10 degC (k1 0.1578, k2 0.0628, k3 0.0172 1/ms);
- chain_4: four comparable rates (0.12, 0.1, 0.08, 0.03 1/ms): a rise that starts as t^3, more
  sigmoid than the cascade's t^2 (force at t_c/4 is 0.16 of the peak, the cascade's 0.34);
- two_component: the cascade's calcium stages with a fast (k3 0.03 1/ms) and a clear slow
  (k3 0.006 1/ms, a quarter of the fast amplitude) fibre population: 10 % of the peak is left
  250 ms after the stimulus;
- cooperative: Hill coefficient 4, c50 5 (calcium units of one release), k1 0.1, k2 0.04,
  k3 0.03 1/ms: a clearly sigmoid rise (0.14 of the peak at t_c/4) and a fast, nearly symmetric
  relaxation (t_half 33 ms after t_c 33 ms);
- ding2003: the published values (tau_c 20, tau1 50.957, tau2 60 ms, km 0.103);
- raikova: power 4.5, rate 0.09 1/ms (t_c 50 ms): narrower than any chain of four or fewer stages;
- fuglevand: contraction time 50 ms (the broadest shape, t e^(-t/T)).

Two experimental designs (``--design``; each trace's stimuli are given to every fit, so each model
is fitted as its response to the whole record):

- ``twitch`` (the default, the first study): one stimulus, the record 250 ms after it.
- ``twitch_train``: the same twitch, then 300 ms after it a brief train of four stimuli at 50 Hz
  (stimuli at 0, 300, 320, 340 and 360 ms), the record to 600 ms after the first stimulus (650
  samples). Chosen, before any of its fits were run, as the physiologist's test of linearity: a
  linear model (the cascade, the chains, two_component, Raikova and Fuglevand as impulse responses)
  answers a train with the exact sum of its shifted twitches, a saturating one (cooperative's Hill
  activation, Ding's CN/(km + CN) and its pulse facilitation) does not. The interval, 20 ms, is
  shorter than every truth's contraction time (33-78 ms) and comparable to calcium removal (1/k2
  16-25 ms), so the responses overlap into a partly fused contraction and calcium accumulates,
  where the nonlinearity shows most; four pulses instead of a doublet take the force well above the
  twitch (to 1.8-3.7 times its peak), so the departure from superposition is large against noise
  of 1 % of the twitch; 50 Hz is inside motor-unit firing rates and the frequencies of the
  electrical-stimulation protocols Ding's model was built on. The 300 ms gap leaves the twitch,
  with its relaxation, in the record as it was (the twitch-then-tetanus protocol), and the 240 ms
  after the last pulse records the train's relaxation.

Every amplitude is scaled so that the noise-free single twitch peaks at 1.0 (in ``twitch_train``
the train is then taller; the noise keeps its size). The grid is 1 kHz, 50 ms before and 250 ms
after the stimulus (300 samples; ``twitch_train``: 600 ms, 650 samples); the noise is stationary
AR(1) like the shipped file's (lag-1 coefficient 0.9 per sample, innovation sd 0.004359:
marginal sd 0.01). Every trace is fitted with every model (noise = "ar1", least squares then
emcee with wide log-uniform priors and shared, truth-independent starting values) and the fits
are ranked by PSIS-LOO with :func:`twitchfit.results.compare.compare_results`; AIC and BIC of
the least-squares stage beside.

The attribution rule, fixed before the runs (:func:`attributed`; it does not know the truth): the
model ranked first by LOO, unless it nests simpler models (:data:`NESTS`) whose elpd is within
:data:`TOLERANCE_SE` standard errors of the difference of its own; then the one of those with the
fewest free parameters. A model nesting the truth fits the truth's data as well and pays for its
extra parameters only through p_loo, so it can rank first by a fraction of a standard error: a
careful analyst then keeps the simpler model. A non-nested model never wins on a tie. The goal:
the generating model is attributed in at least 9 of 10 seeds.

Run, for instance (a stopped run keeps its whole traces in the CSV, seed by seed; ``--tabulate``
rebuilds the table from it)::

    nice -n 19 python validation/model_attribution.py --design twitch_train --jobs 2 --seeds 10 \\
        --nwalkers 32 --max-steps 1000 \\
        --out validation/model_attribution_results/family_10seeds_twitch_train

    nice -n 10 python validation/model_attribution.py --seeds 10 --nwalkers 20 --max-steps 600 \\
        --out validation/model_attribution_results/family_10seeds
    python validation/model_attribution.py --models biomimetic chain_3 --generators biomimetic \\
        --seeds 2 --nwalkers 20 --max-steps 600 \\
        --out validation/model_attribution_results/chain_3_vs_biomimetic

Writes ``<out>.csv`` (one row per seed, generating model and fitted model: rank, elpd_loo and its
se, elpd_diff and its se, p_loo, Pareto k > 0.7 count, free parameters, AIC, BIC, status, seconds)
and ``<out>.md`` (per generating model: how often it is first by LOO, by AIC, by BIC and by the
rule, and which model the rule picks). ``--test-model`` still registers the Fuglevand model of
``tests/test_model_interface.py`` as ``fuglevand_test`` (the earlier run,
``biomimetic_fuglevand_4seeds``, whose truths were least-squares fits to the shipped trace).
"""
from __future__ import annotations

import argparse
import csv
import math
import os
import re
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CASCADE_SPEC = ROOT / "fits" / "frog_tibialis_10C_trace_ar1.toml"
#: The shipped file's noise (data/make_synthetic_trace.py): AR(1), coefficient and innovation sd
#: (marginal sd 0.01), per sample of the grid below.
NOISE_AR1, NOISE_SD = 0.9, 0.004359
#: The time grid of every synthetic trace: 1 kHz, 50 ms before the (first) stimulus, ``POST_MS``
#: after it for the single twitch (ms); each design's record length after the first stimulus in
#: :data:`DESIGNS`.
SAMPLE_MS, PRE_MS, POST_MS = 1.0, 50.0, 250.0
#: The experimental designs: stimulus times (ms after the first) and the record after the first
#: stimulus (ms). ``twitch`` is the single twitch of the first study; ``twitch_train`` the same
#: twitch followed, 300 ms after it, by four stimuli at 50 Hz (see the module docstring for why).
DESIGNS = {
    "twitch": {"stimuli": (0.0,), "post_ms": POST_MS},
    "twitch_train": {"stimuli": (0.0, 300.0, 320.0, 340.0, 360.0), "post_ms": 600.0},
}

#: Each model's free parameters (besides the baseline and the noise): starting values shared by
#: every trace (generic twitch values, not a truth), bounds and wide log-uniform priors.
PARAMETERS = {
    "biomimetic": {"k1": (0.2, 0.001, 10.0), "k2": (0.05, 0.001, 10.0),
                   "k3": (0.02, 0.001, 10.0), "amplitude": (0.02, 1e-5, 10.0)},
    "chain_3": {"rate_1": (0.2, 0.001, 10.0), "rate_2": (0.05, 0.001, 10.0),
                "rate_3": (0.02, 0.001, 10.0), "amplitude": (0.02, 1e-5, 10.0)},
    "chain_4": {"rate_1": (0.3, 0.001, 10.0), "rate_2": (0.15, 0.001, 10.0),
                "rate_3": (0.06, 0.001, 10.0), "rate_4": (0.02, 0.001, 10.0),
                "amplitude": (0.005, 1e-7, 100.0)},
    "two_component": {"k1": (0.2, 0.001, 10.0), "k2": (0.05, 0.001, 10.0),
                      "k3_fast": (0.03, 0.001, 10.0), "k3_slow": (0.01, 0.0001, 10.0),
                      "amplitude_fast": (0.02, 1e-5, 10.0),
                      "amplitude_slow": (0.002, 1e-7, 10.0)},
    "cooperative": {"k1": (0.2, 0.001, 10.0), "k2": (0.05, 0.001, 10.0),
                    "k3": (0.03, 0.001, 10.0), "c50": (2.0, 0.001, 1000.0),
                    "n_hill": (2.0, 0.5, 10.0), "amplitude": (0.03, 1e-5, 100.0)},
    "ding2003": {"scaling_factor": (0.05, 1e-4, 100.0), "tau1": (50.0, 1.0, 1000.0),
                 "tau2": (50.0, 0.1, 1000.0), "km": (0.1, 0.001, 100.0),
                 "tau_c": (20.0, 1.0, 200.0)},
    "raikova": {"power": (2.0, 0.3, 20.0), "rate": (0.05, 0.001, 2.0),
                "peak_force": (1.0, 0.01, 10.0)},
    "fuglevand": {"contraction_time": (50.0, 1.0, 500.0), "peak_force": (1.0, 0.01, 10.0)},
    "fuglevand_test": {"contraction_time": (30.0, 1.0, 500.0), "peak_force": (0.5, 0.01, 10.0)},
}
#: Order constraints (the models' label-switching symmetries). None for two_component: its order
#: k1 >= k2 >= k3_fast >= k3_slow is not a symmetry (a slow relaxation faster than calcium removal
#: is another twitch), least squares may end outside it and the walkers cannot be placed; PSIS-LOO
#: does not care which label a mode carries.
ORDER = {"biomimetic": ("k1", "k2", "k3"), "chain_3": ("rate_1", "rate_2", "rate_3"),
         "chain_4": ("rate_1", "rate_2", "rate_3", "rate_4"), "cooperative": ("k1", "k2")}

#: The generating truths (times in ms, rates in 1/ms); each amplitude is then scaled so that the
#: noise-free peak is 1.0. Chosen so that each shows its model's own physiology at a twitch of
#: the frog's timing (contraction time 30-80 ms): see the module docstring.
TRUTHS = {
    "biomimetic": {"k1": 0.1578, "k2": 0.0628, "k3": 0.0172, "amplitude": 1.0},
    "chain_3": {"rate_1": 0.1578, "rate_2": 0.0628, "rate_3": 0.0172, "amplitude": 1.0},
    "chain_4": {"rate_1": 0.12, "rate_2": 0.1, "rate_3": 0.08, "rate_4": 0.03, "amplitude": 1.0},
    "two_component": {"k1": 0.1578, "k2": 0.0628, "k3_fast": 0.03, "k3_slow": 0.006,
                      "amplitude_fast": 1.0, "amplitude_slow": 0.25},
    "cooperative": {"k1": 0.1, "k2": 0.04, "k3": 0.03, "c50": 5.0, "n_hill": 4.0,
                    "amplitude": 1.0},
    "ding2003": {"scaling_factor": 1.0, "tau1": 50.957, "tau2": 60.0, "km": 0.103,
                 "tau_c": 20.0},
    "raikova": {"power": 4.5, "rate": 0.09, "peak_force": 1.0},
    "fuglevand": {"contraction_time": 50.0, "peak_force": 1.0},
    "fuglevand_test": {"contraction_time": 50.0, "peak_force": 1.0},
}
#: Which models each model contains as a special case or a limit inside its bounds (closed under
#: nesting): the cascade is chain_3, chain_4 with one rate -> infinity, two_component with
#: amplitude_slow -> 0, cooperative with n_hill = 1 and c50 -> infinity; Fuglevand's t e^(-t/T)
#: is Raikova's power 1 and the cascade with k1 -> infinity and k2 = k3.
NESTS = {
    "biomimetic": {"chain_3", "fuglevand"},
    "chain_3": {"biomimetic", "fuglevand"},
    "chain_4": {"biomimetic", "chain_3", "fuglevand"},
    "two_component": {"biomimetic", "chain_3", "fuglevand"},
    "cooperative": {"biomimetic", "chain_3", "fuglevand"},
    "raikova": {"fuglevand"},
    "ding2003": set(),
    "fuglevand": set(),
}
#: The rule's tolerance: a nested model within this many standard errors of the best counts.
TOLERANCE_SE = 1.0
FIELDS = ("generator", "seed", "fitted", "rank", "elpd_loo", "elpd_loo_se", "elpd_diff",
          "elpd_diff_se", "p_loo", "n_pareto_k_high", "n_parameters", "aic", "bic", "status",
          "seconds")


def register_test_model() -> None:
    """Register the Fuglevand model of tests/test_model_interface.py (``fuglevand_test``)."""
    sys.path.insert(0, str(ROOT / "tests"))
    from test_model_interface import Fuglevand
    from twitchfit.model.registry import model_names, register_model

    if Fuglevand.name not in model_names():
        register_model(Fuglevand())


def parameter_blocks(model: str) -> str:
    """The ``[parameters.*]`` and ``[constraints]`` tables of ``model`` (:data:`PARAMETERS`)."""
    blocks = []
    for name, (value, lower, upper) in PARAMETERS[model].items():
        blocks.append(f"[parameters.{name}]\nvalue = {value!r}\nmin = {lower!r}\nmax = {upper!r}\n"
                      f'prior = {{ dist = "loguniform", lower = {lower!r}, upper = {upper!r} }}\n')
    blocks.append('[parameters.baseline]\nvalue = 0.0\nmin = -0.1\nmax = 0.1\n'
                  'prior = { dist = "normal", mu = 0.0, sigma = 0.02 }\n')
    blocks.append("[parameters.onset]\nvalue = 0.0\nmin = 0.0\nmax = 10.0\nvary = false\n")
    blocks.append('[parameters.noise_sd]\nvalue = 0.02\nmin = 0.0001\nmax = 1.0\n'
                  'prior = { dist = "loguniform", lower = 0.0001, upper = 1.0 }\n')
    if model in ORDER:
        blocks.append("[constraints]\norder = [" + ", ".join(f'"{name}"' for name in ORDER[model])
                      + "]\n")
    return "\n".join(blocks)


def spec_text(model: str, name: str, trace: Path, nwalkers: int, max_steps: int,
              n_starts: int = 4, design: str = "twitch") -> str:
    """``model``'s spec on ``trace``: AR(1) noise, the whole grid, ``n_starts`` least-squares
    starts, the given sampler (the shipped AR(1) trace spec with this model's parameters); a
    design with several stimuli lists them (``stimuli``), so the fit is the response to the
    train."""
    cascade = CASCADE_SPEC.read_text(encoding="utf-8")
    head = cascade[:cascade.index("[parameters.")]
    head = head.replace('model = "biomimetic"', f'model = "{model}"')
    head = re.sub(r'^name = ".*"$', f'name = "{name}"', head, count=1, flags=re.M)
    head = re.sub(r'^path = ".*"$', f'path = "{trace.as_posix()}"', head, count=1, flags=re.M)
    head = re.sub(r'^noise = ".*"$', 'noise = "ar1"', head, flags=re.M)
    stimuli = DESIGNS[design]["stimuli"]
    head = re.sub(r"^window = .*$", f"window = [0.0, {PRE_MS + DESIGNS[design]['post_ms']!r}]"
                  + (f"\nstimuli = [{', '.join(repr(t) for t in stimuli)}]"
                     if len(stimuli) > 1 else ""), head, flags=re.M)
    return (head + parameter_blocks(model)
            + f'\n[least_squares]\nmethod = "least_squares"\nn_starts = {n_starts}\nseed = 1\n'
            + f"\n[mcmc]\nnwalkers = {nwalkers}\nmax_steps = {max_steps}\nseed = 1234\n"
              f"check_every = {min(500, max_steps)}\nprogress = false\n")


def grid(design: str = "twitch") -> tuple:
    """Sample times (ms, the first stimulus at ``PRE_MS``) and the stimulus column (1 at the
    sample of each of the design's stimuli)."""
    time_ms = np.arange(0.0, PRE_MS + DESIGNS[design]["post_ms"], SAMPLE_MS)
    stimulus = np.zeros(time_ms.size, dtype=int)
    for start in DESIGNS[design]["stimuli"]:
        stimulus[np.abs(time_ms - PRE_MS - start) < SAMPLE_MS / 2] = 1
    return time_ms, stimulus


def clean_twitch(model: str, design: str = "twitch") -> tuple:
    """``model``'s noise-free response to the design's stimuli at :data:`TRUTHS` on
    :func:`grid`, and the factor its amplitude was multiplied by so that the single twitch (the
    first stimulus alone) peaks at 1.0; the same factor scales the train, so the noise keeps its
    size relative to the twitch."""
    from twitchfit.model.registry import get_model

    definition = get_model(model)
    values = definition.complete({**TRUTHS[model], "onset": 0.0, **{
        name: value for name, value in definition.defaults().items()
        if name not in TRUTHS[model]}})
    gain = float(np.atleast_1d(definition.gain(values))[0])
    time_ms, _ = grid(design)
    t = time_ms - PRE_MS
    twitch = np.where(t >= 0.0, np.nan_to_num(
        definition.shape_matrix(t, values, np.zeros(1))[0]), 0.0) * gain
    factor = 1.0 / twitch.max()
    stimuli = DESIGNS[design]["stimuli"]
    if len(stimuli) == 1:
        return twitch / twitch.max(), factor
    train = definition.train_matrix(t, values, np.zeros(1), np.asarray(stimuli))[0]
    return np.where(t >= 0.0, np.nan_to_num(train), 0.0) * gain * factor, factor


def synthetic_trace(model: str, seed: int, path: Path, design: str = "twitch") -> Path:
    """``model``'s response (:func:`clean_twitch`) plus AR(1) noise drawn with ``seed``."""
    from twitchfit.fit.noise import simulate_ar1

    time_ms, stimulus = grid(design)
    clean, _ = clean_twitch(model, design)
    noise = simulate_ar1(np.random.default_rng(seed).standard_normal(time_ms.size), NOISE_SD,
                         NOISE_AR1)[0]
    rows = "\n".join(f"{a:g},{b:.9f},{c}" for a, b, c in zip(time_ms, clean + noise, stimulus))
    path.write_text("time_ms,force,stimulus\n" + rows + "\n", encoding="utf-8")
    return path


def attributed(group, nests=None, tolerance_se: float = TOLERANCE_SE) -> str:
    """The model the stated rule picks for one trace (blind to which model made it).

    The rule: take the model ranked first by PSIS-LOO; among it and the models it nests
    (``nests[first]``) whose ``elpd_diff`` to it is at most ``tolerance_se`` times that
    difference's standard error, pick the one with the fewest free parameters (ties: the better
    LOO rank). A nested model that the data do not prefer by more than the noise of the LOO
    difference is the parsimonious answer; a non-nested model never wins on a tie.

    Parameters
    ----------
    group : list of dict
        The rows of one trace: ``fitted``, ``rank`` (1 = best by LOO), ``elpd_diff`` (>= 0, the
        best's elpd minus this one's), ``elpd_diff_se`` and ``n_parameters``.
    nests : dict, optional
        Model -> models it contains (default :data:`NESTS`).
    tolerance_se : float
        How many standard errors of the difference count as a tie.
    """
    nests = NESTS if nests is None else nests
    first = min(group, key=lambda row: row["rank"])
    inside = nests.get(first["fitted"], set())
    candidates = [first] + [row for row in group if row["fitted"] in inside
                            and row["elpd_diff"] <= tolerance_se * row["elpd_diff_se"]]
    return min(candidates, key=lambda row: (row["n_parameters"], row["rank"]))["fitted"]


def fit_trace(generator: str, seed: int, models, nwalkers: int, max_steps: int,
              work: Path, design: str = "twitch") -> list[dict]:
    """Fit one synthetic trace of ``generator`` with every model; its comparison rows (a fit that
    fails is recorded with status ``failed``, rank 99 and an infinite elpd_diff, AIC and BIC)."""
    import twitchfit
    from twitchfit.errors import TwitchfitError
    from twitchfit.results.compare import compare_results
    from twitchfit.results.folder import write_result

    trace = synthetic_trace(generator, seed, work / f"{generator}_{seed}.csv", design)
    folders, seconds, failed = [], {}, []
    for fitted in models:
        spec = work / f"{generator}_{seed}_{fitted}.toml"
        spec.write_text(spec_text(fitted, f"{generator}_{seed}_by_{fitted}", trace, nwalkers,
                                  max_steps, design=design), encoding="utf-8")
        start = time.perf_counter()
        try:
            result = twitchfit.run_fit(str(spec), progress=False)
        except TwitchfitError as error:
            failed.append({"generator": generator, "seed": seed, "fitted": fitted, "rank": 99,
                           "elpd_diff": math.inf, "elpd_diff_se": 0.0, "aic": math.inf,
                           "bic": math.inf, "n_parameters": len(PARAMETERS[fitted]) + 3,
                           "status": "failed", "seconds": round(time.perf_counter() - start, 1)})
            print(f"{generator} seed {seed}: the {fitted} fit failed: {error}", flush=True)
            continue
        seconds[fitted] = time.perf_counter() - start
        folders.append(write_result(result, work / f"{generator}_{seed}", figures=False))
    comparison = compare_results(folders)
    rows = []
    for row in comparison.rows:
        fitted = next(model for model in models if row.name.endswith(f"_by_{model}"))
        rows.append({"generator": generator, "seed": seed, "fitted": fitted,
                     **{key: getattr(row, key) for key in FIELDS[3:-1]},
                     "seconds": round(seconds[fitted], 1)})
    return rows + failed


def run(models, generators, seeds, nwalkers, max_steps, work: Path, out: Path,
        design: str = "twitch", jobs: int = 1):
    """Every seed (outer, so that a stopped run has whole seeds) of every generator; rows are
    appended to ``<out>.csv`` as each trace finishes. With ``jobs`` > 1 the traces are fitted in
    that many worker processes (:class:`twitchfit.fit.workers.WorkerPool`), submitted seed by
    seed; each trace's rows are still written whole, as it finishes."""
    csv_path = out.with_suffix(".csv")
    with open(csv_path, "w", newline="", encoding="utf-8") as handle:
        csv.DictWriter(handle, FIELDS).writeheader()
    tasks = [(generator, seed, models, nwalkers, max_steps, work, design)
             for seed in seeds for generator in generators]
    if jobs > 1:
        import arviz  # noqa: F401 (loaded once here, not in every forked worker)

        from twitchfit.fit.workers import WorkerPool

        with WorkerPool(jobs) as pool:
            for _, rows in pool.completed(fit_trace, tasks):
                _record(rows, csv_path)
    else:
        for task in tasks:
            _record(fit_trace(*task), csv_path)


def _record(rows, csv_path: Path) -> None:
    """Append one trace's rows to the CSV and print its line."""
    with open(csv_path, "a", newline="", encoding="utf-8") as handle:
        csv.DictWriter(handle, FIELDS).writerows(rows)
    first = min(rows, key=lambda row: row["rank"])
    second = next(row for row in rows if row["rank"] == 2)
    print(f"{time.strftime('%H:%M:%S')} {first['generator']} seed {first['seed']}: first "
          f"{first['fitted']} (next {second['fitted']} by {second['elpd_diff']:.2f} +- "
          f"{second['elpd_diff_se']:.2f}); rule: {attributed(rows)}; "
          f"{sum(row['seconds'] for row in rows):.0f} s", flush=True)


def read_rows(path: Path) -> list[dict]:
    """The rows of a ``<out>.csv`` with their numbers parsed."""
    text_fields = {"generator", "fitted", "status"}
    with open(path, newline="", encoding="utf-8") as handle:
        return [{key: (value if key in text_fields else
                       (float(value) if value not in ("", "None") else None))
                 for key, value in row.items()} for row in csv.DictReader(handle)]


def by_trace(rows) -> dict:
    """Rows grouped by (generator, seed)."""
    groups = {}
    for row in rows:
        groups.setdefault((row["generator"], int(row["seed"])), []).append(row)
    return groups


def tabulate(rows, generators) -> str:
    """Per generating model: how often it is first by LOO, AIC, BIC and by :func:`attributed`;
    then which model the rule picks for each generator's traces."""
    groups = by_trace(rows)
    seen = set(row["fitted"] for row in rows)
    fitted_models = [model for model in generators if model in seen] + sorted(
        seen - set(generators))
    lines = ["| generating model | seeds | first by LOO | first by AIC | first by BIC | "
             f"attributed by the rule ({TOLERANCE_SE:g} se) | first or within {TOLERANCE_SE:g} se "
             "of the first | LOO runner-up: median elpd_diff (se) | fit statuses |",
             "|---|---|---|---|---|---|---|---|---|"]
    picks = {}
    for generator in generators:
        mine = [group for (name, _), group in groups.items() if name == generator]
        if not mine:
            continue

        def first_by(key, mine=mine, generator=generator):
            return sum(1 for group in mine
                       if min(group, key=lambda entry: entry[key])["fitted"] == generator)

        picks[generator] = [attributed(group) for group in mine]
        tied = sum(1 for group in mine for row in group if row["fitted"] == generator
                   and row["elpd_diff"] <= TOLERANCE_SE * row["elpd_diff_se"])
        runner = [next(row for row in group if row["rank"] == 2) for group in mine]
        statuses = {}
        for group in mine:
            for row in group:
                statuses[row["status"]] = statuses.get(row["status"], 0) + 1
        lines.append(
            f"| {generator} | {len(mine)} | {first_by('rank')} | {first_by('aic')} | "
            f"{first_by('bic')} | {picks[generator].count(generator)} | {tied} | "
            f"{np.median([row['elpd_diff'] for row in runner]):.2f} "
            f"({np.median([row['elpd_diff_se'] for row in runner]):.2f}) | "
            + ", ".join(f"{n} {status}" for status, n in sorted(statuses.items())) + " |")
    lines += ["", "Which model the rule picks (rows: generating model; columns: picked):", "",
              "| generating model | " + " | ".join(fitted_models) + " |",
              "|---|" + "---|" * len(fitted_models)]
    for generator, chosen in picks.items():
        lines.append(f"| {generator} | " + " | ".join(str(chosen.count(model))
                                                     for model in fitted_models) + " |")
    return "\n".join(lines)


def truths_table(generators, design: str = "twitch") -> str:
    """The generating truths, amplitudes scaled to a noise-free twitch peak of 1.0 (with a
    train: also the train's noise-free peak)."""
    train = len(DESIGNS[design]["stimuli"]) > 1
    lines = ["| generating model | truth (ms, 1/ms; amplitude scaled to peak 1.0) |"
             + (" peak of the train |" if train else ""), "|---|---|" + ("---|" if train else "")]
    for generator in generators:
        if generator not in TRUTHS:
            continue
        clean, factor = clean_twitch(generator, design)
        values = ", ".join(f"{name} {value:g}" for name, value in TRUTHS[generator].items())
        lines.append(f"| {generator} | {values} (amplitude x {factor:.4g}) |"
                     + (f" {clean.max():.3f} |" if train else ""))
    return "\n".join(lines)


def design_text(design: str) -> str:
    """The record's stimuli and length, one phrase."""
    stimuli, post_ms = DESIGNS[design]["stimuli"], DESIGNS[design]["post_ms"]
    if len(stimuli) == 1:
        return f"{post_ms:g} ms after the stimulus"
    return (f"{post_ms:g} ms after the first stimulus; stimuli at "
            f"{', '.join(f'{t:g}' for t in stimuli)} ms (design {design})")


def write_markdown(rows, models, generators, out: Path, command: str, note: str,
                   design: str = "twitch") -> str:
    """``<out>.md``: the command, the settings, the truths, the rule and :func:`tabulate`."""
    table = tabulate(rows, generators)
    seeds = sorted({int(row["seed"]) for row in rows})
    out.with_suffix(".md").write_text(
        f"# Model attribution by PSIS-LOO\n\n`{command}`\n\n"
        f"Fitted models {', '.join(models)}; generating models {', '.join(generators)}; "
        f"seeds {', '.join(map(str, seeds))}; grid {1000 / SAMPLE_MS:g} Hz, {PRE_MS:g} ms before "
        f"and {design_text(design)}; AR(1) noise phi {NOISE_AR1} per sample, "
        f"innovation sd {NOISE_SD} (marginal sd 0.01 of a peak of 1.0). {note}\n\n"
        f"Rule (fixed before the runs): the LOO-best model, or the model with the fewest free "
        f"parameters among those it nests whose elpd_diff to it is at most {TOLERANCE_SE:g} "
        f"se of that difference.\n\n{truths_table(generators, design)}\n\n{table}\n",
        encoding="utf-8")
    return table


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--models", nargs="+", help="fitted models (default: every in TRUTHS "
                        "but chain_3 and fuglevand_test)")
    parser.add_argument("--generators", nargs="+", help="generating models (default: --models)")
    parser.add_argument("--test-model", action="store_true",
                        help="register the Fuglevand model of tests/test_model_interface.py")
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--first-seed", type=int, default=1)
    parser.add_argument("--seed-list", type=int, nargs="+",
                        help="these seeds instead of --seeds from --first-seed")
    parser.add_argument("--design", choices=sorted(DESIGNS), default="twitch",
                        help="the stimuli of every synthetic record (default: the single twitch)")
    parser.add_argument("--jobs", type=int, default=1,
                        help="traces fitted at once, in worker processes (default 1)")
    parser.add_argument("--nwalkers", type=int, default=24)
    parser.add_argument("--max-steps", type=int, default=3000)
    parser.add_argument("--out", default=str(ROOT / "validation" / "model_attribution_results"
                                             / "attribution"),
                        help="output path without suffix (.csv and .md are written)")
    parser.add_argument("--tabulate", action="store_true",
                        help="only rewrite <out>.md from an existing (maybe partial) <out>.csv")
    parser.add_argument("--note", default="Tabulated from the CSV.",
                        help="with --tabulate: the settings, wall time and load to state")
    args = parser.parse_args(argv)
    if args.test_model:
        register_test_model()
    models = args.models or [name for name in TRUTHS if name not in ("chain_3", "fuglevand_test")]
    generators = args.generators or models
    unknown = sorted(set(models + generators) - set(PARAMETERS))
    if unknown or len(models) < 2:
        parser.error(f"needs at least two models of {sorted(PARAMETERS)}; got {models}")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    given = list(argv if argv is not None else sys.argv[1:])
    if "--note" in given:
        del given[given.index("--note"):given.index("--note") + 2]
    command = "python validation/model_attribution.py " + " ".join(given)
    if args.tabulate:
        rows = read_rows(out.with_suffix(".csv"))
        print(write_markdown(rows, models, generators, out, command, args.note, args.design))
        return 0
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as work:
        seeds = args.seed_list or range(args.first_seed, args.first_seed + args.seeds)
        run(models, generators, seeds, args.nwalkers, args.max_steps,
            Path(work), out, design=args.design, jobs=args.jobs)
    rows = read_rows(out.with_suffix(".csv"))
    note = (f"{args.nwalkers} walkers, {args.max_steps} steps at most; "
            f"{time.perf_counter() - start:.0f} s wall, load average {os.getloadavg()[0]:.1f} "
            f"at the end.")
    print(write_markdown(rows, models, generators, out, command, note, args.design))
    return 0


if __name__ == "__main__":
    sys.exit(main())
