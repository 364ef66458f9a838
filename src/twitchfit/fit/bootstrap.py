"""A block bootstrap of the least-squares stage: an independent check of the posterior's intervals.

The posterior's intervals are only as right as its noise model. A block bootstrap makes no noise
model: it resamples the residuals of a recording in blocks long enough to keep their correlation,
refits every resampled recording by least squares, and reads intervals off the spread of the
refits. Where the noise model is right the two agree; where the posterior treats correlated noise as
independent its intervals are several times narrower.

Method: the **circular block bootstrap** (Politis & Romano 1992, "A circular block-resampling
procedure for stationary data"), a moving-block bootstrap (Kuensch 1989) whose blocks wrap around
the end of the record, so every residual is equally likely to be drawn and the resampled residuals
have the original mean. For every trace target, at the least-squares optimum ``theta_hat``:

1. residuals ``e = data - model(theta_hat)``, centred (their mean subtracted);
2. a replicate is ``model(theta_hat) + e*``, with ``e*`` made of ``ceil(n / L)`` blocks of ``L``
   consecutive residuals, each starting at a uniformly drawn sample (indices modulo ``n``), cut to
   ``n`` samples;
3. every trace is resampled on its own; a features target of the same spec gets its fitted
   features plus Gaussian noise of its stated spreads (a parametric bootstrap: there is no series
   to resample);
4. the replicate is refitted by the pipeline's least squares
   (:func:`twitchfit.fit.least_squares.fit_least_squares`: same coordinates, bounds, order
   constraint, noise model and noise-level iteration), from one start at ``theta_hat``;
5. every varied parameter and the derived t_c, t_half, f_peak, impulse (and the viscoelastic
   constants where the spec gives mechanics) are recorded; the 5 % and 95 % quantiles of the
   refits are the bootstrap's 90 % (percentile) interval.

Block length ``L``: by default the automatic rule of Politis & White (2004) with the correction of
Patton, Politis & White (2009) for the circular bootstrap (:func:`automatic_block_length`), from
the centred residuals of each trace; ``block_ms`` overrides it (rounded to whole samples).

What it is not for: the noise model's own parameters. Every block boundary starts the resampled
noise afresh, which weakens its correlation and adds jumps, so the bootstrap intervals of
``noise_ar1`` (biased low) and ``noise_sd`` (biased high) are reported but mean nothing. For the
same reason, with strongly correlated noise on a short record the bootstrap intervals of the other
quantities come out somewhat narrow (for AR(1) noise the block variance of a mean is the Bartlett
sum ``sum_{|k|<L} (1 - |k|/L) R(k)``, below the long-run variance): a check from below.

Random numbers: replicate ``i`` of a bootstrap with seed ``s`` draws from
``numpy.random.default_rng(SeedSequence([s, i]))``, so the result does not depend on the number of
worker processes. A refit that raises, reports no success or returns non-finite values is counted
as failed and left out of the statistics, never dropped silently.

This module computes; :func:`write_bootstrap` hands the figure and the report to
:mod:`twitchfit.plots` and :mod:`twitchfit.results.report.bootstrap`.
"""
from __future__ import annotations

import dataclasses
import math
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import SpecError, TwitchfitError
from ..files import finite_or_none

if TYPE_CHECKING:  # the command line's parser reads DEFAULT_REPLICATES: no lmfit, no scipy.stats
    from .problem import Problem

#: What the bootstrap is, in words, for its JSON summary.
METHOD = ("circular block bootstrap (Politis & Romano 1992) of the centred least-squares residuals "
          "of every trace, each replicate refitted by least squares from the optimum")
#: How the automatic block length is chosen, in words.
AUTOMATIC_RULE = ("Politis & White (2004) automatic block length for the circular block bootstrap, "
                  "with the correction of Patton, Politis & White (2009): "
                  "L = (2 G^2 / D)^(1/3) n^(1/3), G = sum |k| lambda(k/M) R(k), "
                  "D = 4/3 (sum lambda(k/M) R(k))^2, flat-top lag window lambda, M = 2 m_hat "
                  "(m_hat: first lag after which K_N = max(5, sqrt(log10 n)) autocorrelations "
                  "are below 2 sqrt(log10 n / n)), capped at min(3 sqrt(n), n / 3)")
