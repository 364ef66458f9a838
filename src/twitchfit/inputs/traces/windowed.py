"""Reading only a window of a long recording: :func:`read_trace_window`.

A 10-minute record at 10 kHz has 6 million rows, of which a fit uses a few thousand around one
stimulus. :func:`read_trace_window` keeps only the rows whose time, counted from the file's first
stimulus, lies in ``read_window = [start, end]`` ms (``start < 0 < end``: the samples before the
stimulus give the baseline and the noise model). It reads the file in three steps, in bounded
memory:

1. the header and the first data rows are parsed by the format's own reader (so every check of
   the columns, units and calibration is the usual one);
2. PyArrow's streaming CSV reader (``pyarrow.csv.open_csv``, a block of a few MB at a time) reads
   the time and stimulus columns only, up to the row past the window's end, and finds the rows to
   keep;
3. one pass over the bytes computes the SHA-256 of the whole file (recorded as for a full read) and
   cuts out the text of those rows, which the format's reader then parses: the values are those of a
   full read, row for row.

Rows after the window are never parsed, so a bad cell there is not reported; a bad cell inside the
window is reported with its row number in the file. Whenever the file does not fit the quick way
(PyArrow is not installed, a time or stimulus cell before the window's end is empty or not a number,
the times do not increase, blank lines, a column missing, NUL bytes), the file is read whole by the
format's reader, which names the problem or whose trace is then cut to the window: the same values,
only slower.

Times are in ms. Not for preprocessing: :func:`~.preprocess.preprocess` still puts time zero at the
stimulus, subtracts the baseline (the mean of the kept pre-stimulus rows) and cuts the fit window.
"""
from __future__ import annotations

import csv
import hashlib
from collections import deque
from dataclasses import replace
from pathlib import Path

import numpy as np

from ...errors import DataError
from .csv import csv_trace_from_text, read_csv_trace
from .ddf import ddf_data_header_line, ddf_trace_from_text, read_ddf
from .preprocess import time_pair
from .text import uniform_rate_hz
from .types import Trace, check_signal_kind

#: Bytes PyArrow parses at a time (a read needs a few times this beyond the rows it keeps).
BLOCK_BYTES = 4 << 20

#: The most header bytes of a ``.ddf`` file looked at for its ``Test Data`` table.
_MAX_HEADER_BYTES = 1 << 20

#: Data rows given to the format's reader with the header, to check the columns before streaming.
_PROBE_ROWS = 2


class _NotQuick(Exception):
    """The file does not fit the quick way: read it whole instead."""


def check_read_window(read_window, label: str) -> tuple[float, float]:
    """``read_window`` as ``(start, end)`` in ms after the first stimulus, with ``start < 0 < end``.

    Raises
    ------
    DataError
        Naming ``read_window`` and the value, if it is not such a pair of finite numbers.
    """
    start, end = time_pair(read_window, "read_window", label)
    if not start < 0.0 < end:
        raise DataError(f"read_window must hold the stimulus (start < 0 < end, in ms after it; the "
                        f"samples before it give the baseline), got [{start!r}, {end!r}]",
                        file=label, field="read_window", value=[start, end])
    return start, end


def read_trace_window(path, format, read_window, **options) -> Trace:
    """Read the rows of a trace file within ``read_window`` of its first stimulus.

    Parameters
    ----------
    path : str or path-like
        A CSV or ``.ddf`` file.
    format : {"csv", "ddf"}
        Its format.
    read_window : (float, float), ms
        ``[start, end]`` after the first stimulus of the file's marker column, ``start < 0 < end``;
        the rows with ``start <= t - stimulus <= end`` are kept.
    **options
        The reader's options, as for :func:`~.csv.read_csv_trace` or :func:`~.ddf.read_ddf`; the
        marker column (``stimulus_column``) must be given (for a ``.ddf`` file it is ``"Stim"`` by
        default).

    Returns
    -------
    Trace
        The kept rows, with the values a full read gives for them; ``sha256`` is that of the whole
        file, ``metadata["read_window"]`` records the window and the rows kept (``first_row``,
        ``last_row``, numbered from 1 as in the reader's messages), and ``n_samples`` and
        ``stimulus_times_ms`` count the kept rows only.

    Raises
    ------
    DataError
        If ``read_window`` is malformed, no marker column is named, the file has no stimulus, or the
        reader refuses the file or a kept row (naming its row in the file).
    """
    label = str(path)
    start, end = check_read_window(read_window, label)
    signal = options.get("signal", "force")
    check_signal_kind(signal, label)
    stimulus_column = options.get("stimulus_column", "Stim" if format == "ddf" else None)
    if stimulus_column is None:
        raise DataError("read_window counts from the file's first stimulus, so the file needs a "
                        "stimulus marker column (stimulus_column)", file=label,
                        field="stimulus_column", value=None)
    try:
        return _quick(Path(path), label, format, (start, end), stimulus_column, options)
    except _NotQuick:
        return _whole_then_cut(path, label, format, (start, end), options)


