"""Does the fit mean what it says? Simulation-based calibration and parameter recovery.

Both studies simulate data sets from a spec's own generative model, fit each with the full pipeline
(reachability check, multi-start least squares, emcee run to convergence) and compare the answers
with the values that made the data.

- **Simulation-based calibration** (SBC; Talts, Betancourt, Simpson, Vehtari & Gelman 2018,
  arXiv:1804.06788). Each replicate draws the parameters from the spec's prior (the product of the
  parameters' priors restricted to the bounds and the order constraint, by rejection: exactly the
  prior the posterior uses), simulates the targets, and records the rank of each true value among
  ``L`` posterior draws thinned to be nearly independent (one draw per ``ceil(max tau)`` steps of
  each walker after burn-in, then ``L`` of those at random). If the posterior is the exact Bayesian
  posterior, every rank is uniform on ``0 ... L`` and every central interval covers the truth with
  its nominal probability, averaged over the prior. Departures show as a U (intervals too narrow), a
  hump (too wide) or a slope (bias). Reported per parameter: the rank histogram with its 99 % band,
  a chi-square test of uniformity on the histogram, and the coverage of the 50 % and 90 % intervals
  with binomial p-values.
- **Recovery.** Every replicate uses the same known parameters (the spec's ``value`` entries unless
  others are given) and fresh noise. Reported: bias of the posterior median, its standard error, the
  root mean square error, and the interval coverage. With an informative prior the coverage at one
  fixed truth need not be nominal (the prior pulls the answer towards its centre); SBC is the exact
  check, recovery the one that speaks to a particular muscle.

What is simulated. A features target gets the exact features of the drawn parameters plus Gaussian
noise with the target's stated spreads; a trace target gets the exact model signal on the prepared
trace's time grid (after the stimulus, inside the window) plus Gaussian noise with the trace's noise
level (the stated ``noise_sd`` of the target, or the drawn ``noise_sd`` parameter), stationary
AR(1) noise with the drawn or fixed ``noise_ar1`` for a trace whose noise model is AR(1), AR(p)
noise with the trace's fixed coefficients for an AR(p) trace. This is
the likelihood's own model: the preprocessing of the real recording (stimulus alignment, baseline
subtraction) is not re-simulated. The record's pre-stimulus segment is replaced by the baseline
plus noise of the same model, so that the checks comparing a fit with the pre-stimulus noise
compare with the simulated noise; the noise model itself stays the one chosen from the real
record.

A features replicate outside the cone's tolerance is still sampled (``sample_outside_tolerance``):
SBC needs the posterior of every data set the prior can produce, and leaving such replicates out
would bias the ranks. Replicates whose fit fails are counted and reported, never dropped silently.
"""
from __future__ import annotations

import dataclasses
import functools
import math
import shutil
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import stats

from ..errors import SpecError, TwitchfitError
from ..files import finite_or_none
from ..inputs.spec import FitSpec, load_spec
from .heterogeneity import HETEROGENEITY, total_spreads
from .noise import simulate_ar1
from .pipeline import PreparedProblem, build_problem, fit_prepared
from .prior_draws import draw_from_prior

#: Posterior draws each true value is ranked among (ranks 0 ... RANK_DRAWS, so 100 possible ranks).
RANK_DRAWS = 99
#: Bins of the rank histogram (RANK_DRAWS + 1 must be a multiple).
RANK_BINS = 10
#: Expected count per histogram bin below which the chi-square approximation is rough.
MIN_EXPECTED_PER_BIN = 5
#: Central intervals whose coverage is reported.
INTERVAL_MASSES = (0.5, 0.9)
#: Statistics of each replicate's marginal posterior that are kept.
_QUANTILES = {"q05": 0.05, "q25": 0.25, "median": 0.5, "q75": 0.75, "q95": 0.95}