#: Replicates of ``twitchfit validate bootstrap`` unless ``--n`` is given.
DEFAULT_REPLICATES = 200
#: Parameters of the noise model, whose bootstrap intervals the block boundaries distort.
NOISE_PARAMETERS = ("noise_sd", "noise_ar1")


# -- the resampler ---------------------------------------------------------------------------------

def circular_block_indices(n: int, block: int, rng) -> np.ndarray:
    """Indices of one circular block bootstrap resample of a series of length ``n``.

    Parameters
    ----------
    n : int
        Length of the series (samples).
    block : int
        Block length ``L`` (samples), ``1 <= L <= n``; ``L = 1`` is the ordinary (iid) bootstrap.
    rng : numpy.random.Generator
        Draws the ``ceil(n / L)`` block starts, uniformly over ``0 ... n - 1``.

    Returns
    -------
    ndarray of int, shape (n,)
        ``(start_j + 0 ... L - 1) mod n`` for each block ``j``, concatenated and cut to ``n``.

    Raises
    ------
    ValueError
        If ``n < 1`` or ``block`` is not within ``1 ... n``.
    """
    if n < 1 or not 1 <= block <= n:
        raise ValueError(f"block length must be within 1 ... {n} samples, got {block}")
    starts = rng.integers(0, n, size=-(-n // block))
    return ((starts[:, None] + np.arange(block)[None, :]) % n).ravel()[:n]


def automatic_block_length(residuals) -> dict:
    """The automatic block length of the circular block bootstrap for one series.

    Politis & White (2004), "Automatic block-length selection for the dependent bootstrap",
    Econometric Reviews 23, 53-70, as corrected by Patton, Politis & White (2009), Econometric
    Reviews 28, 372-375 (see :data:`AUTOMATIC_RULE`). The rule minimises the mean square error of
    the bootstrap variance of the mean; for AR(1) noise with coefficient phi it tends to
    ``(6 phi^2 / (1 - phi^2)^2)^(1/3) n^(1/3)``.

    Parameters
    ----------
    residuals : array_like, shape (n,)
        The series (it is centred here); at least 3 values.

    Returns
    -------
    dict
        Plain JSON: ``samples`` (the block length, a whole number within ``1 ... b_max``),
        ``estimate`` (the unrounded ``L``), ``b_max``, ``m_hat``, ``M``, ``K_N``, ``threshold``,
        ``lag1_autocorrelation``, ``n``.

    Raises
    ------
    ValueError
        With fewer than 3 values.
    """
    x = np.asarray(residuals, dtype=float).ravel()
    n = x.size
    if n < 3:
        raise ValueError(f"the automatic block length needs at least 3 residuals, got {n}")
    e = x - np.mean(x)
    k_n = max(5, math.ceil(math.sqrt(math.log10(n))))
    m_max = math.ceil(math.sqrt(n)) + k_n
    threshold = 2.0 * math.sqrt(math.log10(n) / n)
    b_max = max(1, math.ceil(min(3.0 * math.sqrt(n), n / 3.0)))
    lags = min(m_max + k_n, n - 1)
    autocovariance = np.array([e[k:] @ e[:n - k] / n for k in range(lags + 1)])
    details = {"n": int(n), "K_N": k_n, "threshold": threshold, "b_max": b_max}
    if autocovariance[0] <= 0.0:  # constant residuals: nothing to keep together
        return {**details, "samples": 1, "estimate": None, "m_hat": None, "M": 0,
                "lag1_autocorrelation": None}
    rho = autocovariance / autocovariance[0]
    m_hat = next((m for m in range(lags - k_n + 1)
                  if np.all(np.abs(rho[m + 1:m + k_n + 1]) < threshold)), None)
    big_m = m_max if m_hat is None else min(2 * m_hat, m_max)
    k = np.arange(1, big_m + 1)
    window = np.where(k / big_m <= 0.5, 1.0, 2.0 * (1.0 - k / big_m)) if big_m else k * 0.0
    spectrum_0 = autocovariance[0] + 2.0 * np.sum(window * autocovariance[1:big_m + 1])
    g = 2.0 * np.sum(window * k * autocovariance[1:big_m + 1])
    estimate = (2.0 * g * g / (4.0 / 3.0 * spectrum_0 ** 2)) ** (1.0 / 3.0) * n ** (1.0 / 3.0)
    samples = int(min(max(1, round(estimate)), b_max))
    return {**details, "samples": samples, "estimate": float(estimate), "m_hat": m_hat,
            "M": int(big_m), "lag1_autocorrelation": float(rho[1])}


# -- block lengths of a fit ------------------------------------------------------------------------

@dataclass(frozen=True)
class BlockLength:
    """The block length of one trace target.

    Attributes
    ----------
    target : str
        The trace's label (``targets[i]``).
    samples : int
        Block length in samples of the fitted trace.
    ms : float
        The same in ms (``samples`` times the sample interval).
    sample_interval_ms : float
    n_samples : int
        Samples of the fitted trace.
    chosen_by : str
        ``"automatic"`` (:func:`automatic_block_length`) or ``"--block-ms"``.
    automatic : dict
        :func:`automatic_block_length` of the trace's residuals (computed either way, so a given
        length can be compared with it).
    """

    target: str
    samples: int
    ms: float
    sample_interval_ms: float
    n_samples: int
    chosen_by: str
    automatic: dict

    def summary(self) -> dict:
        """Plain-JSON form."""
        return dataclasses.asdict(self)


def _sample_interval(trace) -> float:
    return float(np.median(np.diff(trace.time_ms)))


def check_block_ms(problem: Problem, block_ms: float | None, spec_path=None) -> None:
    """Refuse a given block length no trace can take (before any fitting).

    Raises
    ------
    SpecError
        If the spec has no trace target (there is no recording whose residuals could be resampled),
        or ``block_ms`` is longer than a fitted trace.
    """
    file = None if spec_path is None else str(spec_path)
    if not problem.traces:
        raise SpecError("has no trace target: the block bootstrap resamples the residuals of a "
                        "recording, and features targets have none",
                        file=file, field="targets", value=len(problem.features))
    if block_ms is None:
        return
    for trace in problem.traces:
        duration = _sample_interval(trace) * trace.time_ms.size
        if block_ms > duration:
            raise SpecError(f"{block_ms:g} ms is longer than the fitted record of {trace.label} "
                            f"({duration:g} ms, {trace.time_ms.size} samples)",
                            file=file, field="--block-ms", value=block_ms)


def block_lengths(problem: Problem, theta, block_ms: float | None = None) -> tuple:
    """The block length of every trace target at the least-squares optimum ``theta``.

    Parameters
    ----------
    problem : Problem
    theta : array_like, shape (ndim,)
        Natural values of the optimum.
    block_ms : float, optional, ms
        A given block length (rounded to whole samples, at least 1); default: automatic.

    Returns
    -------
    tuple of BlockLength
    """
    residuals = problem.trace_residuals(np.asarray(theta, dtype=float)[None, :], whitened=False)
    out = []
    for trace in problem.traces:
        dt = _sample_interval(trace)
        automatic = automatic_block_length(residuals[trace.label][0])
        n = trace.time_ms.size
        if block_ms is None:
            samples, chosen_by = automatic["samples"], "automatic"
        else:
            samples, chosen_by = int(min(n, max(1, round(block_ms / dt)))), "--block-ms"
        out.append(BlockLength(trace.label, samples, samples * dt, dt, n, chosen_by, automatic))
    return tuple(out)


# -- replicates ------------------------------------------------------------------------------------

def resampled_problem(problem: Problem, theta, blocks, rng) -> Problem:
    """The problem with its data replaced by one bootstrap replicate (see the module docstring).

    Parameters
    ----------
    problem : Problem
    theta : array_like, shape (ndim,)
        Natural values of the least-squares optimum.
    blocks : sequence of int
        Block length (samples) of each trace, in the order of ``problem.traces``.
    rng : numpy.random.Generator
        Draws the features targets' noise first, then each trace's block starts.
    """
    from .calibration import simulated_features

    theta = np.asarray(theta, dtype=float)[None, :]
    full = problem.full_parameters(theta)
    features = simulated_features(problem, full, rng)
    traces = []
    for trace, block in zip(problem.traces, blocks):
        fitted = problem.predicted_trace(full, trace)[0]
        residuals = trace.signal - fitted
        residuals = residuals - np.mean(residuals)
        indices = circular_block_indices(residuals.size, int(block), rng)
        traces.append(dataclasses.replace(trace, signal=fitted + residuals[indices]))
    return dataclasses.replace(problem, features=tuple(features), traces=tuple(traces))


@dataclass(frozen=True)
class BootstrapReplicate:
    """One refit of a resampled recording.

    Attributes
    ----------
    index : int
        Position in the bootstrap (with the seed it fixes every random number of the replicate).
    values : dict of str to float, or None
        The refit's varied parameters (natural units: rates 1/ms); None where the refit failed.
    derived : dict of str to float, or None
        t_c (ms, from the stimulus), t_half (ms), f_peak (signal units), impulse, ... of the refit.
    error : str or None
        Why the refit failed (one line).
    """

    index: int
    values: dict | None
    derived: dict | None
    error: str | None = None

    def summary(self) -> dict:
        """Plain-JSON form."""
        return dataclasses.asdict(self)


def run_replicate(spec_path, theta, blocks, seed: int, index: int) -> BootstrapReplicate:
    """Resample and refit one replicate.

    Parameters
    ----------
    spec_path : path
        The spec whose least-squares settings, bounds and constraints the refit uses.
    theta : sequence of float
        Natural values of the least-squares optimum (the fitted signal and the start).
    blocks : sequence of int
        Block length (samples) of each trace.
    seed : int
        The bootstrap's seed.
    index : int
        The replicate's position.
    """
    from .calibration import prepared_spec
    from .least_squares import fit_least_squares

    spec, prepared = prepared_spec(str(spec_path))
    problem = prepared.problem
    theta = np.asarray(theta, dtype=float)
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), int(index)]))
    replicate = resampled_problem(problem, theta, blocks, rng)
    try:
        least = fit_least_squares(replicate, method=spec.least_squares.method,
                                  start=problem.to_coordinates(theta))
    except TwitchfitError as error:
        return BootstrapReplicate(index, None, None, error.one_line())
    if not least.success or not np.all(np.isfinite(least.values)):
        return BootstrapReplicate(index, None, None, f"least squares failed: {least.message}")
    derived = problem.derived(least.values[None, :])
    return BootstrapReplicate(
        index, {name: float(v) for name, v in zip(problem.varied_names, least.values)},
        {name: finite_or_none(float(np.ravel(values)[0])) for name, values in derived.items()})


