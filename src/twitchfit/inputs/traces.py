"""Force and calcium traces from instruments: reading and preprocessing.

Two readers return a :class:`Trace`, one signal on the record's own clock in physical units:

- :func:`read_csv_trace` reads a CSV with a time column, a signal column and optionally a
  stimulus-marker column.
- :func:`read_ddf` reads the text export (``.ddf``) of Aurora Scientific's Dynamic Muscle Control
  software (the layout that ropensci/workloopR's ``read_ddf`` also parses). Volts are turned into
  physical units with the file's calibration table, ``physical = (volts - offset) * scale``. The
  stimulus is the first rising edge of the ``Stim`` column.

:func:`read_trace` chooses between them. :func:`preprocess` turns a :class:`Trace` into a
:class:`PreparedTrace` ready for fitting. Time zero is put at the stimulus, and the mean of the
pre-stimulus segment (the passive force) is subtracted. It then keeps an optional window and can
down-sample by block averaging. Each step is recorded as a plain dict.

Times are in ms. Every problem with a file or an argument raises
:class:`~twitchfit.errors.DataError` naming the file, the field (column, header row or argument) and
the offending value. Nothing is repaired silently: samples are never reordered, dropped (apart from
a down-sampling remainder, which is recorded), interpolated or clipped. This module does no fitting
and no plotting.
"""
from __future__ import annotations

import hashlib
import inspect
import io
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import DataError
from .tables import check_cell_counts, check_unique_header, delimiter_hint

#: Units recognised as force; a ``.ddf`` force channel is found by these (case-sensitive: ``mN`` is
#: not ``MN``). ``g`` and ``mg`` are gram-force, as many force transducers are calibrated.
FORCE_UNITS = ("mN", "N", "uN", "\u00b5N", "\u03bcN", "g", "mg")

#: Units recognised as a calcium signal: concentrations, fluorescence ratios, or a photometer's
#: output.
CALCIUM_UNITS = ("nM", "uM", "\u00b5M", "\u03bcM", "mM", "ratio", "F/F0", "dF/F0", "a.u.", "V",
                 "mV")

#: The kinds of signal a trace can hold.
SIGNAL_KINDS = ("force", "calcium")

#: The units each kind of signal may be in.
SIGNAL_UNITS = {"force": FORCE_UNITS, "calcium": CALCIUM_UNITS}

#: The formats :func:`read_trace` dispatches on.
TRACE_FORMATS = ("csv", "ddf")

#: How :func:`read_ddf` turns a channel's volts into physical units (recorded in the trace
#: metadata).
DDF_CALIBRATION_FORMULA = "(volts - offset) * scale"

#: A trace holds a twitch only if, after the stimulus, the baseline-subtracted signal rises above the
#: pre-stimulus baseline by more than this many pre-stimulus standard deviations (see :func:`preprocess`).
#: For Gaussian noise, 5 sd is exceeded by chance about once in 3.5 million samples, so a flat or
#: pure-noise record is refused rather than fitted; a real twitch is tens to hundreds of sd high.
TWITCH_MIN_RISE_SD = 5.0

# Times within this many ms of a window edge or of the record's end count as on it (float round-off
# of s -> ms conversions is far below this; sampling intervals are far above it).
_TIME_TOLERANCE_MS = 1e-6


# --------------------------------------------------------------------------------------------------
# Result objects


