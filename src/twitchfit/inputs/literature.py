"""The literature twitch times of Table 1 of Neidhard-Doll et al. (2004), checked and annotated.

The table is shipped as ``data/literature_table1.csv`` (installed as the package data file
``twitchfit.data/literature_table1.csv``; columns described in ``data/README.md``).
:func:`load_literature` reads it, or a user's CSV with the same columns, checks the schema (raising
:class:`DataError` naming the file, column, row and value on the first problem) and adds whether the
model can reach each row's (t_c, t_half) pair, from :func:`twitchfit.model.feasibility.feasibility`.
:func:`get_literature_row` picks one row by its id.

Times are in ms, temperatures in degrees Celsius. Every reported number is kept exactly as printed
in the paper; nothing is inferred that the table does not state.
"""
from __future__ import annotations

import difflib
import math
import re
from importlib import resources

import numpy as np
import pandas as pd

from ..checks import number_from_text
from ..errors import DataError
from ..model.feasibility import feasibility, latency_needed, latency_needed_within
from .tables import delimiter_hint, read_text_table

#: Name of the shipped CSV inside the package ``twitchfit.data``.
LITERATURE_FILE = "literature_table1.csv"

#: Columns every literature CSV must have, in the shipped file's order.
REQUIRED_COLUMNS = (
    "id", "muscle", "species", "genus_species", "fibre_type", "fast_fraction", "slow_fraction",
    "f_peak", "f_peak_sd", "f_peak_unit", "t_c_ms", "t_c_sd_ms", "t_half_ms", "t_half_sd_ms",
    "temp_min_c", "temp_max_c", "in_vivo", "notes", "source_number", "source",
)

#: Numeric columns (read as float; empty cells become NaN).
NUMERIC_COLUMNS = (
    "fast_fraction", "slow_fraction", "f_peak", "f_peak_sd", "t_c_ms", "t_c_sd_ms", "t_half_ms",
    "t_half_sd_ms", "temp_min_c", "temp_max_c",
)

#: Columns :func:`load_literature` adds; an input file must not already contain them.
COMPUTED_COLUMNS = ("ratio", "feasible", "distance_sd", "closest_t_c_ms", "closest_t_half_ms",
                    "latency_needed_ms", "latency_needed_2sd_ms", "temp_mid_c")

#: How many reported spreads the times may move for ``latency_needed_2sd_ms``.
LATENCY_SPREADS = 2.0

#: Allowed ids: lowercase letters, digits, ``_`` and ``-``, starting with a letter or digit, at most
#: 100 characters (safe as a file name on every common file system).
ID_PATTERN = re.compile(r"[a-z0-9][a-z0-9_-]{0,99}")

_SPREAD_COLUMNS = ("f_peak_sd", "t_c_sd_ms", "t_half_sd_ms")
_FRACTION_COLUMNS = ("fast_fraction", "slow_fraction")


def literature_resource():
    """The shipped CSV as an :mod:`importlib.resources` traversable (``twitchfit.data``)."""
    return resources.files("twitchfit.data") / LITERATURE_FILE


def _read_text_table(path) -> tuple[pd.DataFrame, str]:
    """Read a CSV as all-text cells (empty cells as ``""``); return it and the file label."""
    return read_text_table(path, literature_resource(), "literature table")


def _where(column: str, line: int, row_id: str) -> str:
    """Field label naming the column, the file line and the row id."""
    return f"{column} (line {line}, id {row_id!r})"


def _lines(frame: pd.DataFrame) -> range:
    """File line of each data row (the header is line 1)."""
    return range(2, len(frame) + 2)


