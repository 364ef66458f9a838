"""Model-free twitch timing, with the definitions of workloopR's ``isometric_timing``.

:func:`isometric_timing` reads the timing of a recorded twitch (or the rising phase of a pulse
train) straight off the samples, exactly as ropensci/workloopR's ``isometric_timing()`` does
(``R/analysis_functions.R`` of workloopR 1.1.3, Baliga & Senthivasan; after Ahn & Full 2002,
J. Exp. Biol. 205, 379-389):

- the stimulus is the first sample at the stimulus marker's maximum (R's ``which.max(Stim)``), and
  ``force_stim`` is the force at that sample, the reference of every set point;
- the peak is the first sample at the recording's maximum force (``which.max(Force)``, over the
  whole record, before the stimulus included);
- the force of set point X % is ``X / 100 * (force_peak - force_stim) + force_stim``;
- a rising set point is the *first* sample of the record whose force is strictly above that force,
  a relaxing set point the *last* such sample; no interpolation, so a set-point time is a sample
  time and is late (rising) or early (relaxing) by up to one sampling interval;
- defaults ``rising = (10, 90)``, ``relaxing = (90, 50)``; for a tetanus (here: a pulse train, more
  than one stimulus) there are no relaxing set points, as workloopR sets ``relaxing = c()``.

Times are on the record's own clock, absolute as workloopR reports them (``time_stim`` is not 0).
twitchfit's readers give ms; workloopR's ``read_ddf`` gives seconds and numbers rows from 1
(``Time = row / sample_frequency``), so its absolute times of a ``.ddf`` file are one sampling
interval later than twitchfit's ``Sample / rate`` (:func:`workloopr_clock` gives workloopR's
times of a trace). Intervals (time to peak, set points after the stimulus) are the same on either
clock. The forces are the file's, in its unit, not baseline-corrected.

This module computes from arrays and traces already read: no reading, no fitting (the model's
noise-robust set-point times are in :mod:`twitchfit.results.timing`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ...errors import DataError
from .text import rising_edges

#: workloopR's default set points of the rising phase, percent of ``force_peak - force_stim``.
DEFAULT_RISING = (10.0, 90.0)
#: workloopR's default set points of the relaxation phase, percent.
DEFAULT_RELAXING = (90.0, 50.0)
#: The phases a set point can belong to.
PHASES = ("rising", "relaxing")


def set_point_label(percent: float) -> str:
    """The set point as R writes it in a field name (``10``, ``12.5``): 15 significant digits."""
    return f"{percent:.15g}"


def check_set_points(values, phase: str, field: str | None = None, file: str | None = None):
    """Check the set points of one phase and return them as a tuple of floats.

    Parameters
    ----------
    values : iterable of float
        Percent of ``force_peak - force_stim``.
    phase : {"rising", "relaxing"}
        Rising set points must increase, relaxing ones decrease (the order force passes them).
    field : str, optional
        What the error names (default ``phase``), e.g. the option ``--rising``.
    file : str, optional
        The file the error names.

    Returns
    -------
    tuple of float

    Raises
    ------
    DataError
        If a value is not a finite number strictly between 0 and 100 (0 % is the force at the
        stimulus, 100 % the peak: workloopR's documentation excludes both), or the values repeat or
        are out of order.
    """
    field = field or phase
    points = []
    for value in values:
        try:
            number = float(value)
        except (TypeError, ValueError):
            raise DataError(f"set points must be numbers (percent), got {value!r}", file=file,
                            field=field, value=value) from None
        if not (math.isfinite(number) and 0.0 < number < 100.0):
            raise DataError(f"set points must lie strictly between 0 and 100 (percent of peak "
                            f"minus stimulus force), got {value!r}", file=file, field=field,
                            value=value)
        points.append(number)
    steps = np.diff(points)
    wrong = steps <= 0 if phase == "rising" else steps >= 0
    if wrong.any():
        order = "increase" if phase == "rising" else "decrease"
        given = ",".join(set_point_label(p) for p in points)
        raise DataError(f"{phase} set points must {order} strictly, in the order force passes them "
                        f"(e.g. {'10,90' if phase == 'rising' else '90,50'}), got {given}",
                        file=file, field=field, value=given)
    return tuple(points)


@dataclass(frozen=True)
class SetPoint:
    """One set point of the rising or relaxation phase.

    Attributes
    ----------
    phase : str
        ``"rising"`` or ``"relaxing"``.
    percent : float
        X, percent of ``force_peak - force_stim``.
    level : float, force unit
        ``X / 100 * (force_peak - force_stim) + force_stim``.
    index : int
        The sample: the first above ``level`` (rising) or the last above it (relaxing).
    time_ms : float, ms
        Its time on the record's clock.
    force : float, force unit
        Its force.
    """

    phase: str
    percent: float
    level: float
    index: int
    time_ms: float
    force: float

    @property
    def name(self) -> str:
        """``rising_10``, ``relaxing_50``: workloopR's field names without ``time_``/``force_``."""
        return f"{self.phase}_{set_point_label(self.percent)}"


@dataclass(frozen=True)
class IsometricTiming:
    """Model-free timing of an isometric twitch or the rise of a pulse train.

    Attributes
    ----------
    stimulus_index, peak_index : int
        Samples of the stimulus and of the peak.
    time_stim_ms, time_peak_ms : float, ms
        Their times on the record's clock.
    force_stim, force_peak : float, force unit
        The force at the stimulus (the reference) and the peak force.
    rising, relaxing : tuple of SetPoint
        In the order asked for; ``relaxing`` is empty for a pulse train.
    n_stimuli : int
        Stimuli in the marker (rising edges).
    pulse_train : bool
        Treated as a tetanus: relaxing set points were not computed.
    relaxing_requested : tuple of float
        The relaxing set points asked for (also when a pulse train dropped them).
    sample_interval_ms : float, ms
        Median interval between samples: the resolution of every time here.
    notes : tuple of str
        What a reader should know about these numbers (e.g. a peak before the stimulus).
    """

    stimulus_index: int
    peak_index: int
    time_stim_ms: float
    time_peak_ms: float
    force_stim: float
    force_peak: float
    rising: tuple
    relaxing: tuple
    n_stimuli: int
    pulse_train: bool
    relaxing_requested: tuple
    sample_interval_ms: float
    notes: tuple = ()

    @property
    def time_to_peak_ms(self) -> float:
        """``time_peak - time_stim``, ms (workloopR's vignette: "time to peak force")."""
        return self.time_peak_ms - self.time_stim_ms

    @property
    def set_points(self) -> tuple:
        """Rising then relaxing set points."""
        return tuple(self.rising) + tuple(self.relaxing)

    def workloopr_fields(self, sample_times=None) -> dict:
        """The result as workloopR's ``isometric_timing`` names its columns, in its order.

        ``time_stim, force_stim, time_peak, force_peak``, then ``time_rising_X, force_rising_X``
        per rising set point and ``time_relaxing_X, force_relaxing_X`` per relaxing one.

        Parameters
        ----------
        sample_times : ndarray, shape (n,), optional
            The time of every sample on the clock wanted, e.g. :func:`workloopr_clock` (seconds,
            as workloopR reports them). Default: the record's times in ms.

        Returns
        -------
        dict of str to float
        """
        def clock(index, time_ms):
            return time_ms if sample_times is None else float(sample_times[index])

        out = {"time_stim": clock(self.stimulus_index, self.time_stim_ms),
               "force_stim": self.force_stim,
               "time_peak": clock(self.peak_index, self.time_peak_ms),
               "force_peak": self.force_peak}
        for point in self.set_points:
            out[f"time_{point.name}"] = clock(point.index, point.time_ms)
            out[f"force_{point.name}"] = point.force
        return out

    def summary(self) -> dict:
        """Plain-JSON form: the workloopR fields (ms, record clock) and times after the stimulus."""
        points = []
        for point in self.set_points:
            entry = {"name": point.name, "phase": point.phase, "percent": point.percent,
                     "level": point.level, "sample": point.index, "time_ms": point.time_ms,
                     "after_stimulus_ms": point.time_ms - self.time_stim_ms, "force": point.force}
            if point.phase == "relaxing":
                entry["after_peak_ms"] = point.time_ms - self.time_peak_ms
            points.append(entry)
        return {"stimulus_sample": self.stimulus_index, "peak_sample": self.peak_index,
                "time_to_peak_ms": self.time_to_peak_ms, "set_points": points,
                "n_stimuli": self.n_stimuli, "pulse_train": self.pulse_train,
                "relaxing_requested": list(self.relaxing_requested),
                "sample_interval_ms": self.sample_interval_ms, "notes": list(self.notes)}


def _array(values, name, label):
    try:
        array = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        raise DataError("must be an array of numbers", file=label, field=name, value=None) from None
    if array.ndim != 1 or array.shape[0] < 2:
        raise DataError("must be a 1-D array of at least 2 samples", file=label, field=name,
                        value=array.shape)
    if not np.isfinite(array).all():
        raise DataError("must hold finite numbers only", file=label, field=name,
                        value=float(array[~np.isfinite(array)][0]))
    return array


def isometric_timing(time_ms, force, stimulus, rising=DEFAULT_RISING, relaxing=DEFAULT_RELAXING,
                     pulse_train=None, label=None) -> IsometricTiming:
    """Timing of a twitch from its samples, with workloopR's ``isometric_timing`` definitions.

    Parameters
    ----------
    time_ms : array_like, shape (n,), ms
        Sample times on the record's clock, strictly increasing.
    force : array_like, shape (n,), force unit
        The force (not baseline-corrected: the force at the stimulus is the reference).
    stimulus : array_like, shape (n,)
        The stimulus marker, zero except at stimuli. The stimulus is its first sample at its
        maximum (``which.max``); for a 0/1 marker, the first stimulus.
    rising : sequence of float
        Rising set points, percent, increasing, each in (0, 100).
    relaxing : sequence of float
        Relaxing set points, percent, decreasing, each in (0, 100).
    pulse_train : bool, optional
        Treat the record as a tetanus (no relaxing set points). Default: when the marker has more
        than one stimulus (rising edge).
    label : str, optional
        The file, named by errors.

    Returns
    -------
    IsometricTiming

    Raises
    ------
    DataError
        If the arrays are not 1-D finite arrays of one length, the times do not increase, the
        marker has no stimulus (never above 0), the force never exceeds its value at the stimulus,
        or a set point is invalid (:func:`check_set_points`).
    """
    time = _array(time_ms, "time", label)
    force = _array(force, "force", label)
    marker = _array(stimulus, "stimulus", label)
    if not force.shape == time.shape == marker.shape:
        raise DataError("time, force and stimulus must have one length", file=label,
                        field="force", value=(time.shape[0], force.shape[0], marker.shape[0]))
    if (np.diff(time) <= 0).any():
        raise DataError("times must increase strictly", file=label, field="time", value=None)
    rising = check_set_points(rising, "rising", file=label)
    relaxing = check_set_points(relaxing, "relaxing", file=label)
    if not marker.max() > 0:
        raise DataError("no stimulus: the stimulus marker is never above 0", file=label,
                        field="stimulus", value=float(marker.max()))
    n_stimuli = int(rising_edges(marker > 0).size)
    if pulse_train is None:
        pulse_train = n_stimuli > 1

    stim = int(np.argmax(marker))
    peak = int(np.argmax(force))
    force_stim, force_peak = float(force[stim]), float(force[peak])
    if not force_peak > force_stim:
        raise DataError(f"no twitch: the force never exceeds its value at the stimulus "
                        f"({force_stim:g} at {time[stim]:g} ms)", file=label, field="force",
                        value=force_stim)
    notes = []
    if peak < stim:
        notes.append(f"the peak force ({force_peak:g} at {time[peak]:g} ms) comes before the "
                     f"stimulus ({time[stim]:g} ms); workloopR's definition takes it all the same")
    if pulse_train and relaxing:
        notes.append(f"a pulse train or tetanus ({n_stimuli} stimulus edge(s) in the marker): "
                     "rising set points only, as workloopR drops the relaxing ones of a tetanus")

    def set_point(phase, percent):
        # workloopR: rising * (peak - stim) + stim, with rising = X / 100.
        level = percent / 100.0 * (force_peak - force_stim) + force_stim
        above = np.flatnonzero(force > level)
        index = int(above[0] if phase == "rising" else above[-1])
        if phase == "rising" and index < stim:
            notes.append(f"the first sample above the {set_point_label(percent)} % force comes "
                         f"before the stimulus (at {time[index]:g} ms)")
        return SetPoint(phase, percent, float(level), index, float(time[index]),
                        float(force[index]))

    rising_points = tuple(set_point("rising", p) for p in rising)
    relaxing_points = () if pulse_train else tuple(set_point("relaxing", p) for p in relaxing)
    return IsometricTiming(
        stimulus_index=stim, peak_index=peak, time_stim_ms=float(time[stim]),
        time_peak_ms=float(time[peak]), force_stim=force_stim, force_peak=force_peak,
        rising=rising_points, relaxing=relaxing_points, n_stimuli=n_stimuli,
        pulse_train=bool(pulse_train), relaxing_requested=relaxing,
        sample_interval_ms=float(np.median(np.diff(time))), notes=tuple(notes))


def workloopr_clock(trace) -> np.ndarray:
    """The time of every sample of a trace as workloopR gives it, in seconds.

    workloopR works in seconds. Its ``read_ddf`` puts data row r (counted from 1) at ``r /
    sample_frequency``; a CSV a user turns into a ``muscle_stim`` with ``as_muscle_stim`` keeps its
    ``Time`` column, which workloopR requires in seconds.

    Parameters
    ----------
    trace : Trace
        From :func:`~twitchfit.inputs.traces.read_trace`.

    Returns
    -------
    ndarray, shape (n,), s
        ``(arange(n) + 1) / rate`` for a ``.ddf`` file, ``time_ms / 1000`` otherwise.
    """
    if trace.metadata.get("format") == "ddf":
        return (np.arange(trace.n_samples) + 1.0) / float(trace.metadata["sample_frequency_hz"])
    return trace.time_ms / 1000.0


def trace_timing(trace, rising=DEFAULT_RISING, relaxing=DEFAULT_RELAXING) -> IsometricTiming:
    """:func:`isometric_timing` of a trace as read (not preprocessed: no baseline subtracted).

    The stimulus marker is rebuilt from the reader's stimulus times (its rising edges), a 0/1
    marker as DMC writes and workloopR's ``as_muscle_stim`` requires, so the stimulus is the first
    one. More than one stimulus, or a ``.ddf`` protocol whose first stimulus line is
    ``Stimulus-Tetanus`` (what makes workloopR's ``read_ddf`` return a tetanus), makes it a pulse
    train: rising set points only.

    Parameters
    ----------
    trace : Trace
    rising, relaxing : sequence of float
        Set points, percent.

    Returns
    -------
    IsometricTiming

    Raises
    ------
    DataError
        If the trace has no stimulus (no marker column, or one that is zero throughout), or as
        :func:`isometric_timing`.
    """
    times = trace.metadata.get("stimulus_times_ms") or []
    if trace.stimulus_ms is None or not times:
        raise DataError("no stimulus: timing is counted from the stimulus, and the file has no "
                        "stimulus marker (name its column)", file=trace.source,
                        field="stimulus_column", value=trace.metadata.get("stimulus_column"))
    marker = np.zeros(trace.n_samples)
    marker[np.searchsorted(trace.time_ms, np.asarray(times, dtype=float))] = 1.0
    # workloopR's read_ddf makes a tetanus of a file whose protocol's first stimulus line says so.
    protocol = [cells[1] for cells in trace.metadata.get("protocol", []) if len(cells) > 1
                and cells[1].startswith("Stim")]
    tetanus = bool(protocol) and protocol[0] == "Stimulus-Tetanus"
    timing = isometric_timing(trace.time_ms, trace.signal, marker, rising, relaxing,
                              pulse_train=True if tetanus or len(times) > 1 else None,
                              label=trace.source)
    notes = list(timing.notes)
    dropped = trace.metadata.get("trailing_zero_rows")
    levels = [point.level for point in timing.set_points]
    if dropped and levels and min(levels) <= 0.0:
        notes.append(f"the reader left out {dropped['n_rows']} final all-zero row(s); workloopR "
                     "keeps them, and with a set-point force at or below 0 its relaxing times "
                     "would then differ")
    offset = trace.metadata.get("offset_volts")
    if offset:
        shift = 2.0 * float(offset) * float(trace.metadata["scale"])
        notes.append(f"the calibration offset is {offset:g} V: workloopR's read_ddf computes "
                     f"(volts + offset) * scale where twitchfit subtracts it, so its forces are "
                     f"{shift:+g} {trace.unit} from these; the times are the same")
    return replace(timing, notes=tuple(notes))