@dataclass(frozen=True)
class Trace:
    """One recorded signal (force or calcium) on the record's clock, in physical units.

    Attributes
    ----------
    time_ms : ndarray, shape (n,), ms
        Sample times on the record's clock, strictly increasing. For a ``.ddf`` file this is
        ``sample / sample_rate``, so 0 is the record's first sample. For a CSV it is the file's time
        column, converted to ms.
    signal : ndarray, shape (n,)
        The signal in ``unit``.
    unit : str
        Physical unit of ``signal``, e.g. ``"mN"``. ``"unspecified"`` where a CSV does not say.
    signal_kind : str
        ``"force"`` or ``"calcium"``.
    stimulus_ms : float or None, ms
        Stimulus time on the record's clock (first rising edge of the marker), or None if the file
        has no marker.
    sample_rate_hz : float or None, Hz
        The sampling rate, or None where the samples are not evenly spaced.
    source : str
        Path of the file read.
    sha256 : str
        SHA-256 of the file's bytes, hex.
    channel : str
        The channel (``.ddf``) or column (CSV) the signal came from.
    metadata : dict
        Plain-JSON details: format, header, calibration, protocol, where the stimulus came from
        (``"stimulus_from"``), all stimulus times (``"stimulus_times_ms"``), and so on.
    """

    time_ms: np.ndarray
    signal: np.ndarray
    unit: str
    signal_kind: str
    stimulus_ms: float | None
    sample_rate_hz: float | None
    source: str
    sha256: str
    channel: str
    metadata: dict = field(default_factory=dict)

    def __post_init__(self):
        time = np.array(self.time_ms, dtype=np.float64)
        signal = np.array(self.signal, dtype=np.float64)
        if time.ndim != 1 or signal.shape != time.shape:
            raise DataError("time and signal must be 1-D arrays of one length, got shapes "
                            f"{time.shape} and {signal.shape}", file=self.source, field="signal",
                            value=signal.shape)
        if self.signal_kind not in SIGNAL_KINDS:
            raise DataError(f"signal kind must be one of {', '.join(SIGNAL_KINDS)}",
                            file=self.source, field="signal", value=self.signal_kind)
        time.setflags(write=False)
        signal.setflags(write=False)
        object.__setattr__(self, "time_ms", time)
        object.__setattr__(self, "signal", signal)

    @property
    def n_samples(self) -> int:
        """Number of samples."""
        return int(self.time_ms.shape[0])

    def summary(self) -> dict:
        """Plain-JSON description (no sample arrays)."""
        return {
            "source": self.source, "sha256": self.sha256, "channel": self.channel,
            "unit": self.unit, "signal_kind": self.signal_kind, "n_samples": self.n_samples,
            "start_ms": float(self.time_ms[0]), "end_ms": float(self.time_ms[-1]),
            "stimulus_ms": self.stimulus_ms, "sample_rate_hz": self.sample_rate_hz,
            "metadata": self.metadata,
        }


@dataclass(frozen=True)
class PreparedTrace:
    """A trace ready for fitting: time zero at the stimulus, baseline subtracted, windowed.

    Attributes
    ----------
    time_ms : ndarray, shape (m,), ms
        Time after the stimulus (negative before it).
    signal : ndarray, shape (m,)
        Signal minus ``baseline``, in ``trace.unit``.
    baseline : float
        The subtracted baseline, in ``trace.unit``: the mean of the pre-stimulus segment (for force,
        the passive force), or 0 when no baseline was subtracted.
    baseline_sd : float or None
        Sample standard deviation (ddof 1) of the pre-stimulus segment, a noise estimate for the
        original (not down-sampled) samples. None when no baseline was estimated.
    stimulus_ms : float, ms
        The stimulus time on the record's clock that became time zero.
    steps : list of dict
        What was done, in order. Each dict has a ``"step"`` key: ``stimulus``, ``baseline``,
        ``window`` and ``downsample``.
    trace : Trace
        The trace this was prepared from.
    """

    time_ms: np.ndarray
    signal: np.ndarray
    baseline: float
    baseline_sd: float | None
    stimulus_ms: float
    steps: list
    trace: Trace

    def __post_init__(self):
        for name in ("time_ms", "signal"):
            array = np.array(getattr(self, name), dtype=np.float64)
            array.setflags(write=False)
            object.__setattr__(self, name, array)

    @property
    def n_samples(self) -> int:
        """Number of prepared samples."""
        return int(self.time_ms.shape[0])

    @property
    def downsample_factor(self) -> int:
        """The block-averaging factor applied (1 if none)."""
        for step in self.steps:
            if step["step"] == "downsample":
                return int(step["factor"])
        return 1

    def summary(self) -> dict:
        """Plain-JSON description (no sample arrays)."""
        return {
            "source": self.trace.source, "sha256": self.trace.sha256, "channel": self.trace.channel,
            "unit": self.trace.unit, "signal_kind": self.trace.signal_kind,
            "n_samples": self.n_samples, "stimulus_ms": self.stimulus_ms,
            "baseline": self.baseline, "baseline_sd": self.baseline_sd,
            "steps": [dict(step) for step in self.steps],
        }