def _check_columns(frame: pd.DataFrame, label: str) -> None:
    missing = [name for name in REQUIRED_COLUMNS if name not in frame.columns]
    if missing:
        raise DataError(f"missing required column(s) {', '.join(missing)}; required are "
                        f"{', '.join(REQUIRED_COLUMNS)}{delimiter_hint(frame.columns, ',')}",
                        file=label, field=missing[0], value=None)
    clashing = [name for name in COMPUTED_COLUMNS if name in frame.columns]
    if clashing:
        raise DataError(f"column {clashing[0]!r} is computed on load and must not be in the input; "
                        "drop it", file=label, field=clashing[0], value=clashing[0])
    if len(frame) == 0:
        raise DataError("the table has a header but no rows", file=label, value=None)


def _check_ids(frame: pd.DataFrame, label: str) -> None:
    first_line: dict[str, int] = {}
    for line, row_id in zip(_lines(frame), frame["id"]):
        if not ID_PATTERN.fullmatch(row_id):
            raise DataError("id must be 1-100 lowercase letters, digits, '_' or '-', starting "
                            f"with a letter or digit, got {row_id!r}", file=label,
                            field=f"id (line {line})", value=row_id)
        if row_id in first_line:
            raise DataError(f"duplicate id {row_id!r} (also on line {first_line[row_id]}); ids "
                            "must be unique", file=label, field=f"id (line {line})", value=row_id)
        first_line[row_id] = line


def _parse_numbers(frame: pd.DataFrame, label: str) -> dict[str, np.ndarray]:
    numbers = {}
    for column in NUMERIC_COLUMNS:
        values = np.full(len(frame), np.nan)
        for position, (line, row_id, cell) in enumerate(zip(_lines(frame), frame["id"],
                                                            frame[column])):
            if cell.strip() == "":
                continue
            values[position] = number_from_text(cell, _where(column, line, row_id), file=label,
                                                error=DataError, what="a number or empty")
        numbers[column] = values
    return numbers


def _check_numbers(frame: pd.DataFrame, numbers: dict[str, np.ndarray], label: str) -> None:
    def fail(column, position, message):
        line, row_id = position + 2, frame["id"].iloc[position]
        cell = frame[column].iloc[position]
        raise DataError(f"{message}, got {cell!r}", file=label, field=_where(column, line, row_id),
                        value=cell)

    for column in ("t_c_ms", "t_half_ms"):
        values = numbers[column]
        for position in np.flatnonzero(~(values > 0.0)):  # NaN (empty) fails too
            fail(column, position, "must be a positive number of ms")
    for column in _SPREAD_COLUMNS:
        for position in np.flatnonzero(numbers[column] < 0.0):
            fail(column, position, "a spread must be non-negative")
    for position in np.flatnonzero(~(numbers["f_peak"] > 0.0) & ~np.isnan(numbers["f_peak"])):
        fail("f_peak", position, "must be positive")
    for position in np.flatnonzero(np.isnan(numbers["f_peak"]) & ~np.isnan(numbers["f_peak_sd"])):
        fail("f_peak_sd", position, "a spread is given but f_peak is empty")
    for column in _FRACTION_COLUMNS:
        values = numbers[column]
        for position in np.flatnonzero((values < 0.0) | (values > 1.0)):
            fail(column, position, "a fraction must lie in [0, 1]")
    total = numbers["fast_fraction"] + numbers["slow_fraction"]
    for position in np.flatnonzero(total > 1.0 + 1e-9):
        fail("slow_fraction", position,
             f"fast_fraction + slow_fraction = {total[position]:.6g} exceeds 1")
    low, high = numbers["temp_min_c"], numbers["temp_max_c"]
    for position in np.flatnonzero(np.isnan(low) != np.isnan(high)):
        column = "temp_min_c" if np.isnan(low[position]) else "temp_max_c"
        fail(column, position, "give both temp_min_c and temp_max_c or neither; this one is empty")
    for position in np.flatnonzero(low > high):
        fail("temp_min_c", position, f"must not exceed temp_max_c = {high[position]:g}")


