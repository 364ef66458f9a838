"""Preparing a trace for fitting: :func:`preprocess`.

Time zero is put at the stimulus, instrument artifacts are dropped (see below), and the mean of the
pre-stimulus segment (the passive force) is subtracted. An optional window is then kept, a record
without a twitch is refused (the no-twitch rule, :data:`TWITCH_MIN_RISE_SD`), and the samples can be
down-sampled by block averaging. Each step is recorded as a plain dict in
:attr:`PreparedTrace.steps`; a step that changed what the user asked for or dropped samples also
carries a ``"warning"`` sentence, which the fit reports among its warnings.

Artifacts (step ``"artifacts"``, recorded only when something is dropped):

- final rows exactly zero in every column, which Aurora Scientific's DMC can write at the end of an
  export; the reader leaves them out and records them (``trace.metadata["trailing_zero_rows"]``),
  and this step lists them;
- single-sample discontinuities: a sample that differs from both neighbours by more than
  :data:`ARTIFACT_JUMP_SD` (20) noise sds while the two neighbours agree with each other, and each
  with its own outer neighbour, within :data:`ARTIFACT_NEIGHBOUR_SD` (5) noise sds: the signal is
  locally flat but for that one sample. At the first (last) sample: it differs from the next
  (previous) one by more than 20 sds, and the next two (previous two) pairs agree within 5.
  The noise sd is estimated robustly from the pre-stimulus segment, ``1.4826 * MAD(diff) /
  sqrt(2)`` of its first differences, so a spike or a drift there does not inflate it. A twitch is
  smooth on the sampling scale, so its samples never qualify; a spike on the steep rise, where the
  neighbours differ by more than 5 sds, is not detected. Two adjacent bad samples are not detected
  either.

Times are in ms. Every problem raises :class:`~twitchfit.errors.DataError` naming the file, the
argument and the offending value. Nothing is repaired silently: samples are never reordered or
interpolated; dropped artifacts, a window clipped to the record's end and a down-sampling remainder
are recorded as steps.
"""
from __future__ import annotations

import numpy as np

from ...checks import check_integer, check_number
from ...errors import DataError
from .types import PreparedTrace, Trace

#: A trace holds a twitch only if, after the stimulus, the baseline-subtracted signal rises above
#: the pre-stimulus baseline by more than this many pre-stimulus standard deviations (see
#: :func:`preprocess`). For Gaussian noise, 5 sd is exceeded by chance about once in 3.5 million
#: samples, so a flat or pure-noise record is refused rather than fitted; a real twitch is tens to
#: hundreds of sd high.
TWITCH_MIN_RISE_SD = 5.0

#: A sample is a single-sample discontinuity when it differs from both neighbours by more than this
#: many noise sds (and they agree, :data:`ARTIFACT_NEIGHBOUR_SD`). For Gaussian noise a 20 sd jump
#: never happens by chance; a stimulus artifact or a dropped bit gives hundreds.
ARTIFACT_JUMP_SD = 20.0

#: ... while its two neighbours agree with each other within this many noise sds (the difference
#: of two noisy samples has sd sqrt(2), so 5 sds is about 3.5 of its own sds).
ARTIFACT_NEIGHBOUR_SD = 5.0

# Times within this many ms of a window edge or of the record's end count as on it (float round-off
# of s -> ms conversions is far below this; sampling intervals are far above it).
_TIME_TOLERANCE_MS = 1e-6


#: The end of the too-few-pre-stimulus-samples message for callers of :func:`preprocess` (the fit
#: pipeline, which has no such option, replaces it by the spec key to check).
BASELINE_NONE_HINT = "; pass baseline=None to subtract none"


def time_pair(value, field: str, label: str) -> tuple[float, float]:
    """``value`` as a pair ``(start, end)`` of finite numbers (ms after the stimulus).

    Raises
    ------
    DataError
        Naming ``label`` (the file), ``field`` and the value, if it is not such a pair.
    """
    try:
        start, end = value
    except (TypeError, ValueError):
        raise DataError(f"{field} must be a pair [start, end] in ms after the stimulus",
                        file=label, field=field, value=value) from None
    return (check_number(start, field, file=label, error=DataError),
            check_number(end, field, file=label, error=DataError))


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