# --------------------------------------------------------------------------------------------------
# Shared helpers


def _check_signal_kind(signal, label):
    if signal not in SIGNAL_KINDS:
        raise DataError(f"signal must be one of {', '.join(SIGNAL_KINDS)}", file=label,
                        field="signal", value=signal)


def _read_text(path) -> tuple[str, str, str]:
    """Return ``(label, text, sha256)`` of a file; text is UTF-8, else Latin-1 (DMC on Windows)."""
    label = str(path)
    file_path = Path(path)
    if not file_path.exists():
        raise DataError("file not found", file=label, field="path", value=label)
    if file_path.is_dir():
        raise DataError("is a directory, not a file", file=label, field="path", value=label)
    try:
        data = file_path.read_bytes()
    except OSError as error:
        raise DataError(f"cannot read the file: {error}", file=label, field="path",
                        value=label) from None
    digest = hashlib.sha256(data).hexdigest()
    if b"\x00" in data:
        offset = data.index(b"\x00")
        raise DataError(f"binary data, not a text file (a NUL byte at offset {offset})", file=label,
                        field="path", value=label)
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = data.decode("latin-1")
    return label, text, digest


def _numeric(values, label, column, row_offset=1, row_name="row"):
    """Convert a column of strings to finite floats, or raise naming the first bad row and value."""
    strings = pd.Series(values, dtype=object)
    numbers = pd.to_numeric(strings.str.strip(), errors="coerce").to_numpy(dtype=np.float64)
    bad = ~np.isfinite(numbers)
    if bad.any():
        index = int(np.flatnonzero(bad)[0])
        raw = strings.iloc[index]
        what = "empty cell" if str(raw).strip() == "" else "not a finite number"
        raise DataError(f"{row_name} {index + row_offset}: {what}: {raw!r}", file=label,
                        field=column, value=raw)
    return numbers


def _check_increasing(time_ms, label, column, row_offset=1, row_name="row"):
    steps = np.diff(time_ms)
    if (steps <= 0).any():
        index = int(np.flatnonzero(steps <= 0)[0]) + 1
        raise DataError(f"times must increase strictly, but {row_name} {index + row_offset} has "
                        f"{float(time_ms[index])!r} after {float(time_ms[index - 1])!r}", file=label,
                        field=column, value=float(time_ms[index]))


def _rising_edges(marker) -> np.ndarray:
    """Indices where a marker becomes nonzero (a nonzero first sample counts as an edge)."""
    on = np.asarray(marker) != 0
    before = np.concatenate(([False], on[:-1]))
    return np.flatnonzero(on & ~before)


def _uniform_rate_hz(time_ms) -> float | None:
    """Sampling rate if the samples are evenly spaced (relative spread of intervals below 1e-6)."""
    if time_ms.shape[0] < 2:
        return None
    steps = np.diff(time_ms)
    interval = float(np.median(steps))
    if np.all(np.abs(steps - interval) <= 1e-6 * interval):
        return 1000.0 / interval
    return None


def _unit_from_column(name) -> str | None:
    match = re.search(r"[\(\[]\s*([^\)\]]+?)\s*[\)\]]\s*$", str(name))
    return match.group(1) if match else None


# --------------------------------------------------------------------------------------------------
# CSV


