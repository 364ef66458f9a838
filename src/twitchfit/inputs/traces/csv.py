"""CSV traces: :func:`read_csv_trace` reads one signal from a CSV, :func:`write_trace_csv` writes.

The reader takes a time column, a signal column and optionally a stimulus-marker column (zero
except at the stimulus). The writer writes a frame such as one of
:func:`twitchfit.model.synthetic.synthetic_twitch` with a fixed number format, so the same frame
always gives the same bytes.

Times are in ms (a time column in s is converted). Every problem with a file or an argument raises
:class:`~twitchfit.errors.DataError` naming the file, the column or argument and the offending
value.
"""
from __future__ import annotations

import io
import re
from pathlib import Path

import pandas as pd

from ...errors import DataError
from ..tables import (
    check_cell_counts,
    check_unique_header,
    decimal_comma_hint,
    delimiter_hint,
)
from .text import (
    check_increasing,
    numeric_column,
    read_text,
    rising_edges,
    trailing_zero_rows,
    uniform_rate_hz,
)
from .types import SIGNAL_UNITS, Trace, check_signal_kind

#: Number format of :func:`write_trace_csv`: ten significant digits, far below any noise level used.
CSV_FLOAT_FORMAT = "%.10g"


def _unit_from_column(name) -> str | None:
    match = re.search(r"[\(\[]\s*([^\)\]]+?)\s*[\)\]]\s*$", str(name))
    return match.group(1) if match else None