def robust_noise_sd(values) -> float | None:
    """A noise sd that spikes and drifts do not inflate: ``1.4826 MAD(diff(values)) / sqrt(2)``.

    Parameters
    ----------
    values : array_like
        A segment without a twitch (the pre-stimulus samples), in signal units.

    Returns
    -------
    float or None
        In signal units; None for fewer than 3 samples.
    """
    values = np.asarray(values, dtype=float)
    if values.size < 3:
        return None
    steps = np.diff(values)
    return float(1.4826 * np.median(np.abs(steps - np.median(steps))) / np.sqrt(2.0))


def single_sample_artifacts(signal, noise_sd, jump_sd=ARTIFACT_JUMP_SD,
                            neighbour_sd=ARTIFACT_NEIGHBOUR_SD) -> np.ndarray:
    """Indices of single-sample discontinuities (the rule in the module docstring).

    Parameters
    ----------
    signal : array_like, shape (n,)
        The samples, in signal units.
    noise_sd : float
        The noise sd, in signal units (> 0).
    jump_sd, neighbour_sd : float
        The thresholds, in noise sds.

    Returns
    -------
    ndarray of int
        Sorted indices; empty when there are fewer than 3 samples.
    """
    x = np.asarray(signal, dtype=float)
    if x.size < 3 or not noise_sd > 0.0:
        return np.zeros(0, dtype=int)
    jump, agree = jump_sd * noise_sd, neighbour_sd * noise_sd
    padded = np.pad(x, 2, constant_values=np.nan)
    n = x.size

    def near(first, second):
        # True where the samples agree, or where one of them lies beyond the record.
        with np.errstate(invalid="ignore"):
            return ~(np.abs(first - second) > agree)

    left2, left, right, right2 = (padded[offset:offset + n] for offset in (0, 1, 3, 4))
    interior = ((np.abs(x - left) > jump) & (np.abs(x - right) > jump) & near(left, right)
                & near(left2, left) & near(right, right2))
    interior[[0, -1]] = False
    found = set(np.flatnonzero(interior).tolist())
    beyond = np.append(x, np.nan)
    if abs(x[0] - x[1]) > jump and near(x[1], x[2]) and near(x[2], beyond[3]):
        found.add(0)
    before = np.insert(x, 0, np.nan)
    if abs(x[-1] - x[-2]) > jump and near(x[-2], x[-3]) and near(x[-3], before[-4]):
        found.add(n - 1)
    return np.asarray(sorted(found), dtype=int)


def _drop_artifacts(trace: Trace, relative, signal, artifact_sd):
    """The artifacts step: (relative, signal, step or None) with the artifacts dropped."""
    zero_rows = trace.metadata.get("trailing_zero_rows")
    before = relative < 0.0
    noise = robust_noise_sd(signal[before]) if artifact_sd is not None else None
    spikes = (single_sample_artifacts(signal, noise, jump_sd=float(artifact_sd))
              if noise is not None and noise > 0.0 else np.zeros(0, dtype=int))
    if not zero_rows and spikes.size == 0:
        return relative, signal, None
    step = {"step": "artifacts", "trailing_zero_rows": 0 if not zero_rows else
            int(zero_rows["n_rows"]), "spikes_ms": [float(relative[i]) for i in spikes],
            "spike_values": [float(signal[i]) for i in spikes], "noise_sd": noise,
            "rule": ("final all-zero rows (no spike search: artifact_sd is None)"
                     if artifact_sd is None else
                     f"final all-zero rows; samples more than {float(artifact_sd):g} noise sds "
                     f"from both neighbours that agree within {ARTIFACT_NEIGHBOUR_SD:g}")}
    parts = []
    if zero_rows:
        first_row, last_row = zero_rows["data_rows"]
        rows = f"row {first_row}" if first_row == last_row else f"rows {first_row}-{last_row}"
        parts.append(f"{zero_rows['n_rows']} final all-zero row(s) (data {rows}, an export "
                     "artifact)")
    if spikes.size:
        times = ", ".join(f"{t:.4g}" for t in step["spikes_ms"][:5])
        more = "" if spikes.size <= 5 else f" and {spikes.size - 5} more"
        parts.append(f"{spikes.size} single-sample spike(s) more than {float(artifact_sd):g} noise "
                     f"sds from both neighbours (at {times}{more} ms after the stimulus)")
    step["warning"] = f"dropped {' and '.join(parts)} from {trace.source}"
    keep = np.ones(relative.shape[0], dtype=bool)
    keep[spikes] = False
    step["n_samples"] = int(keep.sum())
    return relative[keep], signal[keep], step