def read_csv_trace(path, time_column, signal_column, stimulus_column=None, time_unit="ms",
                   signal="force", unit=None) -> Trace:
    """Read one signal from a CSV file.

    Parameters
    ----------
    path : str or path-like
        The CSV file (comma separated, one header row).
    time_column : str
        Column of sample times, in ``time_unit``; must increase strictly.
    signal_column : str
        Column of the signal.
    stimulus_column : str, optional
        A stimulus-marker column: zero except at the stimulus. The first rising edge (a nonzero
        value after a zero, or a nonzero first value) is the stimulus time. Without it the trace has
        no stimulus and :func:`preprocess` needs one given explicitly.
    time_unit : {"ms", "s"}
        Unit of the time column; seconds are converted to ms.
    signal : {"force", "calcium"}
        What the signal is.
    unit : str, optional
        Physical unit of the signal. By default it is taken from a ``(unit)`` or ``[unit]`` suffix
        of the column name (``"force (mN)"``), else ``"unspecified"``. A unit that is given must be one
        of :data:`SIGNAL_UNITS` for ``signal``; a unit suffix of the time column (``"time (s)"``) must
        agree with ``time_unit``.

    Returns
    -------
    Trace

    Raises
    ------
    DataError
        If the file is missing, binary or not a CSV, has no rows, lacks a column, names a column twice,
        has a row with more or fewer cells than the header, holds an empty or non-numeric cell in a
        column used, has times that do not increase, or has a stimulus column that is zero throughout;
        or if ``time_unit``, ``signal`` or the unit is not one of the allowed values.
    """
    label = str(path)
    _check_signal_kind(signal, label)
    if time_unit not in ("ms", "s"):
        raise DataError("time unit must be 'ms' or 's'", file=label, field="time_unit",
                        value=time_unit)
    label, text, digest = _read_text(path)
    if not text.strip():
        raise DataError("the file is empty; expected a CSV header and rows", file=label, value=None)
    check_cell_counts(text, label)
    try:
        table = pd.read_csv(io.StringIO(text), dtype=str, keep_default_na=False, index_col=False)
    except (pd.errors.ParserError, ValueError) as error:
        raise DataError(f"not a well-formed CSV: {error}", file=label, value=None) from None
    check_unique_header(text, label)
    columns = [time_column, signal_column] + ([] if stimulus_column is None else [stimulus_column])
    for role, column in zip(("time_column", "signal_column", "stimulus_column"), columns):
        if column not in table.columns:
            raise DataError(f"no column {column!r} ({role}); the file has columns "
                            f"{', '.join(map(repr, table.columns))}{delimiter_hint(table.columns, ',')}",
                            file=label, field=role, value=column)
    if len(table) == 0:
        raise DataError("the table has a header but no rows", file=label, value=None)
    named_unit = _unit_from_column(time_column)
    if named_unit is not None and named_unit != time_unit:
        raise DataError(f"the column name gives the time unit {named_unit!r}, but time_unit is "
                        f"{time_unit!r}", file=label, field=str(time_column), value=named_unit)
    # Data rows are numbered from 1; row r is on line r + 1 of the file.
    time = _numeric(table[time_column], label, time_column)
    if time_unit == "s":
        time = time * 1000.0
    _check_increasing(time, label, time_column)
    values = _numeric(table[signal_column], label, signal_column)
    metadata = {"format": "csv", "time_column": time_column, "time_unit": time_unit,
                "signal_column": signal_column, "stimulus_column": stimulus_column,
                "n_samples": len(table)}
    stimulus_ms = None
    if stimulus_column is not None:
        marker = _numeric(table[stimulus_column], label, stimulus_column)
        edges = _rising_edges(marker)
        if edges.size == 0:
            raise DataError("no stimulus found: the stimulus column is zero in every row",
                            file=label, field=stimulus_column, value=None)
        stimulus_ms = float(time[edges[0]])
        metadata.update({"stimulus_from": "csv column",
                         "stimulus_times_ms": [float(t) for t in time[edges]]})
    if unit is None:
        unit = _unit_from_column(signal_column) or "unspecified"
    if unit != "unspecified" and unit not in SIGNAL_UNITS[signal]:
        raise DataError(f"unknown {signal} unit {unit!r} (known: {', '.join(SIGNAL_UNITS[signal])})",
                        file=label, field=str(signal_column), value=unit)
    return Trace(time_ms=time, signal=values, unit=str(unit), signal_kind=signal,
                 stimulus_ms=stimulus_ms, sample_rate_hz=_uniform_rate_hz(time), source=label,
                 sha256=digest, channel=str(signal_column), metadata=metadata)