def _check_delimiter(text: str, label: str, time_column) -> None:
    """Refuse a file separated by something else than ',' (``;`` or tabs, often with decimal
    commas) before its rows are counted against a one-column header."""
    lines = text.splitlines()
    header = lines[0] if lines else ""
    hint = delimiter_hint([header], ",") if "," not in header else ""
    if hint:
        cells = [cell for line in lines[1:21] for cell in re.split(r"[;\t|]", line)]
        raise DataError(f"no column {time_column!r} (time_column); the file has columns "
                        f"{header!r}{hint}{decimal_comma_hint(cells)}", file=label,
                        field="time_column", value=time_column)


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
        Physical unit of the signal (a spec's ``signal_unit``). The header rule: a column name
        ending in a unit in parentheses or brackets, ``"force (mN)"`` or ``"force [mN]"``, gives
        the unit (nothing else in a name is read as one: ``force_mN`` is just a name). Given both,
        they must agree; given neither, the unit is ``"unspecified"``. A unit must be one of
        :data:`SIGNAL_UNITS` for ``signal``; a unit suffix of the time column (``"time (s)"``)
        must agree with ``time_unit``.

    Returns
    -------
    Trace

    Raises
    ------
    DataError If the file is missing, binary or not a CSV, has no rows, lacks a column, names a
    column twice, has a row with more or fewer cells than the header, holds an empty or non-numeric
    cell in a column used, has times that do not increase, or has a stimulus column that is zero
    throughout;
        or if ``time_unit``, ``signal`` or the unit is not one of the allowed values, or the unit
        given contradicts the one in the signal column's name.
    """
    label = str(path)
    check_signal_kind(signal, label)
    if time_unit not in ("ms", "s"):
        raise DataError("time unit must be 'ms' or 's'", file=label, field="time_unit",
                        value=time_unit)
    label, text, digest = read_text(path)
    return csv_trace_from_text(label, text, digest, time_column, signal_column, stimulus_column,
                               time_unit, signal, unit)


def csv_trace_from_text(label, text, digest, time_column, signal_column, stimulus_column=None,
                        time_unit="ms", signal="force", unit=None) -> Trace:
    """:func:`read_csv_trace` of a file's text already read (``label``, ``text`` and ``digest`` as
    :func:`~.text.read_text` returns them); the other arguments as for :func:`read_csv_trace`,
    already checked."""
    if not text.strip():
        raise DataError("the file is empty; expected a CSV header and rows", file=label, value=None)
    _check_delimiter(text, label, time_column)
    check_cell_counts(text, label)
    try:
        table = pd.read_csv(io.StringIO(text), dtype=str, keep_default_na=False, index_col=False)
    except (pd.errors.ParserError, ValueError) as error:
        raise DataError(f"not a well-formed CSV: {error}", file=label, value=None) from None
    check_unique_header(text, label)
    columns = [time_column, signal_column] + ([] if stimulus_column is None else [stimulus_column])
    for role, column in zip(("time_column", "signal_column", "stimulus_column"), columns):
        if column not in table.columns:
            hint = delimiter_hint(table.columns, ",")
            raise DataError(f"no column {column!r} ({role}); the file has columns "
                            f"{', '.join(map(repr, table.columns))}{hint}",
                            file=label, field=role, value=column)
    if len(table) == 0:
        raise DataError("the table has a header but no rows", file=label, value=None)
    # A final row (or rows) that is exactly zero in every column is an export artifact: it is left
    # out of the trace and recorded, and preprocess() lists it as a step.
    zero_rows = trailing_zero_rows(table)
    artifact = None
    if zero_rows:
        artifact = {"n_rows": zero_rows, "data_rows": [len(table) - zero_rows + 1, len(table)],
                    "rule": "final rows exactly zero in every column"}
        table = table.iloc[:len(table) - zero_rows]
    named_unit = _unit_from_column(time_column)
    if named_unit is not None and named_unit != time_unit:
        raise DataError(f"the column name gives the time unit {named_unit!r}, but time_unit is "
                        f"{time_unit!r}", file=label, field=str(time_column), value=named_unit)
    # Data rows are numbered from 1; row r is on line r + 1 of the file.
    time = numeric_column(table[time_column], label, time_column)
    if time_unit == "s":
        time = time * 1000.0
    check_increasing(time, label, time_column)
    values = numeric_column(table[signal_column], label, signal_column)
    metadata = {"format": "csv", "time_column": time_column, "time_unit": time_unit,
                "signal_column": signal_column, "stimulus_column": stimulus_column,
                "n_samples": len(table)}
    if artifact is not None:
        metadata["trailing_zero_rows"] = artifact
    stimulus_ms = None
    if stimulus_column is not None:
        marker = numeric_column(table[stimulus_column], label, stimulus_column)
        edges = rising_edges(marker)
        if edges.size == 0:
            raise DataError("no stimulus found: the stimulus column is zero in every row",
                            file=label, field=stimulus_column, value=None)
        stimulus_ms = float(time[edges[0]])
        metadata.update({"stimulus_from": "csv column",
                         "stimulus_times_ms": [float(t) for t in time[edges]]})
    named_signal_unit = _unit_from_column(signal_column)
    metadata["signal_unit_from"] = ("argument" if unit is not None else "column name"
                                    if named_signal_unit is not None else None)
    if unit is None:
        unit = named_signal_unit or "unspecified"
    elif named_signal_unit is not None and named_signal_unit != unit:
        raise DataError(f"the column name gives the {signal} unit {named_signal_unit!r}, but the "
                        f"unit given is {unit!r}", file=label, field=str(signal_column),
                        value=named_signal_unit)
    if unit != "unspecified" and unit not in SIGNAL_UNITS[signal]:
        known = ", ".join(SIGNAL_UNITS[signal])
        raise DataError(f"unknown {signal} unit {unit!r} (known: {known})", file=label,
                        field=str(signal_column), value=unit)
    return Trace(time_ms=time, signal=values, unit=str(unit), signal_kind=signal,
                 stimulus_ms=stimulus_ms, sample_rate_hz=uniform_rate_hz(time), source=label,
                 sha256=digest, channel=str(signal_column), metadata=metadata)


def write_trace_csv(frame: pd.DataFrame, path) -> Path:
    """Write a frame as CSV with a fixed number format, so a file is reproduced byte for byte.

    Floats are written with :data:`CSV_FLOAT_FORMAT` and ``\\n`` line ends, without the index, so
    the same frame always gives the same bytes.

    Parameters
    ----------
    frame : pandas.DataFrame
        The trace, e.g. from :func:`twitchfit.model.synthetic.synthetic_twitch` (columns
        ``time_ms``, ``force``, ``stimulus``).
    path : str or path-like
        File to write (its folder must exist).

    Returns
    -------
    pathlib.Path
        The path written.
    """
    path = Path(path)
    frame.to_csv(path, index=False, float_format=CSV_FLOAT_FORMAT, lineterminator="\n")
    return path
