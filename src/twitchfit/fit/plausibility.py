"""Plausibility checks of a fit's optimum and data: a least-squares optimum on a bound, trace
residuals far above the noise, a record too long or too short, or sampled too coarsely or too
finely, for a twitch in the units stated.

Each returns :class:`~twitchfit.results.summary.CheckResult` entries; a failed one turns the status
``ok`` into ``check`` (:func:`twitchfit.fit.pipeline.fit_prepared`).

- **Bound** (:func:`bound_checks`): a varied parameter's least-squares value within
  :data:`BOUND_RELATIVE_TOLERANCE` of its min or max in the fitting coordinate (the logarithm for
  positive parameters), relative to ``max(1, |bound|)``. The data push past the allowed range: the
  bounds, the units or the model are wrong.
- **Trace residuals** (:func:`trace_residual_checks`): the rms residual at the optimum above
  :data:`RESIDUAL_NOISE_RATIO` times the stated ``noise_sd`` or, where the noise is fitted, the
  pre-stimulus noise (divided by the square root of the down-sampling factor).
- **Record length and sampling interval** (:func:`record_checks`): after conversion to ms, the
  record must span :data:`RECORD_SPAN_MS` and be sampled at a median interval within
  :data:`SAMPLING_INTERVAL_MS`; outside, ``time_unit`` is probably wrong.
"""
from __future__ import annotations

import math

import numpy as np

from ..results.summary import CheckResult
from .noise import pre_stimulus_segment

#: Relative distance (in the fitting coordinate) from a bound below which an optimum is on it.
BOUND_RELATIVE_TOLERANCE = 1e-6
#: An rms trace residual above this multiple of the noise level fails.
RESIDUAL_NOISE_RATIO = 1.5
#: (shortest, longest) plausible span of a twitch record, ms.
RECORD_SPAN_MS = (5.0, 60000.0)
#: (finest, coarsest) plausible median sampling interval of a twitch record, ms.
SAMPLING_INTERVAL_MS = (1e-3, 10.0)


def bound_checks(problem, least) -> list[CheckResult]:
    """Whether each varied parameter's least-squares optimum lies on one of its bounds.

    Parameters
    ----------
    problem : twitchfit.fit.problem.Problem
    least : twitchfit.fit.least_squares.LeastSquaresResult

    Returns
    -------
    list of CheckResult
        One per varied parameter with a finite bound: ``value`` the smaller relative distance to a
        bound in the fitting coordinate, ``threshold`` :data:`BOUND_RELATIVE_TOLERANCE`.
    """
    out = []
    coordinates = np.asarray(least.coordinates, dtype=float)
    for j, parameter in enumerate(problem.varied):
        u = float(coordinates[j])
        distances = []
        for side, bound in (("min", parameter.min), ("max", parameter.max)):
            if bound is None or not math.isfinite(bound):
                continue
            if parameter.log_scale and bound <= 0.0:
                continue
            bound_u = math.log(bound) if parameter.log_scale else float(bound)
            distances.append((abs(u - bound_u) / max(1.0, abs(bound_u)), side, bound))
        if not distances:
            continue
        distance, side, bound = min(distances)
        passed = bool(math.isfinite(u) and distance > BOUND_RELATIVE_TOLERANCE)
        value = float(least.values[j])
        if passed:
            sentence = (f"{parameter.name}: the least-squares optimum {value:.4g} is inside its "
                        "bounds")
        else:
            sentence = (f"{parameter.name}: the least-squares optimum {value:.4g} is on its {side} "
                        f"{bound:.4g}: the data push past the allowed range, so the bounds, the "
                        "units of the data (time_unit) or the model do not fit these data")
        out.append(CheckResult("bound", parameter.name, passed,
                               distance if math.isfinite(distance) else None,
                               BOUND_RELATIVE_TOLERANCE, sentence, {"side": side, "bound": bound}))
    return out


