"""Writing result folders into the parameter database, all in one transaction.

Every summary is read and checked before anything is written, and the whole export is one
transaction, so a failure leaves the database exactly as it was. A fit whose name and
``result_hash`` are already present is left alone (``created_at`` kept); the same name with a
different hash (a refit) has its rows replaced, keeping its ``fit_id``.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

from sqlalchemy import delete, insert, select, update
from sqlalchemy.engine import Engine
from sqlalchemy.exc import SQLAlchemyError

from ...errors import DataError
from ..summary.file import SUMMARY_FILE
from .connect import (
    DEFAULT_URL,
    WRITE_OPTION,
    Database,
    error_text,
    parse_url,
    sqlite_database_file,
)
from .rows import LoadedResult, load_result
from .schema import CHILD_TABLES, derived, ensure_schema, fits, parameters, targets, trace_noise


@dataclass(frozen=True)
class ExportReport:
    """What :func:`export_results` did.

    Attributes
    ----------
    database : str
        The database URL (password hidden).
    inserted, replaced, unchanged : tuple of str
        Fit names newly added, replaced by a refit (different ``result_hash``), and already present
        with the same ``result_hash`` (left as they were).
    """

    database: str
    inserted: tuple
    replaced: tuple
    unchanged: tuple

    def summary(self) -> dict:
        """Plain-JSON summary."""
        return {"database": self.database, "inserted": list(self.inserted),
                "replaced": list(self.replaced), "unchanged": list(self.unchanged)}


def _utc_now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


def export_results(result_dirs, url=DEFAULT_URL) -> ExportReport:
    """Write result folders into the parameter database, in one transaction.

    Parameters
    ----------
    result_dirs : path or iterable of paths
        Result folders (``DIR/<name>/``, each with a ``summary.json``).
    url : str, path, URL or Engine
        The database; a plain path means SQLite at that path (created if missing, its folder must
        exist). Tables are created if missing.

    Returns
    -------
    ExportReport
        Fit names inserted, replaced (same name, different ``result_hash``) and unchanged.

    A database written by an older twitchfit (layout 1, twitchfit 0.1) is upgraded first, keeping
    its rows, in the same transaction; summaries written by twitchfit 0.1 (format 1) are read too.

    Raises
    ------
    DataError
        If a folder has no ``summary.json``, a summary is malformed, two folders hold the same fit
        name, the URL is bad, or the database refuses the write. Nothing is written in any of these
        cases: all summaries are checked first, and the writes are one transaction.
    """
    if isinstance(result_dirs, (str, os.PathLike)):
        result_dirs = [result_dirs]
    loaded = [load_result(folder) for folder in result_dirs]
    seen = {}
    for item in loaded:
        if item.name in seen:
            raise DataError(f"fit name {item.name!r} is also in {seen[item.name]}; export one of "
                            "them", file=str(Path(item.folder) / SUMMARY_FILE), field="name",
                            value=item.name)
        seen[item.name] = str(Path(item.folder) / SUMMARY_FILE)
    new_file = None if isinstance(url, Engine) else sqlite_database_file(parse_url(url))
    if new_file is not None and new_file.exists():
        new_file = None
    try:
        return _export(loaded, url)
    except DataError:
        # A failed export into a new SQLite file leaves the empty file sqlite made: remove it.
        if new_file is not None and new_file.is_file() and new_file.stat().st_size == 0:
            new_file.unlink()
        raise


def _export(loaded: list, url) -> ExportReport:
    inserted, replaced, unchanged = [], [], []
    created_at = _utc_now()
    with Database(url, create=True) as database:
        try:
            with database.engine.connect().execution_options(**{WRITE_OPTION: True}) \
                    as connection, connection.begin():
                ensure_schema(connection, database.shown)
                existing = {row.name: (row.fit_id, row.result_hash) for row in connection.execute(
                    select(fits.c.name, fits.c.fit_id, fits.c.result_hash))}
                for item in loaded:
                    if item.name not in existing:
                        _insert_fit(connection, item, created_at)
                        inserted.append(item.name)
                    elif existing[item.name][1] == item.result_hash:
                        unchanged.append(item.name)
                    else:
                        _replace_fit(connection, existing[item.name][0], item, created_at)
                        replaced.append(item.name)
        except SQLAlchemyError as error:
            raise DataError(f"the database {database.shown!r} refused the export, nothing was "
                            f"written ({error_text(error)})", field="url",
                            value=database.shown) from None
        return ExportReport(database.shown, tuple(inserted), tuple(replaced), tuple(unchanged))


def _insert_children(connection, fit_id: int, item: LoadedResult) -> None:
    for table, rows in ((parameters, item.parameters), (derived, item.derived),
                        (targets, item.targets), (trace_noise, item.trace_noise)):
        if rows:
            connection.execute(insert(table), [{**row, "fit_id": fit_id} for row in rows])


def _insert_fit(connection, item: LoadedResult, created_at: str) -> None:
    result = connection.execute(insert(fits).values(**item.fit, created_at=created_at))
    _insert_children(connection, result.inserted_primary_key[0], item)


def _replace_fit(connection, fit_id: int, item: LoadedResult, created_at: str) -> None:
    for table in CHILD_TABLES:
        connection.execute(delete(table).where(table.c.fit_id == fit_id))
    connection.execute(update(fits).where(fits.c.fit_id == fit_id).values(**item.fit,
                                                                          created_at=created_at))
    _insert_children(connection, fit_id, item)

