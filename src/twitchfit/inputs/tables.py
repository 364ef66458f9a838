"""Checks shared by the readers of delimited text tables (CSV traces, the .ddf data block,
literature CSVs).

pandas fills a short row with empty cells, drops the values of a long one (with ``index_col=False``)
or shifts it into the index, and renames a repeated column name (``force``, ``force.1``). Each of
these would repair a broken file silently, so the readers check the text first and raise
:class:`~twitchfit.errors.DataError` naming the file, the row and what is wrong.
"""
from __future__ import annotations

import csv
import io
import re
from pathlib import Path

import pandas as pd

from ..errors import DataError


def _reader(text, delimiter):
    """A :func:`csv.reader` over ``text``: quoted fields for commas, none for tab-separated
    blocks."""
    quoting = csv.QUOTE_MINIMAL if delimiter == "," else csv.QUOTE_NONE
    return csv.reader(io.StringIO(text), delimiter=delimiter, quoting=quoting)


def check_cell_counts(text, label, delimiter=",", first_line=1, row_name="row"):
    """Every row must have as many cells as the header: a short row lost a value, a long one has a
    value without a column (pandas would fill in or silently drop them). One empty cell more than
    the header is a trailing delimiter and allowed. Blank lines are skipped, as the table reader
    skips them.

    ``first_line`` is the file line of the header; data rows are numbered from 1 after it.
    """
    rows = _reader(text, delimiter)
    try:
        header = next(rows, [])
        for row in rows:
            if not row:
                continue
            extra_delimiter = len(row) == len(header) + 1 and not row[-1].strip()
            if len(row) != len(header) and not extra_delimiter:
                line = first_line + rows.line_num - 1
                number = line - first_line
                more = "more" if len(row) > len(header) else "fewer"
                raise DataError(f"has {len(row)} cells (line {line}), {more} than the "
                                f"{len(header)} columns of the header", file=label,
                                field=f"{row_name} {number}", value=len(row))
    except csv.Error as error:
        raise DataError(f"not a well-formed table: {error} (line {first_line + rows.line_num - 1})",
                        file=label, value=None) from None


def delimiter_hint(columns, delimiter) -> str:
    """A hint when the header is one column that another delimiter would split."""
    if len(columns) != 1:
        return ""
    for other, name in ((";", "';'"), ("\t", "tabs"), ("|", "'|'"), (",", "','")):
        if other != delimiter and other in str(columns[0]):
            return (f" (the header is one column: the file looks separated by {name}, not "
                    f"{delimiter!r})")
    return ""


#: A number written with a decimal comma, e.g. ``0,0054`` or ``-12,5``.
DECIMAL_COMMA = re.compile(r"^[-+]?\d+,\d+$")


def decimal_comma_hint(cells) -> str:
    """A hint when one of ``cells`` is a number written with a decimal comma ("" otherwise)."""
    for cell in cells:
        if DECIMAL_COMMA.match(str(cell).strip()):
            return (f" (it has decimal commas, e.g. {str(cell).strip()!r}: twitchfit reads CSV "
                    "with '.' as the decimal point and ',' between cells; export it that way)")
    return ""


def check_unique_header(text, label, delimiter=","):
    """Raise DataError if a column name appears more than once in the header (first line) of
    ``text``."""
    header = next(_reader(text, delimiter), [])
    repeated = sorted({name for name in header if header.count(name) > 1})
    if repeated:
        raise DataError("column name appears more than once in the header, so the column is "
                        "ambiguous",
                        file=label, field=repeated[0], value=repeated[0])


def read_text_table(path, resource, what: str) -> tuple[pd.DataFrame, str]:
    """Read a CSV as all-text cells (empty cells as ``""``) after the row and header checks.

    Parameters
    ----------
    path : str or path-like or None
        The file; None reads ``resource``.
    resource : importlib.resources.abc.Traversable
        The shipped file read when ``path`` is None.
    what : str
        What the shipped file is, for the error message (``"literature table"``).

    Returns
    -------
    (pandas.DataFrame, str)
        The table and the file label errors name.

    Raises
    ------
    DataError
        If the file is missing, not UTF-8, unreadable, empty or malformed.
    """
    if path is None:
        label = str(resource)
        try:
            text = resource.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as error:
            raise DataError(f"cannot read the shipped {what}: {error}", file=label,
                            value=Path(label).name) from None
    else:
        label = str(path)
        try:
            text = Path(path).read_text(encoding="utf-8")
        except FileNotFoundError:
            raise DataError("file not found", file=label, value=label) from None
        except UnicodeDecodeError as error:
            raise DataError(f"not UTF-8 text: {error}", file=label, value=label) from None
        except OSError as error:
            raise DataError(f"cannot read the file: {error}", file=label, value=label) from None
    if text.strip():
        check_cell_counts(text, label, row_name="data row")
        check_unique_header(text, label)
    try:
        frame = pd.read_csv(io.StringIO(text), dtype=str, keep_default_na=False)
    except pd.errors.EmptyDataError:
        raise DataError("the file is empty; expected a CSV header and rows", file=label,
                        value="") from None
    except pd.errors.ParserError as error:
        raise DataError(f"not a well-formed CSV: {error}", file=label, value=None) from None
    return frame, label