def preprocess(trace: Trace, stimulus_time=None, window=None, baseline="pre_stimulus",
               downsample=None, min_rise_sd=TWITCH_MIN_RISE_SD,
               artifact_sd=ARTIFACT_JUMP_SD) -> PreparedTrace:
    """Put time zero at the stimulus, drop artifacts, subtract the baseline, cut a window and
    down-sample.

    Parameters
    ----------
    trace : Trace
        The trace to prepare (not modified).
    stimulus_time : float, optional, ms
        Stimulus time on the record's clock. It overrides the file's stimulus; it is required if the
        trace has none.
    window : (float, float), optional, ms
        ``[start, end]`` in ms after the stimulus; samples with ``start <= t <= end`` are kept. It
        must satisfy ``start < end`` and overlap the record; a window reaching past either end of
        the record is clipped to it (recorded in the step, with a warning). By default the whole
        record is kept, pre-stimulus samples included.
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
    artifact_sd : float or None
        Drop single-sample discontinuities more than this many robust pre-stimulus noise sds from
        both neighbours (default :data:`ARTIFACT_JUMP_SD`; the rule is in the module docstring).
        None keeps every sample. Final all-zero rows, left out by the reader, are recorded either
        way. Needs at least 3 pre-stimulus samples; with fewer, no spike is looked for.

    Returns
    -------
    PreparedTrace

    Raises
    ------
    DataError
        If there is no stimulus, the stimulus lies outside the record, the pre-stimulus segment is
        too short for a baseline, the window is malformed, entirely outside the record or empty, the
        record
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
    if artifact_sd is not None:
        artifact_sd = check_number(artifact_sd, "artifact_sd", positive=True, file=label,
                                   error=DataError)
    relative, signal, step = _drop_artifacts(trace, relative, signal, artifact_sd)
    if step is not None:
        steps.append(step)

    if baseline == "pre_stimulus":
        before = relative < 0.0
        count = int(before.sum())
        if count < 2:
            raise DataError(f"cannot estimate the baseline: {count} sample(s) before the stimulus "
                            f"at {stimulus!r} ms, at least 2 needed{BASELINE_NONE_HINT}",
                            file=label, field="baseline", value=count)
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
        start, end = time_pair(window, "window", label)
        if not start < end:
            raise DataError(f"window start must be below its end, got [{start!r}, {end!r}]",
                            file=label, field="window", value=[start, end])
        first, last = float(relative[0]), float(relative[-1])
        if start > last + _TIME_TOLERANCE_MS or end < first - _TIME_TOLERANCE_MS:
            raise DataError(f"window [{start!r}, {end!r}] ms lies outside the record, which spans "
                            f"[{first!r}, {last!r}] ms after the stimulus", file=label,
                            field="window", value=[start, end])
        keep = (relative >= start - _TIME_TOLERANCE_MS) & (relative <= end + _TIME_TOLERANCE_MS)
        if not keep.any():
            raise DataError(f"window [{start!r}, {end!r}] ms holds no sample", file=label,
                            field="window", value=[start, end])
        relative, values = relative[keep], values[keep]
        step = {"step": "window", "start_ms": start, "end_ms": end, "n_samples": int(keep.sum())}
        clipped_start = start < first - _TIME_TOLERANCE_MS
        clipped_end = end > last + _TIME_TOLERANCE_MS
        if clipped_start or clipped_end:
            step.update(start_ms=max(start, first), end_ms=min(end, last),
                        requested_ms=[start, end])
            step["warning"] = (f"the window [{start:g}, {end:g}] ms reaches past the record, which "
                               f"spans [{first:g}, {last:g}] ms after the stimulus; clipped to "
                               f"[{step['start_ms']:g}, {step['end_ms']:g}] ms")
        steps.append(step)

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