# --------------------------------------------------------------------------------------------------
# Aurora Scientific DMC text export (.ddf)


def _find_line(lines, prefix, start=0):
    for index in range(start, len(lines)):
        if lines[index].strip().startswith(prefix):
            return index
    return None


def _parse_ddf_sections(lines, label):
    """Split a ddf file into header, calibration, comments, protocol and the data block."""
    first = lines[0].strip() if lines else ""
    if not re.match(r"DM[CA]", first):
        raise DataError("not an Aurora Scientific DMC data file: the first line should start with "
                        "'DMC' (e.g. 'DMCv5.3 Data File')", file=label, field="line 1", value=first)
    calibration_at = _find_line(lines, "Calibration Data")
    if calibration_at is None:
        raise DataError("no 'Calibration Data:' section", file=label, field="Calibration Data",
                        value=None)
    header = {}
    for line in lines[1:calibration_at]:
        if ":" in line:
            key, _, value = line.partition(":")
            header[key.strip()] = value.strip()
    calibration_rows = {}
    index = calibration_at + 1
    while index < len(lines):
        line = lines[index]
        stripped = line.strip()
        if (not stripped or stripped.startswith(("Test Comments", "Comments", "Protocol Array",
                                                 "Test Data"))):
            break
        cells = line.split("\t")
        calibration_rows[cells[0].strip()] = [cell.strip() for cell in cells[1:]]
        index += 1
    data_at = _find_line(lines, "Test Data", index)
    if data_at is None:
        raise DataError("no 'Test Data in Volts:' section", file=label, field="Test Data in Volts",
                        value=None)
    comments_at = _find_line(lines[:data_at], "Test Comments", index)
    protocol_at = _find_line(lines[:data_at], "Protocol Array", index)
    comments = ""
    if comments_at is not None:
        end = protocol_at if protocol_at is not None and protocol_at > comments_at else data_at
        comments = "\n".join(lines[comments_at + 1:end]).strip()
    protocol = []
    if protocol_at is not None:
        for line in lines[protocol_at + 1:data_at]:
            if line.strip():
                cells = [cell.strip() for cell in line.split("\t")]
                while cells and not cells[-1]:
                    cells.pop()
                protocol.append(cells)
    return header, calibration_rows, comments, protocol, data_at


def _calibration_row(rows, prefix, label):
    for name, values in rows.items():
        if name.startswith(prefix):
            return name, values
    raise DataError(f"the calibration table has no {prefix!r} row; it has rows "
                    f"{', '.join(map(repr, rows))}", file=label, field=prefix, value=None)


def _ddf_sample_rate(header, label):
    for key, value in header.items():
        if key.startswith("Sample Frequency"):
            try:
                rate = float(value)
            except ValueError:
                rate = math.nan
            if not (math.isfinite(rate) and rate > 0):
                raise DataError("the sample frequency must be a positive number", file=label,
                                field=key, value=value)
            return rate
    raise DataError("no 'Sample Frequency (Hz):' header line", file=label,
                    field="Sample Frequency (Hz)", value=None)


def _channel_listing(names, units):
    return ", ".join(f"{name} [{units.get(name) or 'no unit'}]" for name in names)


def _choose_channel(names, units, channel, signal, label):
    allowed = SIGNAL_UNITS[signal]
    if channel is not None:
        if channel not in names:
            raise DataError(f"no channel {channel!r}; the file has "
                            f"{_channel_listing(names, units)}", file=label, field="channel",
                            value=channel)
        unit = units.get(channel, "")
        if unit not in allowed:
            raise DataError(f"channel {channel} has unit {unit!r}, which is not a {signal} unit "
                            f"(known: {', '.join(allowed)})", file=label, field="Units", value=unit)
        return channel
    # The analog inputs (AI...) are the measurements; the AO channels are command outputs, which in
    # DMC files carry the same units (AO1 is the force command, in mN).
    inputs = [name for name in names if name.startswith("AI")] or list(names)
    candidates = [name for name in inputs if units.get(name, "") in allowed]
    if len(candidates) == 1:
        return candidates[0]
    how_many = "none" if not candidates else f"{len(candidates)} ({', '.join(candidates)})"
    raise DataError(f"cannot tell which channel is the {signal}: {how_many} of the input channels "
                    f"have a {signal} unit ({', '.join(allowed)}); the channels are "
                    f"{_channel_listing(names, units)}; name one with channel=", file=label,
                    field="channel", value=candidates or None)