def _parse_in_vivo(frame: pd.DataFrame, label: str) -> np.ndarray:
    flags = np.zeros(len(frame), dtype=bool)
    for position, (line, row_id, cell) in enumerate(zip(_lines(frame), frame["id"],
                                                        frame["in_vivo"])):
        text = cell.strip().lower()
        if text not in ("true", "false"):
            raise DataError(f"must be true or false, got {cell!r}", file=label,
                            field=_where("in_vivo", line, row_id), value=cell)
        flags[position] = text == "true"
    return flags


def _parse_source_numbers(frame: pd.DataFrame, label: str) -> pd.Series:
    values: list = []
    for line, row_id, cell in zip(_lines(frame), frame["id"], frame["source_number"]):
        text = cell.strip()
        if text == "":
            values.append(pd.NA)
            continue
        if not text.isdigit() or int(text) < 1:
            raise DataError(f"must be a positive whole reference number or empty, got {cell!r}",
                            file=label, field=_where("source_number", line, row_id), value=cell)
        values.append(int(text))
    return pd.Series(values, index=frame.index, dtype="Int64")


def _add_feasibility(table: pd.DataFrame) -> None:
    """Add the computed columns in place (one :func:`feasibility` call per row)."""
    columns = {name: [] for name in ("ratio", "feasible", "distance_sd", "closest_t_c_ms",
                                     "closest_t_half_ms")}
    for row in table.itertuples(index=False):
        spreads = (row.t_c_sd_ms, row.t_half_sd_ms)
        with_spread = all(math.isfinite(sd) and sd > 0.0 for sd in spreads)
        result = (feasibility(row.t_c_ms, row.t_half_ms, *spreads) if with_spread
                  else feasibility(row.t_c_ms, row.t_half_ms))
        columns["ratio"].append(result.ratio)
        columns["feasible"].append(bool(result.feasible))
        columns["distance_sd"].append(result.distance_sd)
        columns["closest_t_c_ms"].append(result.closest_t_c)
        columns["closest_t_half_ms"].append(result.closest_t_half)
    for name, values in columns.items():
        table[name] = np.asarray(values, dtype=bool if name == "feasible" else np.float64)
    table["latency_needed_ms"] = latency_needed(table["t_c_ms"].to_numpy(),
                                                table["t_half_ms"].to_numpy())
    spreads = table[["t_c_sd_ms", "t_half_sd_ms"]].to_numpy()
    with_spread = np.all(np.isfinite(spreads) & (spreads > 0.0), axis=1)
    within = np.full(len(table), np.nan)
    if with_spread.any():
        within[with_spread] = latency_needed_within(
            table["t_c_ms"].to_numpy()[with_spread], table["t_half_ms"].to_numpy()[with_spread],
            spreads[with_spread, 0], spreads[with_spread, 1], n_sd=LATENCY_SPREADS)
    table["latency_needed_2sd_ms"] = within
    table["temp_mid_c"] = 0.5 * (table["temp_min_c"] + table["temp_max_c"])