def run_bootstrap(spec_path, theta, blocks, n: int, seed: int, jobs: int = 1,
                  progress: bool = True) -> list:
    """Run ``n`` replicates (in ``jobs`` processes) and return them in index order.

    The numbers do not depend on ``jobs``: every replicate's random numbers come from
    ``(seed, index)``.
    """
    from .workers import run_all

    theta = [float(v) for v in theta]
    blocks = tuple(int(b) for b in blocks)
    arguments = [(str(spec_path), theta, blocks, seed, index) for index in range(n)]
    return run_all(run_replicate, arguments, jobs, "bootstrap refits", progress)


# -- the comparison --------------------------------------------------------------------------------

def _width(entry) -> float | None:
    if entry is None or entry.get("q05") is None or entry.get("q95") is None:
        return None
    return entry["q95"] - entry["q05"]


def _interval_entry(values) -> dict:
    from .sampling import describe_distribution

    stats = describe_distribution(values)
    return {key: stats[key] for key in ("median", "q05", "q95", "sd", "n")}


def compare_quantities(least_squares: dict, posterior: dict | None, bootstrap: dict) -> dict:
    """Per quantity: least-squares value, posterior and bootstrap intervals, their widths and ratio.

    Parameters
    ----------
    least_squares : dict of str to float
        The optimum's value of every quantity.
    posterior : dict of str to array_like, or None
        Posterior draws of every quantity (None where no posterior was sampled).
    bootstrap : dict of str to array_like
        The successful refits' values of every quantity.

    Returns
    -------
    dict of str to dict
        ``least_squares``, ``posterior`` (``median, q05, q95``, None without a posterior),
        ``bootstrap`` (``median, q05, q95, sd, n``), ``posterior_width_90``,
        ``bootstrap_width_90`` and ``width_ratio`` (bootstrap over posterior; None where a width is
        missing or the posterior's is zero).
    """
    from .sampling import describe_distribution

    out = {}
    for name, value in least_squares.items():
        post = None
        if posterior is not None and name in posterior:
            stats = describe_distribution(posterior[name])
            post = {key: stats[key] for key in ("median", "q05", "q95")}
        boot = _interval_entry(bootstrap.get(name, []))
        post_width, boot_width = _width(post), _width(boot)
        ratio = (boot_width / post_width if post_width and boot_width is not None else None)
        out[name] = {"least_squares": finite_or_none(value), "posterior": post,
                     "bootstrap": boot, "posterior_width_90": post_width,
                     "bootstrap_width_90": boot_width, "width_ratio": ratio}
    return out