def _calibration_number(values, index, row_name, channel, label):
    raw = values[index] if index < len(values) else ""
    try:
        number = float(raw)
    except ValueError:
        number = math.nan
    if not math.isfinite(number):
        raise DataError(f"calibration of channel {channel}: not a finite number: {raw!r}",
                        file=label, field=row_name, value=raw)
    return number


def read_ddf(path, channel=None, signal="force", stimulus_column="Stim") -> Trace:
    """Read one channel of an Aurora Scientific DMC text data file (``.ddf``).

    The file holds header lines (``DMCv5.x Data File``, ``Sample Frequency (Hz): 10000``, ...), a
    ``Calibration Data:`` table (tab-separated rows ``Channel``, ``Units``, ``Scale (units/V)``,
    ``Offset (volts)``, perhaps more such as ``TADs``, over channels ``AI0 AI1 ... AO0 AO1``),
    ``Test Comments:``, a ``Protocol Array:`` and then ``Test Data in Volts:`` with a tab-separated
    table headed ``Sample AI0 AI1 ... Stim``.

    Parameters
    ----------
    path : str or path-like
        The ``.ddf`` file.
    channel : str, optional
        The channel to read, e.g. ``"AI1"``. By default, the one analog input (``AI...``) whose unit
        is a force unit (:data:`FORCE_UNITS`), or a calcium unit (:data:`CALCIUM_UNITS`) for
        ``signal="calcium"``. The ``AO`` command channels are not considered, because DMC gives them
        the same units as the inputs.
    signal : {"force", "calcium"}
        What the channel holds.
    stimulus_column : str or None
        The stimulus-marker column (``"Stim"``); its first rising edge is the stimulus. None reads
        no stimulus (then :func:`preprocess` needs one given explicitly).

    Returns
    -------
    Trace
        ``time_ms = Sample / sample_rate * 1000``, and ``signal = (volts - offset) * scale`` in the
        channel's unit. The metadata hold the header, the whole calibration table (rows not applied,
        such as ``TADs``, included), the comments, the protocol and all stimulus times.

    Raises
    ------
    DataError
        If the file is missing or not a DMC file, a section or row is missing, the sample frequency
        or the channel's calibration is not a number, the channel cannot be chosen (none or several
        match, or the one named does not exist or has a unit of another kind), the data table is
        empty or holds an empty or non-numeric value in a column used, the samples do not increase,
        or there is no stimulus column or no stimulus in it.
    """
    label = str(path)
    _check_signal_kind(signal, label)
    label, text, digest = _read_text(path)
    lines = text.splitlines()
    header, rows, comments, protocol, data_at = _parse_ddf_sections(lines, label)
    sample_rate = _ddf_sample_rate(header, label)
    channel_row, names = _calibration_row(rows, "Channel", label)
    while names and not names[-1]:
        names.pop()
    if not names:
        raise DataError("the calibration table's Channel row names no channels (DMC files are "
                        f"tab-separated){delimiter_hint([channel_row], chr(9))}", file=label,
                        field="Channel", value=channel_row[:80])
    _, unit_values = _calibration_row(rows, "Units", label)
    units = {name: (unit_values[i] if i < len(unit_values) else "") for i, name in enumerate(names)}
    scale_row, scale_values = _calibration_row(rows, "Scale", label)
    offset_row, offset_values = _calibration_row(rows, "Offset", label)
    chosen = _choose_channel(names, units, channel, signal, label)
    position = names.index(chosen)
    scale = _calibration_number(scale_values, position, scale_row, chosen, label)
    offset = _calibration_number(offset_values, position, offset_row, chosen, label)
    if scale == 0.0:
        raise DataError(f"calibration of channel {chosen}: the scale is 0", file=label,
                        field=scale_row, value=scale)

    header_at = next((i for i in range(data_at + 1, len(lines)) if lines[i].strip()), None)
    if header_at is None or not lines[header_at].strip().startswith("Sample"):
        found = None if header_at is None else lines[header_at].strip()[:80]
        raise DataError("the test data should start with a header row 'Sample\\tAI0\\t...'",
                        file=label, field="Test Data in Volts", value=found)
    block = "\n".join(lines[header_at:])
    check_cell_counts(block, label, delimiter="\t", first_line=header_at + 1, row_name="data row")
    try:
        table = pd.read_csv(io.StringIO(block), sep="\t", dtype=str, keep_default_na=False,
                            index_col=False)
    except (pd.errors.ParserError, ValueError) as error:
        raise DataError(f"the test data table is malformed: {error}", file=label,
                        field="Test Data in Volts", value=None) from None
    table.columns = [str(column).strip() for column in table.columns]
    if len(table) == 0:
        raise DataError("the test data table has a header but no rows", file=label,
                        field="Test Data in Volts", value=None)
    needed = ["Sample", chosen] + ([] if stimulus_column is None else [stimulus_column])
    for column in needed:
        if column not in table.columns:
            raise DataError(f"the test data have no {column!r} column; they have "
                            f"{', '.join(table.columns)}", file=label, field=column, value=None)
    # Data rows are numbered from 1 (row 1 is the first sample after the header line).
    sample = _numeric(table["Sample"], label, "Sample", row_name="data row")
    _check_increasing(sample, label, "Sample", row_name="data row")
    volts = _numeric(table[chosen], label, chosen, row_name="data row")
    time_ms = sample / sample_rate * 1000.0
    values = (volts - offset) * scale

    calibration = {name: {row: (cells[i] if i < len(cells) else "") for row, cells in rows.items()
                          if row != "Channel"} for i, name in enumerate(names)}
    metadata = {
        "format": "ddf", "software": lines[0].strip(), "header": header,
        "sample_frequency_hz": sample_rate, "calibration": calibration,
        "calibration_formula": DDF_CALIBRATION_FORMULA, "scale": scale, "offset_volts": offset,
        "comments": comments, "protocol": protocol, "data_columns": list(table.columns),
        "stimulus_column": stimulus_column, "n_samples": len(table),
    }
    stimulus_ms = None
    if stimulus_column is not None:
        marker = _numeric(table[stimulus_column], label, stimulus_column, row_name="data row")
        edges = _rising_edges(marker)
        if edges.size == 0:
            raise DataError(f"no stimulus found: the {stimulus_column} column is zero in every row",
                            file=label, field=stimulus_column, value=None)
        stimulus_ms = float(time_ms[edges[0]])
        metadata.update({"stimulus_from": f"{stimulus_column} column",
                         "stimulus_times_ms": [float(t) for t in time_ms[edges]]})
    return Trace(time_ms=time_ms, signal=values, unit=units[chosen], signal_kind=signal,
                 stimulus_ms=stimulus_ms, sample_rate_hz=_uniform_rate_hz(time_ms), source=label,
                 sha256=digest, channel=chosen, metadata=metadata)