def _full_reader(format):
    return read_csv_trace if format == "csv" else read_ddf


def _from_text(format, label, text, digest, options):
    if format == "csv":
        return csv_trace_from_text(label, text, digest, options["time_column"],
                                   options["signal_column"], options.get("stimulus_column"),
                                   options.get("time_unit", "ms"), options.get("signal", "force"),
                                   options.get("unit"))
    return ddf_trace_from_text(label, text, digest, options.get("channel"),
                               options.get("signal", "force"),
                               options.get("stimulus_column", "Stim"))


def _window_metadata(trace: Trace, window, first_row: int, last_row: int, how: str) -> dict:
    start, end = window
    return {**trace.metadata, "n_samples": int(trace.time_ms.shape[0]),
            "read_window": {"start_ms": start, "end_ms": end, "first_row": first_row,
                            "last_row": last_row, "n_rows": last_row - first_row + 1,
                            "read": how}}


def _whole_then_cut(path, label, format, window, options) -> Trace:
    """The slow way: the whole file through its reader, then the rows of the window."""
    trace = _full_reader(format)(path, **options)
    if trace.stimulus_ms is None:  # pragma: no cover - the readers refuse a marker without one
        raise DataError("no stimulus found", file=label, field="stimulus_column", value=None)
    relative = trace.time_ms - trace.stimulus_ms
    rows = np.flatnonzero((relative >= window[0]) & (relative <= window[1]))
    first, last = int(rows[0]), int(rows[-1])
    kept = slice(first, last + 1)
    time_ms = trace.time_ms[kept]
    metadata = dict(trace.metadata)
    if "stimulus_times_ms" in metadata:
        metadata["stimulus_times_ms"] = [t for t in metadata["stimulus_times_ms"]
                                         if time_ms[0] <= t <= time_ms[-1]]
    trace = replace(trace, time_ms=time_ms, signal=trace.signal[kept],
                    sample_rate_hz=uniform_rate_hz(time_ms), metadata=metadata)
    return replace(trace, metadata=_window_metadata(trace, window, first + 1, last + 1, "whole"))


def _decode(data: bytes) -> str:
    """Bytes as :func:`~.text.read_text` decodes them (UTF-8, else Latin-1)."""
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError:
        return data.decode("latin-1")


def _head_lines(path: Path, format) -> tuple[list[bytes], int]:
    """The file's first lines through the data table's header row and :data:`_PROBE_ROWS` rows
    after it (each with its line end), and the index of that header row."""
    lines = []
    size = 0
    header_at = 0 if format == "csv" else None
    with open(path, "rb") as stream:
        while header_at is None or len(lines) <= header_at + _PROBE_ROWS:
            line = stream.readline()
            if not line or b"\x00" in line:
                raise _NotQuick
            lines.append(line)
            size += len(line)
            if size > _MAX_HEADER_BYTES:
                raise _NotQuick
            if header_at is None:
                text_lines = _decode(b"".join(lines)).splitlines()
                found = ddf_data_header_line(text_lines)
                # the header row is found once the line after it has been read
                if found is not None and found < len(text_lines) - 1:
                    header_at = found
    return lines, header_at


def _column_names(header_line: bytes, format) -> list[str]:
    text = _decode(header_line).rstrip("\r\n")
    if format == "csv":
        return next(csv.reader([text]))
    return text.split("\t")


def _column_index(names: list[str], wanted: str, format) -> int:
    matches = [i for i, name in enumerate(names)
               if (name.strip() if format == "ddf" else name) == wanted]
    if len(matches) != 1:
        raise _NotQuick
    return matches[0]