def bootstrap_summary(result, blocks, replicates, seed: int, requested_block_ms=None) -> dict:
    """The plain-JSON result of a bootstrap (written as ``bootstrap.json``).

    Parameters
    ----------
    result : twitchfit.fit.pipeline.FitResult
        The normal fit of the spec: its least-squares optimum and posterior.
    blocks : tuple of BlockLength
    replicates : list of BootstrapReplicate
    seed : int
    requested_block_ms : float, optional
        The ``--block-ms`` given, if any.
    """
    problem = result.prepared.problem
    theta = result.least_squares.values
    least = {name: float(v) for name, v in zip(problem.varied_names, theta)}
    least.update({name: float(np.ravel(v)[0])
                  for name, v in problem.derived(theta[None, :]).items()})
    posterior = None
    if result.posterior is not None:
        post = result.posterior
        posterior = {name: post.samples[..., j] for j, name in enumerate(post.names)}
        posterior.update(post.derived)
    good = [r for r in replicates if r.error is None]
    draws = {name: np.array([r.values[name] if name in r.values else r.derived[name]
                             for r in good], dtype=float) for name in least}
    warnings = []
    failed = len(replicates) - len(good)
    if failed:
        warnings.append(f"{failed} of {len(replicates)} refits failed (see replicates[].error) and "
                        "are left out of the bootstrap intervals")
    if len(good) < 100:
        warnings.append(f"only {len(good)} successful refits: the 5 % and 95 % quantiles are "
                        "rough (use --n 200 or more)")
    noise = [name for name in problem.varied_names if name in NOISE_PARAMETERS]
    notes = ([f"the bootstrap intervals of {', '.join(noise)} say nothing: every block boundary "
              "starts the resampled noise afresh, which weakens its correlation (noise_ar1 "
              "biased low) and adds jumps (noise_sd biased high)"] if noise else [])
    units = result.summary()["units"]
    units = {**units["parameters"], **units["derived"]}
    quantities = compare_quantities(least, posterior, draws)
    for name, entry in quantities.items():
        entry["unit"] = units.get(name)
    spec = result.spec
    return {
        "study": "bootstrap", "spec": str(spec.path), "name": spec.name,
        "spec_sha256": spec.sha256, "method": METHOD, "seed": int(seed), "n": len(replicates),
        "n_failed": failed, "n_used": len(good), "interval": "90 % (5 % and 95 % quantiles)",
        "block_length": {"requested_ms": requested_block_ms,
                         "rule": AUTOMATIC_RULE if requested_block_ms is None
                         else "--block-ms, rounded to whole samples",
                         "targets": [block.summary() for block in blocks]},
        "fit": {"status": result.status,
                "noise": [{"target": t.label, "model": t.noise} for t in problem.traces],
                "posterior_sampled": result.posterior is not None,
                "warnings": list(result.warnings)},
        "quantities": quantities,
        "warnings": warnings, "notes": notes,
        "replicates": [r.summary() for r in replicates],
    }