def read_trace(path, format=None, **options) -> Trace:
    """Read a trace with the reader for ``format``.

    Parameters
    ----------
    path : str or path-like
        The file.
    format : {"csv", "ddf"}, optional
        The file format; by default taken from the file's suffix (``.csv`` or ``.ddf``).
    **options
        Passed on to :func:`read_csv_trace` (``time_column``, ``signal_column``, ...) or
        :func:`read_ddf` (``channel``, ``signal``, ``stimulus_column``).

    Raises
    ------
    DataError
        If the format is unknown, an option is not one the reader takes, or the reader raises.
    """
    label = str(path)
    if format is None:
        format = Path(path).suffix.lower().lstrip(".")
    readers = {"csv": read_csv_trace, "ddf": read_ddf}
    if format not in readers:
        raise DataError(f"unknown trace format; expected one of {', '.join(TRACE_FORMATS)}",
                        file=label, field="format", value=format)
    reader = readers[format]
    try:
        inspect.signature(reader).bind(path, **options)
    except TypeError as error:
        raise DataError(f"bad options for the {format} reader: {error}", file=label,
                        field="options", value=sorted(options)) from None
    return reader(path, **options)


# --------------------------------------------------------------------------------------------------
# Preprocessing


def _finite_number(value, label, name):
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = math.nan
    if isinstance(value, bool) or not math.isfinite(number):
        raise DataError("must be a finite number", file=label, field=name, value=value)
    return number


