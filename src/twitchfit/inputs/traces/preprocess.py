"""Preparing a trace for fitting: :func:`preprocess`.

Time zero is put at the stimulus and the mean of the pre-stimulus segment (the passive force) is
subtracted. An optional window is then kept, a record without a twitch is refused (the no-twitch
rule, :data:`TWITCH_MIN_RISE_SD`), and the samples can be down-sampled by block averaging. Each step
is recorded as a plain dict in :attr:`PreparedTrace.steps`.

Times are in ms. Every problem raises :class:`~twitchfit.errors.DataError` naming the file, the
argument and the offending value. Nothing is repaired silently: samples are never reordered,
dropped (apart from a down-sampling remainder, which is recorded), interpolated or clipped.
"""
from __future__ import annotations

from ...checks import check_integer, check_number
from ...errors import DataError
from .types import PreparedTrace, Trace

#: A trace holds a twitch only if, after the stimulus, the baseline-subtracted signal rises above
#: the pre-stimulus baseline by more than this many pre-stimulus standard deviations (see
#: :func:`preprocess`). For Gaussian noise, 5 sd is exceeded by chance about once in 3.5 million
#: samples, so a flat or pure-noise record is refused rather than fitted; a real twitch is tens to
#: hundreds of sd high.
TWITCH_MIN_RISE_SD = 5.0

# Times within this many ms of a window edge or of the record's end count as on it (float round-off
# of s -> ms conversions is far below this; sampling intervals are far above it).
_TIME_TOLERANCE_MS = 1e-6


def _check_twitch(trace: Trace, relative, values, baseline_sd: float, min_rise_sd: float) -> None:
    """The twitch check of :func:`preprocess`: DataError when the record holds no twitch."""
    after = values[relative >= 0.0]
    if after.size == 0:
        raise DataError("no sample at or after the stimulus, so no twitch to fit",
                        file=trace.source, field="window", value=None)
    rise = float(after.max())
    threshold = min_rise_sd * baseline_sd
    if not rise > threshold:
        raise DataError(f"no twitch: after the stimulus the signal rises at most {rise:.4g} "
                        f"{trace.unit} above the pre-stimulus baseline, not more than "
                        f"{min_rise_sd:g} x its noise sd ({baseline_sd:.4g} {trace.unit}); "
                        "check the stimulus time, the channel and the signal's sign",
                        file=trace.source, field=trace.channel, value=rise)


