"""What the trace readers share: a file's text and its columns of numbers.

Every problem raises :class:`~twitchfit.errors.DataError` naming the file, the column and the
offending value; nothing is repaired (no sample is reordered, dropped or interpolated).
"""
from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pandas as pd

from ...errors import DataError
from ..tables import decimal_comma_hint


def read_text(path) -> tuple[str, str, str]:
    """Read a text file whole.

    Parameters
    ----------
    path : str or path-like
        The file.

    Returns
    -------
    (str, str, str)
        ``(label, text, sha256)``: the path as given, the text (UTF-8, else Latin-1 as DMC writes on
        Windows) and the SHA-256 of the bytes, hex.

    Raises
    ------
    DataError
        If the file is missing, a directory, unreadable or binary (holds a NUL byte).
    """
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


def numeric_column(values, label, column, row_offset=1, row_name="row"):
    """Convert a column of strings to finite floats, vectorised.

    Parameters
    ----------
    values : sequence of str
        The cells, in row order.
    label : str
        The file, named by the error.
    column : str
        The column, named by the error.
    row_offset : int
        Number of the first row in the message.
    row_name : str
        What a row is called in the message (``"row"``, ``"data row"``).

    Returns
    -------
    ndarray of float64

    Raises
    ------
    DataError
        Naming the first row whose cell is empty or not a finite number, and the cell as written.
    """
    strings = pd.Series(values, dtype=object)
    numbers = pd.to_numeric(strings.str.strip(), errors="coerce").to_numpy(dtype=np.float64)
    bad = ~np.isfinite(numbers)
    if bad.any():
        index = int(np.flatnonzero(bad)[0])
        raw = strings.iloc[index]
        what = "empty cell" if str(raw).strip() == "" else "not a finite number"
        raise DataError(f"{row_name} {index + row_offset}: {what}: {raw!r}"
                        f"{decimal_comma_hint([raw])}", file=label,
                        field=column, value=raw)
    return numbers


def check_increasing(time_ms, label, column, row_offset=1, row_name="row"):
    """Raise :class:`~twitchfit.errors.DataError` unless ``time_ms`` increases strictly.

    The error names the first row that does not increase and its value; the other arguments are as
    for :func:`numeric_column`.
    """
    steps = np.diff(time_ms)
    if (steps <= 0).any():
        index = int(np.flatnonzero(steps <= 0)[0]) + 1
        raise DataError(f"times must increase strictly, but {row_name} {index + row_offset} has "
                        f"{float(time_ms[index])!r} after {float(time_ms[index - 1])!r}",
                        file=label, field=column, value=float(time_ms[index]))


def rising_edges(marker) -> np.ndarray:
    """Indices where a marker becomes nonzero (a nonzero first sample counts as an edge)."""
    on = np.asarray(marker) != 0
    before = np.concatenate(([False], on[:-1]))
    return np.flatnonzero(on & ~before)


def uniform_rate_hz(time_ms) -> float | None:
    """The sampling rate in Hz if the samples are evenly spaced, else None.

    Samples are evenly spaced when every interval is within a relative 1e-6 of the median interval.
    ``time_ms`` is in ms.
    """
    if time_ms.shape[0] < 2:
        return None
    steps = np.diff(time_ms)
    interval = float(np.median(steps))
    if np.all(np.abs(steps - interval) <= 1e-6 * interval):
        return 1000.0 / interval
    return None


def trailing_zero_rows(table: pd.DataFrame) -> int:
    """How many rows at the end of a table of cells are exactly zero in every column.

    Aurora Scientific's DMC can end an export with such a row (workloopR documents it); no sample
    of a real record has time, signal and every other channel exactly 0 at once after the first
    row. The first row is never counted, so at least one row is left.

    Parameters
    ----------
    table : pandas.DataFrame
        The data rows as text cells, every column of the file (not only those used).

    Returns
    -------
    int
        The number of such rows at the end (0 if the last row is not one).
    """
    if len(table) < 2 or len(table.columns) == 0:
        return 0
    numbers = table.apply(lambda cells: pd.to_numeric(pd.Series(cells, dtype=object).str.strip(),
                                                      errors="coerce"))
    zero = (numbers == 0.0).all(axis=1).to_numpy()
    count = 0
    for flag in zero[:0:-1]:
        if not flag:
            break
        count += 1
    return count