def _check_twitch(trace: Trace, relative, values, baseline_sd: float, min_rise_sd: float) -> None:
    """The twitch check of :func:`preprocess`: DataError when the record holds no twitch."""
    after = values[relative >= 0.0]
    if after.size == 0:
        raise DataError("no sample at or after the stimulus, so no twitch to fit", file=trace.source,
                        field="window", value=None)
    rise = float(after.max())
    threshold = min_rise_sd * baseline_sd
    if not rise > threshold:
        raise DataError(f"no twitch: after the stimulus the signal rises at most {rise:.4g} {trace.unit} "
                        f"above the pre-stimulus baseline, not more than {min_rise_sd:g} x its noise sd "
                        f"({baseline_sd:.4g} {trace.unit}); check the stimulus time, the channel and the "
                        "signal's sign", file=trace.source, field=trace.channel, value=rise)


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
        The twitch check. With a pre-stimulus baseline, the largest baseline-subtracted sample at or after
        the stimulus (inside the window, before down-sampling) must exceed ``min_rise_sd`` times the
        baseline's standard deviation (default :data:`TWITCH_MIN_RISE_SD`, 5); otherwise the record holds
        no twitch (a flat line, pure noise, an inverted signal, or the wrong stimulus time or channel) and
        fitting it would only fit noise. The check changes no sample. None skips it; it is also skipped
        when no baseline is estimated (``baseline=None``), since there is then no noise level to compare
        with.

    Returns
    -------
    PreparedTrace

    Raises
    ------
    DataError
        If there is no stimulus, the stimulus lies outside the record, the pre-stimulus segment is
        too short for a baseline, the window is malformed, outside the record or empty, the record holds
        no twitch (``min_rise_sd``), or ``downsample`` is not a positive integer or exceeds the number of
        samples.
    """
    if not isinstance(trace, Trace):
        raise DataError("preprocess takes a Trace (from read_trace)", field="trace",
                        value=type(trace).__name__)
    label = trace.source
    time, signal = trace.time_ms, trace.signal
    steps = []

    if stimulus_time is not None:
        stimulus = _finite_number(stimulus_time, label, "stimulus_time")
        origin = "spec"
    elif trace.stimulus_ms is not None:
        stimulus = float(trace.stimulus_ms)
        origin = trace.metadata.get("stimulus_from", "file")
    else:
        raise DataError("no stimulus time: the file has no stimulus marker and none was given "
                        "(stimulus_time)", file=label, field="stimulus_time", value=None)
    if not (time[0] - _TIME_TOLERANCE_MS <= stimulus <= time[-1] + _TIME_TOLERANCE_MS):
        raise DataError(f"the stimulus at {stimulus!r} ms lies outside the record "
                        f"[{float(time[0])!r}, {float(time[-1])!r}] ms", file=label, field="stimulus_time",
                        value=stimulus)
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
        start = _finite_number(start, label, "window")
        end = _finite_number(end, label, "window")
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
        if (isinstance(downsample, bool) or not isinstance(downsample, (int, np.integer))
                or downsample < 1):
            raise DataError("downsample must be a positive integer", file=label, field="downsample",
                            value=downsample)
        factor = int(downsample)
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
