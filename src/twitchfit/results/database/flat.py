"""Flat copies of the parameter database for people without SQL: CSV, Parquet and one JSON file."""
from __future__ import annotations

import json
from contextlib import ExitStack
from pathlib import Path

import pandas as pd
from sqlalchemy import select

from ...errors import DataError, TwitchfitError
from ...files import atomic_path, write_json
from .connect import DEFAULT_URL
from .query import child_frame, fit_columns, frame_of, read_database
from .schema import CHILD_TABLES, fits, schema_meta


def read_tables(url=DEFAULT_URL, *, include_summary: bool = False) -> dict:
    """All tables as DataFrames: ``schema_meta``, ``fits``, ``parameters``, ``derived``,
    ``targets``, ``trace_noise``.

    The child tables carry the fit ``name`` next to ``fit_id``. ``fits.summary_json`` (the whole
    summary text) is left out unless ``include_summary``.
    """

    def reader(connection, _shown):
        out = {"schema_meta": frame_of(connection, select(schema_meta).order_by(schema_meta.c.key)),
               "fits": frame_of(connection, select(*fit_columns(include_summary))
                              .order_by(fits.c.name))}
        for table in CHILD_TABLES:
            out[table.name] = child_frame(connection, table)
        return out

    return read_database(url, reader)


def _prepare_folder(out_dir) -> Path:
    out_dir = Path(out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise DataError(f"cannot create the folder ({error.strerror})", file=str(out_dir),
                        field="out_dir", value=str(out_dir)) from None
    return out_dir


def _write_tables(tables: dict, out_dir, suffix: str, write) -> list[Path]:
    """Write each table with ``write(frame, path)`` to ``out_dir/<table>.<suffix>``, all or none.

    Every file is first written under a temporary name
    (:func:`twitchfit.results.folder.atomic_path`); only when all are complete are they renamed into
    place, so a failure part-way leaves no new file behind.
    """
    out_dir = _prepare_folder(out_dir)
    written = [out_dir / f"{table_name}.{suffix}" for table_name in tables]
    with ExitStack() as stack:
        for frame, path in zip(tables.values(), written):
            write(frame, stack.enter_context(atomic_path(path)))
    return written


def export_csv(url, out_dir, *, include_summary: bool = False) -> list[Path]:
    """Write one CSV per table (``fits.csv``, ``parameters.csv``, ...) into ``out_dir``.

    Floats are written with full precision (they read back exactly); empty cells are nulls. The
    ``summary_json`` column is left out unless ``include_summary`` (it exceeds spreadsheet cell
    limits).

    Returns
    -------
    list of pathlib.Path
        The files written.
    """
    return _write_tables(read_tables(url, include_summary=include_summary), out_dir, "csv",
                         lambda frame, path: frame.to_csv(path, index=False))


class OptionalDependencyError(TwitchfitError, ImportError):
    """An optional extra (e.g. ``twitchfit[parquet]``) is needed but not installed."""


def require_pyarrow():
    """Raise :class:`OptionalDependencyError` unless pyarrow (``twitchfit[parquet]``) is
    installed."""
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        raise OptionalDependencyError(
            'parquet export needs pyarrow: pip install "twitchfit[parquet]"', field="format",
            value="parquet") from None


def export_parquet(url, out_dir, *, include_summary: bool = False) -> list[Path]:
    """Write one Parquet file per table into ``out_dir`` (needs ``twitchfit[parquet]``).

    Column types are kept (nullable integers and booleans included). ``summary_json`` is left out
    unless ``include_summary``.

    Raises
    ------
    OptionalDependencyError
        If pyarrow is not installed (an ImportError saying ``pip install "twitchfit[parquet]"``).
    """
    require_pyarrow()
    return _write_tables(read_tables(url, include_summary=include_summary), out_dir, "parquet",
                         lambda frame, path: frame.to_parquet(path, engine="pyarrow", index=False))


def _records(frame: pd.DataFrame, drop=()) -> list:
    records = []
    for row in frame.drop(columns=[c for c in drop if c in frame.columns]).to_dict("records"):
        records.append({key: (None if is_missing(value) else _plain(value))
                        for key, value in row.items()})
    return records


def is_missing(value) -> bool:
    try:
        return bool(pd.isna(value))
    except (TypeError, ValueError):
        return False


def _plain(value):
    if hasattr(value, "item"):
        return value.item()
    return value


def export_json(url, out_file, *, include_summary: bool = False) -> Path:
    """Write the database as plain JSON: a list of fits, each with its parameters, derived, targets
    and trace noise models.

    Each fit is an object of the ``fits`` columns plus ``"parameters"``, ``"derived"``,
    ``"targets"`` and ``"trace_noise"`` lists of row objects (without the row and fit ids); nulls
    for missing values. With ``include_summary`` each fit also has ``"summary"``, its parsed
    ``summary.json``.

    Returns
    -------
    pathlib.Path
        The file written.
    """
    tables = read_tables(url, include_summary=include_summary)
    children = {}
    for table in CHILD_TABLES:
        drop = ("fit_id", "name", table.c[0].key)
        grouped = {}
        for fit_id, group in tables[table.name].groupby("fit_id", sort=False):
            grouped[int(fit_id)] = _records(group, drop)
        children[table.name] = grouped
    payload = []
    for fit in _records(tables["fits"]):
        fit_id = fit["fit_id"]
        if include_summary:
            fit["summary"] = json.loads(fit.pop("summary_json"))
        for table in CHILD_TABLES:
            fit[table.name] = children[table.name].get(fit_id, [])
        payload.append(fit)
    out_file = Path(out_file)
    if out_file.parent != Path(""):
        _prepare_folder(out_file.parent)
    write_json(payload, out_file)
    return out_file

