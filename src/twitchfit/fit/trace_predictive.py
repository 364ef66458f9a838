"""Posterior predictive checks of trace targets: does a trace look like one the fitted model, with
its noise model, would have recorded?

For each of :data:`TRACE_PREDICTIVE_DRAWS` posterior draws ``theta_s`` a replicated trace
``y_rep_s`` is simulated from the likelihood (the model signal plus the trace's noise model, white
or AR(1): :meth:`twitchfit.fit.problem.Problem.simulate`, the simulation posterior.nc's
``posterior_predictive`` group uses). A discrepancy ``T(y, theta)`` depends on the data and on the
parameters (a *realised* discrepancy, Gelman, Meng & Stern 1996; Gelman et al., *Bayesian Data
Analysis*, 3rd ed., section 6.3): it is computed on the standardised residuals the noise model calls
independent, ``z = w / sigma`` (``w`` the residuals ``y - model(theta)``, whitened for AR(1) noise:
:meth:`~twitchfit.fit.problem.Problem.trace_residuals`; ``sigma`` the innovation sd). Both the data
and the replicate are compared at the same draw, ``T(y, theta_s)`` against ``T(y_rep_s, theta_s)``,
and the two-sided tail probability is ``2 min(P(T_rep >= T_obs), P(T_rep <= T_obs))`` over the
draws, capped at 1. The discrepancies (:data:`DISCREPANCIES`):

- ``chi_square``: ``sum z^2`` (dimensionless), chi-square with ``n`` dof under the model: residuals
  larger or smaller than the noise model allows (a stated noise_sd that is wrong, a misfit);
- ``lag1_autocorrelation``: the lag-1 autocorrelation of ``z`` (mean removed,
  :func:`twitchfit.fit.noise.autocorrelation`), about ``N(0, 1/n)`` under the model: structure the
  model cannot make (a twitch of another shape leaves runs of residuals of one sign) or correlated
  noise fitted as white.

Each fails below :data:`~twitchfit.fit.predictive.TAIL_PROBABILITY_LIMIT` (1 %). The draws and the
replicates' noise come from a generator seeded by the spec's mcmc seed (stream
:data:`TRACE_CHECK_STREAM`), so the result is reproducible byte for byte. Not for features targets:
those are :mod:`twitchfit.fit.predictive`.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..results.summary import CheckResult
from .noise import autocorrelation
from .predictive import TAIL_PROBABILITY_LIMIT
from .prior_draws import seeded_generator

#: Posterior draws (each with one replicated trace) behind the check.
TRACE_PREDICTIVE_DRAWS = 1000
#: The random stream (of the mcmc seed) of the choice of draws and the replicates' noise.
TRACE_CHECK_STREAM = 0x7472616365  # "trace" in ASCII
#: The name of the check in ``summary.json``.
CHECK_NAME = "trace_posterior_predictive"


def chi_square(z) -> np.ndarray:
    """``sum z^2`` of each row of standardised residuals ``z`` (m, n): dimensionless, (m,)."""
    z = np.atleast_2d(z)
    return np.sum(z * z, axis=1)


def lag1_autocorrelation(z) -> np.ndarray:
    """The lag-1 autocorrelation (mean removed) of each row of ``z`` (m, n): dimensionless, (m,)."""
    return np.array([autocorrelation(row, 1)[0] for row in np.atleast_2d(z)])


#: The discrepancy statistics: name, function of standardised residuals (m, n) -> (m,), and what
#: a failure says.
DISCREPANCIES = (
    ("chi_square", chi_square,
     "the residuals are larger or smaller than the noise model allows (a wrong noise level or a "
     "misfit)"),
    ("lag1_autocorrelation", lag1_autocorrelation,
     "the residuals are more (or less) correlated than the noise model allows: structure the "
     "model cannot make (a twitch of another shape) or a wrong noise model"),
)


def _standardised(problem, theta) -> list[np.ndarray]:
    """``w / sigma`` of every trace at natural values ``theta`` (m, ndim), one (m, n_k) each."""
    full = problem.full_parameters(theta)
    residuals = problem.trace_residuals(theta, whitened=True)
    return [residuals[trace.label] / problem.trace_noise(full, trace)[0][:, None]
            for trace in problem.traces]


def tail_probability(observed, replicated) -> float:
    """Two-sided tail probability ``2 min(P(T_rep >= T_obs), P(T_rep <= T_obs))``, capped at 1.

    Parameters
    ----------
    observed, replicated : array_like, shape (S,)
        ``T(y, theta_s)`` and ``T(y_rep_s, theta_s)``; pairs with a non-finite member are left out.

    Returns
    -------
    float
        NaN without a finite pair.
    """
    observed = np.asarray(observed, dtype=float)
    replicated = np.asarray(replicated, dtype=float)
    keep = np.isfinite(observed) & np.isfinite(replicated)
    if not keep.any():
        return float("nan")
    above = float(np.mean(replicated[keep] >= observed[keep]))
    below = float(np.mean(replicated[keep] <= observed[keep]))
    return min(1.0, 2.0 * min(above, below))


def trace_predictive_checks(problem, posterior, mcmc_seed: int,
                            n_draws: int = TRACE_PREDICTIVE_DRAWS) -> list[CheckResult]:
    """The posterior predictive check of every trace target (see the module docstring).

    Parameters
    ----------
    problem : twitchfit.fit.problem.Problem
    posterior : twitchfit.fit.sampling.PosteriorResult or None
        Its kept samples (``flat_samples()``) are drawn from; None (no posterior) gives no checks.
    mcmc_seed : int
        The spec's mcmc seed; the stream :data:`TRACE_CHECK_STREAM` of it chooses the draws and
        makes the replicates' noise.
    n_draws : int
        Posterior draws, each with one replicate (all kept samples when there are fewer).

    Returns
    -------
    list of CheckResult
        Per trace, one per discrepancy of :data:`DISCREPANCIES` (subject
        ``targets[i].<discrepancy>``): ``name`` :data:`CHECK_NAME`, ``value`` the two-sided tail
        probability, ``threshold`` :data:`~twitchfit.fit.predictive.TAIL_PROBABILITY_LIMIT`,
        ``details`` the observed and replicated discrepancies' means and ``n_draws``.
    """
    if posterior is None or not problem.traces:
        return []
    rng = seeded_generator(mcmc_seed, TRACE_CHECK_STREAM)
    samples = posterior.flat_samples()
    chosen = np.sort(rng.choice(samples.shape[0], size=min(n_draws, samples.shape[0]),
                                replace=False))
    theta = samples[chosen]
    with np.errstate(all="ignore"):
        observed = _standardised(problem, theta)
        simulated = list(problem.simulate(theta, rng).values())[len(problem.features):]
        replicated = [[] for _ in problem.traces]
        for s in range(theta.shape[0]):
            traces = tuple(replace(trace, signal=signal[s])
                           for trace, signal in zip(problem.traces, simulated))
            for k, z in enumerate(_standardised(replace(problem, traces=traces), theta[s:s + 1])):
                replicated[k].append(z[0])
    out = []
    for trace, z_obs, z_rep in zip(problem.traces, observed, replicated):
        z_rep = np.array(z_rep)
        for name, statistic, meaning in DISCREPANCIES:
            t_obs, t_rep = statistic(z_obs), statistic(z_rep)
            out.append(_check(trace.label, name, meaning, t_obs, t_rep, z_obs.shape[1]))
    return out


def _check(label: str, name: str, meaning: str, t_obs, t_rep, n: int) -> CheckResult:
    tail = tail_probability(t_obs, t_rep)
    subject = f"{label}.{name}"
    finite = bool(np.isfinite(tail))
    details = {"observed_mean": _mean(t_obs), "replicated_mean": _mean(t_rep),
               "n_draws": int(np.size(t_obs)), "n_samples": int(n)}
    if not finite:
        return CheckResult(CHECK_NAME, subject, False, None, TAIL_PROBABILITY_LIMIT,
                           f"{subject}: no posterior draw gives a finite discrepancy; the check "
                           "cannot pass", details)
    passed = tail >= TAIL_PROBABILITY_LIMIT
    where = (f"{name} of the standardised residuals {details['observed_mean']:.4g} (mean over "
             f"{details['n_draws']} posterior draws) against {details['replicated_mean']:.4g} in "
             f"replicated traces (two-sided tail probability {tail:.3g})")
    if passed:
        sentence = f"{subject}: the trace looks like one the fitted model records: {where}"
    else:
        sentence = (f"{subject}: the fitted model does not reproduce this trace: {where}, below "
                    f"{TAIL_PROBABILITY_LIMIT:g}: {meaning}")
    return CheckResult(CHECK_NAME, subject, bool(passed), float(tail), TAIL_PROBABILITY_LIMIT,
                       sentence, details)


def _mean(values) -> float | None:
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    return float(np.mean(values)) if values.size else None