def preprocess(trace: Trace, stimulus_time=None, window=None, baseline="pre_stimulus",
               downsample=None, min_rise_sd=TWITCH_MIN_RISE_SD) -> PreparedTrace:
    """Put time zero at the stimulus, subtract the baseline, cut a window and down-sample.

    Parameters
    ----------
    trace : Trace
        The trace to prepare (not modified).
    stimulus_time : float, optional, ms
        Stimulus time on the record's clock. It overrides the file's stimulus; it is required if the
        trace has none.
    window : (float, float), optional, ms
        ``[start, end]`` in ms after the stimulus; samples with ``start <= t <= end`` are kept. It
        must satisfy ``start < end`` and lie inside the record. By default the whole record is kept,
        pre-stimulus samples included.
    baseline : {"pre_stimulus", None}
        ``"pre_stimulus"`` subtracts the mean of all samples before the stimulus (at least 2 are
        needed) and records their SD. None subtracts nothing (baseline 0).
    downsample : int, optional
        Average consecutive blocks of this many samples (after windowing), times and signal alike. A
        remainder of fewer samples at the end is dropped, and the step records how many.
    min_rise_sd : float or None
        The twitch check. With a pre-stimulus baseline, the largest baseline-subtracted sample at or
        after the stimulus (inside the window, before down-sampling) must exceed ``min_rise_sd``
        times the baseline's standard deviation (default :data:`TWITCH_MIN_RISE_SD`, 5); otherwise
        the record holds no twitch (a flat line, pure noise, an inverted signal, or the wrong
        stimulus time or channel) and fitting it would only fit noise. The check changes no sample.
        None skips it; it is also skipped when no baseline is estimated (``baseline=None``), since
        there is then no noise level to compare with.

    Returns
    -------
    PreparedTrace

    Raises
    ------
    DataError
        If there is no stimulus, the stimulus lies outside the record, the pre-stimulus segment is
        too short for a baseline, the window is malformed, outside the record or empty, the record
        holds no twitch (``min_rise_sd``), or ``downsample`` is not a positive integer or exceeds
        the number of samples.
    """
    if not isinstance(trace, Trace):
        raise DataError("preprocess takes a Trace (from read_trace)", field="trace",
                        value=type(trace).__name__)
    label = trace.source
    time, signal = trace.time_ms, trace.signal
    steps = []

    if stimulus_time is not None:
        stimulus = check_number(stimulus_time, "stimulus_time", file=label, error=DataError)
        origin = "spec"
    elif trace.stimulus_ms is not None:
        stimulus = float(trace.stimulus_ms)
        origin = trace.metadata.get("stimulus_from", "file")
    else:
        raise DataError("no stimulus time: the file has no stimulus marker and none was given "
                        "(stimulus_time)", file=label, field="stimulus_time", value=None)
    if not (time[0] - _TIME_TOLERANCE_MS <= stimulus <= time[-1] + _TIME_TOLERANCE_MS):
        raise DataError(f"the stimulus at {stimulus!r} ms lies outside the record "
                        f"[{float(time[0])!r}, {float(time[-1])!r}] ms", file=label,
                        field="stimulus_time", value=stimulus)
    step = {"step": "stimulus", "time_ms": stimulus, "from": origin}
    if origin == "spec" and trace.stimulus_ms is not None:
        step["file_time_ms"] = float(trace.stimulus_ms)
    steps.append(step)
    relative = time - stimulus

    if baseline == "pre_stimulus":
        before = relative < 0.0
        count = int(before.sum())
        if count < 2:
            raise DataError(f"cannot estimate the baseline: {count} sample(s) before the stimulus "
                            f"at {stimulus!r} ms, at least 2 needed; pass baseline=None to "
                            "subtract none", file=label, field="baseline", value=count)
        segment = signal[before]
        baseline_value = float(segment.mean())
        baseline_sd = float(segment.std(ddof=1))
        steps.append({"step": "baseline", "method": "pre-stimulus mean", "value": baseline_value,
                      "sd": baseline_sd, "n_samples": count,
                      "segment_ms": [float(relative[before][0]), float(relative[before][-1])]})
    elif baseline is None:
        baseline_value, baseline_sd = 0.0, None
        steps.append({"step": "baseline", "method": "not subtracted", "value": 0.0, "sd": None,
                      "n_samples": 0, "segment_ms": None})
    else:
        raise DataError("baseline must be 'pre_stimulus' or None", file=label, field="baseline",
                        value=baseline)
    values = signal - baseline_value

    if window is not None:
        try:
            start, end = window
        except (TypeError, ValueError):
            raise DataError("window must be a pair [start, end] in ms after the stimulus",
                            file=label, field="window", value=window) from None
        start = check_number(start, "window", file=label, error=DataError)
        end = check_number(end, "window", file=label, error=DataError)
        if not start < end:
            raise DataError(f"window start must be below its end, got [{start!r}, {end!r}]",
                            file=label, field="window", value=[start, end])
        first, last = float(relative[0]), float(relative[-1])
        if start < first - _TIME_TOLERANCE_MS or end > last + _TIME_TOLERANCE_MS:
            raise DataError(f"window [{start!r}, {end!r}] ms lies outside the record, which spans "
                            f"[{first!r}, {last!r}] ms after the stimulus", file=label,
                            field="window", value=[start, end])
        keep = (relative >= start - _TIME_TOLERANCE_MS) & (relative <= end + _TIME_TOLERANCE_MS)
        if not keep.any():
            raise DataError(f"window [{start!r}, {end!r}] ms holds no sample", file=label,
                            field="window", value=[start, end])
        relative, values = relative[keep], values[keep]
        steps.append({"step": "window", "start_ms": start, "end_ms": end,
                      "n_samples": int(keep.sum())})

    if min_rise_sd is not None and baseline_sd is not None:
        _check_twitch(trace, relative, values, baseline_sd, float(min_rise_sd))

    if downsample is not None:
        factor = check_integer(downsample, "downsample", minimum=1, file=label, error=DataError,
                               name="downsample")
        blocks = relative.shape[0] // factor
        if blocks == 0:
            raise DataError(f"downsample factor {factor} exceeds the {relative.shape[0]} samples",
                            file=label, field="downsample", value=factor)
        used = blocks * factor
        dropped = int(relative.shape[0] - used)
        relative = relative[:used].reshape(blocks, factor).mean(axis=1)
        values = values[:used].reshape(blocks, factor).mean(axis=1)
        steps.append({"step": "downsample", "factor": factor, "method": "block average",
                      "n_samples": int(blocks), "dropped_samples": dropped})

    return PreparedTrace(time_ms=relative, signal=values, baseline=baseline_value,
                         baseline_sd=baseline_sd, stimulus_ms=stimulus, steps=steps, trace=trace)