@dataclass(frozen=True)
class Replicate:
    """One simulated data set and what the pipeline made of it.

    Attributes
    ----------
    index : int
        Position in the study (its seeds derive from the study seed and this index).
    truth : dict of str to float
        The varied parameters' values that made the data (natural units: rates 1/ms).
    status : str
        The fit's status (``ok``, ``check``, ``not_converged``, ``infeasible``) or ``failed``.
    ranks : dict of str to int, or None
        Rank of each true value among ``n_rank_draws`` posterior draws (SBC); None without a
        posterior.
    n_rank_draws : int
        Draws ranked among; fewer than :data:`RANK_DRAWS` only when the chain had too few nearly
        independent draws (then the correlated kept draws were used and ``independent_draws`` is
        False).
    independent_draws : bool
    posterior : dict of str to dict, or None
        Per parameter: ``mean, sd, q05, q25, median, q75, q95`` of the posterior.
    least_squares : dict of str to dict
        Per parameter: ``value, stderr`` of the least-squares fit.
    seconds : float
    error : str or None
        The one-line error of a failed replicate.
    failed_checks : list of str
        ``"<check> <subject>"`` of each failed check of the fit
        (:attr:`twitchfit.fit.pipeline.FitResult.checks`), whatever its status.
    """

    index: int
    truth: dict
    status: str
    ranks: dict | None
    n_rank_draws: int
    independent_draws: bool
    posterior: dict | None
    least_squares: dict
    seconds: float
    error: str | None = None
    failed_checks: list = dataclasses.field(default_factory=list)

    def summary(self) -> dict:
        """Plain-JSON form."""
        return dataclasses.asdict(self)


def simulated_features(problem, full, rng) -> list:
    """The features targets of ``problem`` with their values replaced by a simulation.

    Parameters
    ----------
    problem : Problem
    full : dict
        :meth:`~twitchfit.fit.problem.Problem.full_parameters` of one parameter set.
    rng : numpy.random.Generator
        Draws, per target in order, the noise of t_c, t_half and (where the target has one) f_peak.

    Returns
    -------
    list of twitchfit.inputs.spec.FeaturesTarget
        The exact features at ``full`` plus Gaussian noise with each target's stated spreads (ms;
        signal units for f_peak), widened by ``heterogeneity`` where the spec declares it
        (:func:`twitchfit.fit.heterogeneity.total_spreads`).
    """
    if not problem.features:
        return []
    features = []
    for target, predicted in zip(problem.features, problem.features_per_target(full)):
        mean = [float(np.ravel(predicted[name])[0])
                for name in ("t_c", "t_half", "f_peak")[:len(target.values())]]
        sd = target.spreads()
        if HETEROGENEITY in full:  # between-study heterogeneity widens every sd
            sd = total_spreads(sd, np.array([mean]), np.ravel(full[HETEROGENEITY])[:1])[0]
        t_c = mean[0] + sd[0] * rng.standard_normal()
        t_half = mean[1] + sd[1] * rng.standard_normal()
        f_peak = None
        if target.f_peak is not None:
            f_peak = mean[2] + sd[2] * rng.standard_normal()
        features.append(dataclasses.replace(target, t_c=t_c, t_half=t_half, f_peak=f_peak))
    return features


def _simulated_noise(problem, full, trace, n: int, rng) -> np.ndarray:
    """``n`` samples of the trace's noise model at the drawn parameters ``full``."""
    sigma = (trace.noise_sd if trace.noise_sd is not None
             else float(np.ravel(full["noise_sd"])[0]))
    draws = rng.standard_normal(n)
    if trace.noise == "ar1":
        return simulate_ar1(draws, sigma, problem.trace_noise(full, trace)[1])[0]
    if trace.noise == "ar":
        return trace.ar_process().simulate(draws, sigma)[0]
    return sigma * draws


def _simulated_pre_stimulus(ready, noise: np.ndarray):
    """The prepared trace ``ready`` with its record's pre-stimulus samples replaced by the
    baseline plus the simulated ``noise`` (one value per fitted sample: each down-sampling block
    gets one value), and ``baseline_sd`` the matching raw-sample sd, so that the pre-stimulus
    noise the checks compare with is the simulated one."""
    record = ready.trace
    signal = np.array(record.signal, dtype=float)
    before = np.flatnonzero(np.asarray(record.time_ms) < ready.stimulus_ms)
    factor = ready.downsample_factor
    values = np.repeat(noise, factor)
    values = np.concatenate([values, np.full(before.size - values.size, values[-1])])
    signal[before] = ready.baseline + values
    baseline_sd = float(noise.std(ddof=1) * math.sqrt(factor))
    return dataclasses.replace(ready, trace=dataclasses.replace(record, signal=signal),
                               baseline_sd=baseline_sd)