def _scan(path: Path, offset: int, format, names, time_index, marker_index, to_ms, window):
    """Stream the time and marker columns; return ``(first, last, stimulus)``: the data rows to
    keep (from 0) and the stimulus time (ms)."""
    try:
        from pyarrow import csv as arrow_csv
        from pyarrow import float64
    except ImportError:
        raise _NotQuick from None
    start, end = window
    read_options = arrow_csv.ReadOptions(block_size=BLOCK_BYTES, skip_rows=1,
                                         column_names=[f"c{i}" for i in range(len(names))])
    parse_options = arrow_csv.ParseOptions(delimiter="," if format == "csv" else "\t",
                                           ignore_empty_lines=False)
    convert_options = arrow_csv.ConvertOptions(
        include_columns=[f"c{time_index}", f"c{marker_index}"],
        column_types={f"c{time_index}": float64(), f"c{marker_index}": float64()})
    kept = deque()  # (first row, times) of the blocks that may hold the window's start
    row = 0
    previous_time, previous_on = -np.inf, False
    stimulus = None
    with open(path, "rb") as stream:
        stream.seek(offset)
        try:
            reader = arrow_csv.open_csv(stream, read_options=read_options,
                                        parse_options=parse_options,
                                        convert_options=convert_options)
            for batch in reader:
                time_cells, marker_cells = batch.column(0), batch.column(1)
                if time_cells.null_count or marker_cells.null_count:
                    raise _NotQuick
                time = to_ms(time_cells.to_numpy())
                marker = marker_cells.to_numpy()
                if time.size == 0:
                    continue
                if not (np.isfinite(time).all() and np.isfinite(marker).all()):
                    raise _NotQuick
                if not (time[0] > previous_time and (np.diff(time) > 0).all()):
                    raise _NotQuick
                if stimulus is None:
                    on = marker != 0
                    edges = np.flatnonzero(on & ~np.concatenate(([previous_on], on[:-1])))
                    kept.append((row, time))
                    if edges.size:
                        stimulus = float(time[edges[0]])
                    else:
                        while kept and kept[0][1][-1] < time[0] + start:
                            kept.popleft()
                if stimulus is not None:
                    if not kept or kept[-1][0] != row:
                        kept.append((row, time))
                    if time[-1] > stimulus + end:
                        break
                previous_time, previous_on = time[-1], bool(marker[-1] != 0)
                row += time.size
        except (OSError, ValueError) as error:  # pyarrow.ArrowInvalid is a ValueError
            raise _NotQuick from error
    if stimulus is None:
        raise _NotQuick
    rows = np.concatenate([np.arange(first, first + times.size) for first, times in kept])
    times = np.concatenate([times for _, times in kept])
    inside = np.flatnonzero((times - stimulus >= start) & (times - stimulus <= end))
    return int(rows[inside[0]]), int(rows[inside[-1]]), stimulus


def _digest_and_lines(path: Path, first_line: int, last_line: int) -> tuple[str, bytes]:
    """The SHA-256 of the whole file, and the bytes of its lines ``first_line`` to ``last_line``
    (counted from 0, line ends included)."""
    digest = hashlib.sha256()
    pieces = []
    line = 0  # the line the current chunk starts in
    collecting = done = False
    with open(path, "rb") as stream:
        for chunk in iter(lambda: stream.read(1 << 20), b""):
            digest.update(chunk)
            if b"\x00" in chunk:
                raise _NotQuick
            if done:
                continue
            position = 0
            if not collecting:
                count = chunk.count(b"\n")
                if line + count < first_line:
                    line += count
                    continue
                for _ in range(first_line - line):
                    position = chunk.index(b"\n", position) + 1
                line, collecting = first_line, True
            needed = last_line - line + 1
            if chunk.count(b"\n", position) < needed:
                line += chunk.count(b"\n", position)
                pieces.append(chunk[position:])
                continue
            stop = position
            for _ in range(needed):
                stop = chunk.index(b"\n", stop) + 1
            pieces.append(chunk[position:stop])
            done = True
    return digest.hexdigest(), b"".join(pieces)


def _quick(path: Path, label: str, format, window, stimulus_column, options) -> Trace:
    if format not in ("csv", "ddf") or not path.is_file():
        raise _NotQuick
    lines, header_at = _head_lines(path, format)
    head = b"".join(lines[:header_at + 1])
    try:
        # without the marker: the first rows hold no stimulus
        probe = _from_text(format, label, _decode(b"".join(lines)), "",
                           {**options, "stimulus_column": None})
    except DataError:
        raise _NotQuick from None
    names = _column_names(lines[header_at], format)
    time_name = options["time_column"] if format == "csv" else "Sample"
    time_index = _column_index(names, time_name, format)
    marker_index = _column_index(names, stimulus_column, format)
    if format == "csv":
        factor = 1000.0 if options.get("time_unit", "ms") == "s" else None
        rate = None
    else:
        factor, rate = None, probe.metadata["sample_frequency_hz"]

    def to_ms(values):
        # the readers' own arithmetic, so the times are equal bit for bit
        if rate is not None:
            return values / rate * 1000.0
        return values * factor if factor is not None else values

    header_offset = len(head) - len(lines[header_at])
    first, last, _ = _scan(path, header_offset, format, names, time_index, marker_index, to_ms,
                           window)
    digest, rows = _digest_and_lines(path, header_at + 1 + first, header_at + 1 + last)
    try:
        trace = _from_text(format, label, _decode(head + rows), digest, options)
    except DataError:
        raise _NotQuick from None  # read whole, so that the message names the row in the file
    expected = last - first + 1 - trace.metadata.get("trailing_zero_rows", {}).get("n_rows", 0)
    if trace.time_ms.shape[0] != expected:
        raise _NotQuick  # blank lines or quoted line breaks: rows are not lines
    metadata = dict(trace.metadata)
    if "trailing_zero_rows" in metadata:
        zero = dict(metadata["trailing_zero_rows"])
        zero["data_rows"] = [row + first for row in zero["data_rows"]]
        metadata["trailing_zero_rows"] = zero
    trace = replace(trace, metadata=metadata)
    return replace(trace, metadata=_window_metadata(trace, window, first + 1, last + 1, "window"))