def trace_residual_checks(prepared, least) -> list[CheckResult]:
    """Whether the model describes each trace to within its noise at the least-squares optimum.

    Parameters
    ----------
    prepared : twitchfit.fit.pipeline.PreparedProblem
    least : twitchfit.fit.least_squares.LeastSquaresResult

    Returns
    -------
    list of CheckResult
        One per trace with a noise level to compare with (the stated ``noise_sd``, or the
        pre-stimulus noise where the noise is fitted): ``value`` the rms residual over that noise,
        ``threshold`` :data:`RESIDUAL_NOISE_RATIO`.
    """
    out = []
    problem = prepared.problem
    full = problem.full_parameters(np.asarray(least.values, dtype=float)[None, :])
    for trace, ready in zip(problem.traces, prepared.prepared_traces):
        model = problem.predicted_trace(full, trace)[0]
        rms = float(np.sqrt(np.mean((model - trace.signal) ** 2)))
        if trace.noise_sd is not None:
            # For AR(1) noise the stated noise_sd is the innovation sd; the residuals' own sd is
            # that over sqrt(1 - phi^2).
            sigma, phi = problem.trace_noise(full, trace)
            noise = float(sigma[0] / math.sqrt(1.0 - phi[0] ** 2))
            source = "the stated noise_sd"
        elif ready.baseline_sd:
            # Block averaging by a factor n divides independent noise by sqrt(n); correlated
            # noise less, so for AR(1) noise the block-averaged pre-stimulus segment is measured.
            noise = ready.baseline_sd / math.sqrt(ready.downsample_factor)
            if getattr(trace, "noise", "white") == "ar1" and ready.downsample_factor > 1:
                segment = pre_stimulus_segment(ready)
                noise = float(segment.std(ddof=1)) if segment.size >= 2 else noise
            source = "the pre-stimulus noise"
        else:
            continue
        ratio = rms / noise if noise > 0 else math.inf
        passed = bool(ratio <= RESIDUAL_NOISE_RATIO)
        where = f"rms residual {rms:.3g} is {ratio:.2f} x {source} {noise:.3g}"
        sentence = (f"{trace.label}: {where}" if passed else
                    f"{trace.label}: {where}: the model does not describe this trace to within "
                    "its noise (structure it cannot make, a wrong window or a wrong noise level)")
        out.append(CheckResult("trace_residuals", trace.label, passed,
                               ratio if math.isfinite(ratio) else None, RESIDUAL_NOISE_RATIO,
                               sentence, {"rms": rms, "noise": noise}))
    return out


def record_checks(prepared) -> list[CheckResult]:
    """Whether each trace's record length and sampling interval are plausible for a twitch in ms.

    Parameters
    ----------
    prepared : twitchfit.fit.pipeline.PreparedProblem

    Returns
    -------
    list of CheckResult
        Two per trace: ``record_length`` (``value`` the span of the fitted samples in ms,
        ``threshold`` the limit it broke, or the upper limit) and ``sampling_interval`` (``value``
        the record's median sampling interval in ms, before any down-sampling).
    """
    out = []
    for trace, ready in zip(prepared.problem.traces, prepared.prepared_traces):
        time = np.asarray(trace.time_ms, dtype=float)
        span = float(time[-1] - time[0]) if time.size else 0.0
        raw = np.asarray(ready.trace.time_ms, dtype=float)
        steps = np.diff(raw)
        interval = float(np.median(steps)) if steps.size else math.nan
        out.append(_range_check("record_length", trace.label, "the fitted record spans", span,
                                RECORD_SPAN_MS))
        out.append(_range_check("sampling_interval", trace.label,
                                "the record's median sampling interval is", interval,
                                SAMPLING_INTERVAL_MS))
    return out


def _range_check(name: str, subject: str, words: str, value: float, limits) -> CheckResult:
    low, high = limits
    passed = bool(math.isfinite(value) and low <= value <= high)
    threshold = low if math.isfinite(value) and value < low else high
    where = f"{subject}: {words} {value:.4g} ms"
    if passed:
        sentence = f"{where}, within {low:g}-{high:g} ms for a twitch"
    else:
        sentence = (f"{where}, outside {low:g}-{high:g} ms for a twitch: is time_unit right? "
                    "(a record in s read as ms, or in ms read as s, is off by 1000)")
    return CheckResult(name, subject, passed, value if math.isfinite(value) else None, threshold,
                       sentence, {"low": low, "high": high})