def load_literature(path=None) -> pd.DataFrame:
    """Read, check and annotate the literature twitch times.

    Parameters
    ----------
    path : str or path-like, optional
        A UTF-8 CSV with at least :data:`REQUIRED_COLUMNS` (extra columns are kept as text).
        Default: the shipped Table 1 of the paper (``twitchfit.data/literature_table1.csv``).

    Returns
    -------
    pandas.DataFrame
        One row per muscle/species/condition, in file order, with the file's columns (numeric
        columns as float with NaN for empty cells, ``in_vivo`` as bool, ``source_number`` as
        nullable Int64, text columns as str with ``""`` for empty cells) plus the computed columns

        - ``ratio``: t_half / t_c;
        - ``feasible``: whether the linear cascade can produce the pair
          (``ratio >= MINIMUM_RATIO``);
        - ``distance_sd``: distance to the closest reachable pair in reported spreads (0 where
          feasible; NaN where unreachable and either spread is missing or zero);
        - ``closest_t_c_ms``, ``closest_t_half_ms``: the closest reachable pair, ms (the pair itself
          where feasible), measured in spreads where both are given and positive;
        - ``latency_needed_ms``: the smallest electromechanical latency (ms) after which the
          cascade could reach the row, ``max(0, t_c - t_half / MINIMUM_RATIO)``
          (:func:`~twitchfit.model.feasibility.latency_needed`); 0 where feasible;
        - ``latency_needed_2sd_ms``: the same at the most favourable pair within
          :data:`LATENCY_SPREADS` (2) reported spreads
          (:func:`~twitchfit.model.feasibility.latency_needed_within`); NaN where either spread is
          missing or zero;
        - ``temp_mid_c``: middle of the temperature range, degrees C (NaN if no temperature).

        ``frame.attrs["file"]`` names the file read.

    Raises
    ------
    DataError
        If the file cannot be read or fails the schema check: a row has more or fewer cells than the
        header, a column name repeats, a required column is missing, a computed column is present,
        there are no rows, an id is not unique or not file-name safe, a numeric cell
        is not a finite number, t_c or t_half is not positive, a spread is negative, a fraction is
        outside [0, 1] or the fractions add to more than 1, only one temperature bound is given or
        temp_min_c > temp_max_c, in_vivo is not true/false, or source_number is not a positive
        integer. The error names the file, the column, the line and row id, and the value.
    """
    frame, label = _read_text_table(path)
    _check_columns(frame, label)
    frame = frame.copy()
    frame["id"] = frame["id"].str.strip()
    _check_ids(frame, label)
    numbers = _parse_numbers(frame, label)
    _check_numbers(frame, numbers, label)
    in_vivo = _parse_in_vivo(frame, label)
    source_numbers = _parse_source_numbers(frame, label)
    table = frame.copy()
    for column, values in numbers.items():
        table[column] = values
    table["in_vivo"] = in_vivo
    table["source_number"] = source_numbers
    _add_feasibility(table)
    table.attrs["file"] = label
    return table


def _nearest_ids(row_id: str, ids: list[str], count: int = 3) -> list[str]:
    """Ids containing ``row_id`` first, then the closest by :mod:`difflib` similarity."""
    needle = row_id.strip().lower()
    containing = [candidate for candidate in ids if needle and needle in candidate]
    similar = difflib.get_close_matches(needle, ids, n=len(ids), cutoff=0.0)
    ordered = list(dict.fromkeys(containing + similar))
    return ordered[:count]


def get_literature_row(row_id: str, table: pd.DataFrame | None = None) -> pd.Series:
    """One literature row by its id.

    Parameters
    ----------
    row_id : str
        The row's ``id``, e.g. ``"frog_anterior_tibialis_rana_temporaria_2_4c_sun1996"``.
    table : pandas.DataFrame, optional
        A table from :func:`load_literature`; default: the shipped table.

    Returns
    -------
    pandas.Series
        The row, named by its id (all columns, including the computed ones).

    Raises
    ------
    DataError
        If ``row_id`` is not a string or no row has it; the message lists the nearest valid ids.
    """
    if table is None:
        table = load_literature()
    label = table.attrs.get("file")
    if "id" not in table.columns:
        raise DataError("the table has no 'id' column; pass a table from load_literature",
                        file=label, field="table", value=list(table.columns))
    if not isinstance(row_id, str):
        raise DataError(f"a literature row id must be a string, got {row_id!r}", file=label,
                        field="id", value=row_id)
    matches = table.index[table["id"] == row_id]
    if len(matches) == 0:
        nearest = _nearest_ids(row_id, table["id"].astype(str).tolist())
        raise DataError(f"unknown literature row id {row_id!r}; nearest valid ids: "
                        f"{', '.join(nearest)}", file=label, field="id", value=row_id)
    row = table.loc[matches[0]].copy()
    row.name = row_id
    return row