def simulate_problem(prepared: PreparedProblem, theta, rng) -> PreparedProblem:
    """The prepared problem with its data replaced by a simulation at ``theta`` (see module
    docstring).

    Each trace's fitted samples become the model signal plus noise from its noise model; the
    record's pre-stimulus segment becomes noise of the same model (from a child stream of ``rng``,
    so the fitted samples' noise is the same with and without it), so that the checks that compare
    a fit with the pre-stimulus noise see the simulated noise level, not the real record's.

    Parameters
    ----------
    prepared : PreparedProblem
        The spec's problem; its targets fix what is simulated (which features, which time grid).
    theta : array_like, shape (ndim,)
        Natural values of the varied parameters.
    rng : numpy.random.Generator
        Source of the noise.
    """
    from .noise import pre_stimulus_segment

    problem = prepared.problem
    theta = np.asarray(theta, dtype=float)[None, :]
    full = problem.full_parameters(theta)
    features = simulated_features(problem, full, rng)
    traces, readies = [], []
    pre_stimulus_rng = rng.spawn(1)[0]
    for trace, ready in zip(problem.traces, prepared.prepared_traces):
        noise = _simulated_noise(problem, full, trace, trace.time_ms.size, rng)
        signal = problem.predicted_trace(full, trace)[0] + noise
        traces.append(dataclasses.replace(trace, signal=signal))
        n_before = pre_stimulus_segment(ready).size
        if ready.baseline_sd is not None and n_before >= 2:
            ready = _simulated_pre_stimulus(
                ready, _simulated_noise(problem, full, trace, n_before, pre_stimulus_rng))
        readies.append(ready)
    simulated = dataclasses.replace(problem, features=tuple(features), traces=tuple(traces))
    return dataclasses.replace(prepared, problem=simulated, prepared_traces=tuple(readies))


def rank_draws(posterior, rng, n_draws: int = RANK_DRAWS) -> tuple[np.ndarray, bool]:
    """Nearly independent posterior draws (natural values) to rank the truth among.

    One draw per ``ceil(max tau)`` steps of every walker after burn-in; ``n_draws`` of them at
    random. Where the chain holds fewer, the kept (burned-in, thinned) draws are used instead and
    the second value returned is False.

    Returns
    -------
    draws : ndarray, shape (n, ndim)
    independent : bool
    """
    tau = np.asarray(posterior.tau, dtype=float)
    step = math.ceil(np.max(tau)) if np.all(np.isfinite(tau)) else posterior.n_steps
    pool = (posterior.full_chain[posterior.burn::max(1, step)]
            .reshape(-1, posterior.full_chain.shape[-1]))
    independent = pool.shape[0] >= n_draws
    if not independent:
        pool = posterior.flat_samples()
    chosen = rng.choice(pool.shape[0], size=min(n_draws, pool.shape[0]), replace=False)
    return pool[chosen], independent


def _replicate_seeds(seed: int, index: int):
    """Independent generators and integer seeds of one replicate, from the study seed and its
    index."""
    sequence = np.random.SeedSequence([int(seed), int(index)])
    draw, noise, ranks = (np.random.default_rng(child) for child in sequence.spawn(3))
    least_squares_seed, mcmc_seed = (int(v) for v in sequence.generate_state(2) % (2**31 - 1))
    return draw, noise, ranks, least_squares_seed, mcmc_seed


@functools.lru_cache(maxsize=4)
def prepared_spec(spec_path: str) -> tuple[FitSpec, PreparedProblem]:
    """The spec and its problem, read once per process (worker processes share nothing)."""
    spec = load_spec(spec_path)
    return spec, build_problem(spec)