# -- output ----------------------------------------------------------------------------------------

#: File names of a bootstrap folder.
BOOTSTRAP_JSON = "bootstrap.json"
BOOTSTRAP_FIGURE = "bootstrap.png"
BOOTSTRAP_REPORT = "report.html"


def write_bootstrap(summary: dict, folder) -> Path:
    """Write a bootstrap folder (``bootstrap.json``, ``bootstrap.png``, ``report.html``)
    atomically and return its path.

    Everything is written into a temporary folder next to ``folder`` and renamed into place when
    complete; an older folder of that name is replaced.
    """
    from ..files import partial_folder, publish_folder, write_json
    from ..plots import bootstrap_figure
    from ..results.report import figure_png
    from ..results.report.bootstrap import render_bootstrap_report

    final = Path(folder)
    png = figure_png(bootstrap_figure(summary))
    partial = partial_folder(final)
    try:
        write_json(summary, partial / BOOTSTRAP_JSON)
        (partial / BOOTSTRAP_FIGURE).write_bytes(png)
        (partial / BOOTSTRAP_REPORT).write_text(render_bootstrap_report(summary, png),
                                                encoding="utf-8")
        publish_folder(partial, final)
    except BaseException:
        shutil.rmtree(partial, ignore_errors=True)
        raise
    return final