def run_replicate(spec_path, seed: int, index: int, truth=None) -> Replicate:
    """Simulate and fit one replicate of a study.

    Parameters
    ----------
    spec_path : path
        The spec (its priors, targets, bounds, constraints and pipeline settings).
    seed : int
        The study's seed.
    index : int
        The replicate's position; with ``seed`` it fixes every random number of the replicate.
    truth : dict of str to float, optional
        Fixed parameter values (recovery); None draws them from the prior (SBC).

    Returns
    -------
    Replicate
        With status ``failed`` and the error's one line if the pipeline raised a twitchfit error.
    """
    start = time.perf_counter()
    spec, prepared = prepared_spec(str(spec_path))
    problem = prepared.problem
    rng_draw, rng_noise, rng_ranks, least_squares_seed, mcmc_seed = _replicate_seeds(seed, index)
    if truth is None:
        theta = draw_from_prior(problem, rng_draw)
    else:
        theta = np.array([truth[name] for name in problem.varied_names], dtype=float)
    truth_values = {name: float(value) for name, value in zip(problem.varied_names, theta)}
    simulated = simulate_problem(prepared, theta, rng_noise)
    replicate_spec = dataclasses.replace(
        spec, least_squares=dataclasses.replace(spec.least_squares, seed=least_squares_seed),
        mcmc=dataclasses.replace(spec.mcmc, seed=mcmc_seed, progress=False))
    try:
        result = fit_prepared(replicate_spec, simulated, progress=False,
                              sample_outside_tolerance=True)
    except TwitchfitError as error:
        return Replicate(index, truth_values, "failed", None, 0, False, None, {},
                         time.perf_counter() - start, error.one_line())
    least = {name: {"value": float(value), "stderr": finite_or_none(stderr)}
             for name, value, stderr in zip(problem.varied_names, result.least_squares.values,
                                            result.least_squares.stderr)}
    posterior = result.posterior
    ranks = None
    n_rank = 0
    independent = False
    marginals = None
    if posterior is not None:
        draws, independent = rank_draws(posterior, rng_ranks)
        n_rank = int(draws.shape[0])
        ranks = {name: int(np.sum(draws[:, j] < theta[j]))
                 for j, name in enumerate(problem.varied_names)}
        flat = posterior.flat_samples()
        marginals = {}
        for j, name in enumerate(problem.varied_names):
            values = flat[:, j]
            entry = {"mean": float(np.mean(values)), "sd": float(np.std(values, ddof=1))}
            entry.update({key: float(np.quantile(values, q)) for key, q in _QUANTILES.items()})
            marginals[name] = entry
    failed_checks = [f"{entry.name} {entry.subject}" for entry in result.checks
                     if not entry.passed]
    return Replicate(index, truth_values, result.status, ranks, n_rank, independent, marginals,
                     least, time.perf_counter() - start, failed_checks=failed_checks)


def run_study(spec_path, n: int, seed: int, truth=None, jobs: int = 1,
              progress: bool = True, dask_scheduler: str | None = None) -> list:
    """Run ``n`` replicates (in ``jobs`` processes, or on the Dask cluster of ``dask_scheduler``)
    and return them in index order.

    The numbers do not depend on ``jobs`` or the cluster: every replicate's random numbers come
    from ``(seed, index)``.
    """
    from .workers import run_all

    arguments = [(str(spec_path), seed, index, truth) for index in range(n)]
    label = "recovery" if truth is not None else "SBC"
    return run_all(run_replicate, arguments, jobs, f"{label} replicates", progress,
                   dask_scheduler=dask_scheduler)


# -- statistics ------------------------------------------------------------------------------------

def _counts(replicates) -> dict:
    statuses = {}
    for replicate in replicates:
        statuses[replicate.status] = statuses.get(replicate.status, 0) + 1
    by_check = {}
    for replicate in replicates:
        for name in sorted({text.split(" ")[0] for text in replicate.failed_checks}):
            by_check[name] = by_check.get(name, 0) + 1
    n = len(replicates)
    checks = {"n_with_failed_check": sum(bool(r.failed_checks) for r in replicates),
              "fraction_with_failed_check": (sum(bool(r.failed_checks) for r in replicates) / n
                                             if n else None),
              "fraction_check": statuses.get("check", 0) / n if n else None,
              "replicates_failing": dict(sorted(by_check.items()))}
    return {"n": len(replicates), "statuses": statuses, "checks": checks,
            "n_with_posterior": sum(r.posterior is not None for r in replicates),
            "n_failed": statuses.get("failed", 0),
            "n_correlated_rank_draws": sum(r.posterior is not None and not r.independent_draws
                                           for r in replicates)}


def coverage(inside: np.ndarray, mass: float) -> dict:
    """Coverage of a central interval: observed fraction, its binomial sd and two-sided p-value."""
    inside = np.asarray(inside, dtype=bool)
    n = int(inside.size)
    hits = int(inside.sum())
    if n == 0:
        return {"nominal": mass, "observed": None, "hits": 0, "n": 0, "sd": None, "p_value": None}
    return {"nominal": mass, "observed": hits / n, "hits": hits, "n": n,
            "sd": math.sqrt(mass * (1.0 - mass) / n),
            "p_value": float(stats.binomtest(hits, n, mass).pvalue)}


def _interval_bounds(mass: float) -> tuple[str, str]:
    return {0.5: ("q25", "q75"), 0.9: ("q05", "q95")}[mass]


def _coverages(replicates, name: str) -> dict:
    with_posterior = [r for r in replicates if r.posterior is not None]
    out = {}
    for mass in INTERVAL_MASSES:
        low, high = _interval_bounds(mass)
        inside = np.array([r.posterior[name][low] <= r.truth[name] <= r.posterior[name][high]
                           for r in with_posterior], dtype=bool)
        out[f"{round(100 * mass)}"] = coverage(inside, mass)
    return out


def rank_histogram(ranks, n_rank_draws: int = RANK_DRAWS, bins: int = RANK_BINS) -> dict:
    """Histogram of ranks in ``0 ... n_rank_draws`` and a chi-square test of uniformity.

    Returns
    -------
    dict
        ``counts`` (per bin), ``expected`` (per bin), ``chi_square``, ``dof``, ``p_value`` and the
        ``band_99`` of a bin's count under uniformity (binomial 0.5 % and 99.5 % quantiles).
    """
    ranks = np.asarray(ranks, dtype=int)
    if (n_rank_draws + 1) % bins:
        raise ValueError(f"{n_rank_draws + 1} possible ranks do not divide into {bins} bins")
    counts = np.bincount(ranks * bins // (n_rank_draws + 1), minlength=bins)
    n = int(ranks.size)
    expected = n / bins
    if n == 0:
        return {"counts": counts.tolist(), "expected": 0.0, "chi_square": None, "dof": bins - 1,
                "p_value": None, "band_99": [0, 0]}
    test = stats.chisquare(counts)
    band = stats.binom(n, 1.0 / bins).ppf([0.005, 0.995])
    return {"counts": counts.tolist(), "expected": expected, "chi_square": float(test.statistic),
            "dof": bins - 1, "p_value": float(test.pvalue), "band_99": [int(band[0]), int(band[1])]}


def sbc_summary(replicates, spec_path, seed: int) -> dict:
    """The plain-JSON result of an SBC study (see the module docstring)."""
    names = list(replicates[0].truth) if replicates else []
    ranked = [r for r in replicates if r.ranks is not None and r.n_rank_draws == RANK_DRAWS]
    parameters = {}
    for name in names:
        ranks = [r.ranks[name] for r in ranked]
        histogram = rank_histogram(ranks)
        parameters[name] = {"ranks": ranks, "histogram": histogram,
                            "coverage": _coverages(replicates, name),
                            "mean_normalised_rank": (float(np.mean(ranks) / RANK_DRAWS) if ranks
                                                     else None)}
    p_values = [entry["histogram"]["p_value"] for entry in parameters.values()
                if entry["histogram"]["p_value"] is not None]
    warnings = []
    if len(ranked) < MIN_EXPECTED_PER_BIN * RANK_BINS:
        warnings.append(f"only {len(ranked)} ranked replicates: the chi-square test needs about "
                        f"{MIN_EXPECTED_PER_BIN} per bin ({MIN_EXPECTED_PER_BIN * RANK_BINS} in "
                        "all), so its p-values are rough; this is a smoke test, not a calibration")
    counts = _counts(replicates)
    left_out = counts["n_with_posterior"] - len(ranked)
    if left_out:
        warnings.append(f"{left_out} replicates with a posterior had fewer than {RANK_DRAWS} "
                        "nearly independent draws and are left out of the histograms (their chains "
                        "are short against tau); that can bias the ranks")
    if counts["n_correlated_rank_draws"]:
        warnings.append(f"{counts['n_correlated_rank_draws']} replicates were ranked among "
                        "correlated draws")
    failed = counts["n_failed"]
    if failed:
        warnings.append(f"{failed} replicates failed (see replicates[].error); SBC is exact only "
                        "when every replicate has a posterior")
    return {"study": "sbc", "spec": str(spec_path), "seed": seed, "rank_draws": RANK_DRAWS,
            "rank_bins": RANK_BINS, **counts, "n_ranked": len(ranked),
            "parameters": parameters,
            "uniformity": {"min_p_value": min(p_values) if p_values else None,
                           "bonferroni_p_value": (min(1.0, min(p_values) * len(p_values))
                                                  if p_values else None),
                           "rule": "chi-square on the rank histogram per parameter; the smallest "
                                   "p-value times the number of parameters (Bonferroni) is the "
                                   "study's"},
            "warnings": warnings, "replicates": [r.summary() for r in replicates]}


def recovery_summary(replicates, spec_path, seed: int, truth: dict) -> dict:
    """The plain-JSON result of a recovery study: bias, error and coverage per parameter."""
    with_posterior = [r for r in replicates if r.posterior is not None]
    parameters = {}
    for name, true_value in truth.items():
        medians = np.array([r.posterior[name]["median"] for r in with_posterior])
        sds = np.array([r.posterior[name]["sd"] for r in with_posterior])
        errors = medians - true_value
        n = errors.size
        entry = {"truth": true_value, "n": int(n)}
        if n:
            bias = float(np.mean(errors))
            entry.update({
                "mean_median": float(np.mean(medians)), "bias": bias,
                "bias_se": float(np.std(errors, ddof=1) / math.sqrt(n)) if n > 1 else None,
                "relative_bias": bias / true_value if true_value else None,
                "rmse": float(math.sqrt(np.mean(errors ** 2))),
                "mean_posterior_sd": float(np.mean(sds)),
                "sd_of_medians": float(np.std(medians, ddof=1)) if n > 1 else None,
                "mean_z": float(np.mean(errors / sds)),
            })
        entry["coverage"] = _coverages(replicates, name)
        parameters[name] = entry
    return {"study": "recovery", "spec": str(spec_path), "seed": seed, "truth": truth,
            **_counts(replicates), "parameters": parameters,
            "replicates": [r.summary() for r in replicates]}


def default_truth(spec_path, overrides=None) -> dict:
    """The truth of a recovery study: the spec's ``value`` of every varied parameter, with
    overrides.

    Raises
    ------
    SpecError
        If an override names a parameter the spec does not vary, or puts it outside its bounds or
        the order constraint.
    """
    spec, prepared = prepared_spec(str(spec_path))
    problem = prepared.problem
    truth = {name: float(spec.parameters[name].value) for name in problem.varied_names}
    for name, value in (overrides or {}).items():
        if name not in truth:
            raise SpecError(f"is not a varied parameter of the spec (varied: {', '.join(truth)})",
                            file=str(spec.path), field=f"--truth {name}", value=value)
        truth[name] = float(value)
    theta = np.array([truth[name] for name in problem.varied_names])
    if not problem.inside(theta[None, :])[0]:
        raise SpecError("the truth lies outside the bounds or the order constraint of the spec",
                        file=str(spec.path), field="--truth", value=truth)
    return truth


# -- output ----------------------------------------------------------------------------------------

#: File names of a study folder, per study.
STUDY_FILES = {"sbc": ("sbc.json", "sbc_ranks.png"), "recovery": ("recovery.json", "recovery.png")}
#: The HTML report inside a study folder.
STUDY_REPORT = "report.html"


def write_study(summary: dict, out_dir) -> Path:
    """Write a study folder (JSON summary, figure, HTML report) atomically and return its path.

    Everything is written into a temporary folder next to ``out_dir`` and renamed into place when
    complete; an older folder of that name is replaced.
    """
    from ..files import partial_folder, publish_folder, write_json
    from ..plots import recovery_figure, sbc_rank_figure
    from ..results.report import figure_png, render_study_report

    final = Path(out_dir)
    json_name, figure_name = STUDY_FILES[summary["study"]]
    figure = sbc_rank_figure(summary) if summary["study"] == "sbc" else recovery_figure(summary)
    png = figure_png(figure)
    partial = partial_folder(final)
    try:
        write_json(summary, partial / json_name)
        (partial / figure_name).write_bytes(png)
        (partial / STUDY_REPORT).write_text(render_study_report(summary, png), encoding="utf-8")
        publish_folder(partial, final)
    except BaseException:
        shutil.rmtree(partial, ignore_errors=True)
        raise
    return final
