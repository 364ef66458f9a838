"""Connecting to the parameter database: any SQLAlchemy URL, or a plain path meaning SQLite.

On SQLite (pysqlite) transactions are made whole (DDL included) and foreign keys enforced; an export
takes the write lock first (:data:`WRITE_OPTION`), so concurrent exports into one file run one after
the other.
"""
from __future__ import annotations

import os
from pathlib import Path

from sqlalchemy import create_engine, event
from sqlalchemy.engine import URL, Engine, make_url
from sqlalchemy.exc import ArgumentError, NoSuchModuleError, SQLAlchemyError

from ...errors import DataError

#: Where :func:`twitchfit.results.database.export_results` writes when no URL is given (SQLite,
#: relative to the working folder).
DEFAULT_URL = "sqlite:///params.sqlite"


def short_repr(value, limit: int = 80) -> str:
    """``repr`` of a value, cut to ``limit`` characters for messages."""
    text = repr(value)
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _url_text(url) -> str:
    if isinstance(url, URL):
        return url.render_as_string(hide_password=True)
    return str(url)


def parse_url(url) -> URL:
    """A SQLAlchemy URL from a URL text, a ``URL`` or a plain path (SQLite)."""
    if isinstance(url, URL):
        return url
    if isinstance(url, os.PathLike) or (isinstance(url, str) and "://" not in url):
        text = os.fspath(url)
        if not text.strip():
            raise DataError("the database URL or path is empty", field="url", value=text)
        return URL.create("sqlite", database=str(Path(text).expanduser()))
    if not isinstance(url, str):
        raise DataError(f"the database must be a URL, a path or an engine from connect(), got "
                        f"{short_repr(url)}", field="url", value=url)
    try:
        return make_url(url)
    except (ArgumentError, ValueError) as error:
        raise DataError(f"{url!r} is not a valid database URL ({error})", field="url",
                        value=url) from None


def sqlite_database_file(url: URL) -> Path | None:
    """The file of a SQLite URL, or None for in-memory and non-SQLite databases.

    A URI filename (``sqlite:///file:params.sqlite?mode=ro&uri=true``) names its file too, so that
    the checks on the file (it must exist to be read) hold for it as well.
    """
    if url.get_backend_name() != "sqlite":
        return None
    database = url.database or ""
    if database.startswith("file:"):
        if url.query.get("mode") == "memory":
            return None
        database = database[len("file:"):]
        if database.startswith("///"):
            database = database[2:]
    if database in ("", ":memory:"):
        return None
    return Path(database)


def is_in_memory(url: URL) -> bool:
    """Whether ``url`` is an in-memory SQLite database (it lives as long as its engine)."""
    return url.get_backend_name() == "sqlite" and sqlite_database_file(url) is None


#: Query arguments of a SQLite URI filename (https://sqlite.org/uri.html).
SQLITE_URI_ARGUMENTS = ("mode", "cache", "immutable", "vfs", "nolock", "psow")


def _honour_uri_arguments(url: URL) -> URL:
    """``sqlite:///params.sqlite?mode=ro`` as the URI filename it means (pysqlite would otherwise
    ignore ``mode`` with a warning: a read-only database would be written)."""
    if url.get_backend_name() != "sqlite" or url.query.get("uri") == "true":
        return url
    if not any(name in url.query for name in SQLITE_URI_ARGUMENTS):
        return url
    database = url.database or ""
    if not database.startswith("file:"):
        database = f"file:{database}"
    return url.set(database=database, query={**url.query, "uri": "true"})


#: Seconds a SQLite connection waits for another writer (a concurrent export) before giving up.
SQLITE_BUSY_TIMEOUT_S = 120.0


#: Execution option of a connection whose transactions write (``BEGIN IMMEDIATE`` on SQLite).
WRITE_OPTION = "twitchfit_write"


def _add_sqlite_transactions(engine: Engine) -> None:
    """Make pysqlite honour transactions fully (DDL included) and enforce foreign keys.

    The ``sqlite3`` module otherwise commits DDL on its own and begins transactions late; this is
    the recipe from the SQLAlchemy documentation ("Serializable isolation / Savepoints /
    Transactional DDL"). A connection with the execution option :data:`WRITE_OPTION` (an export)
    begins with ``BEGIN IMMEDIATE``, taking the write lock before its first read: two exports into
    one file then run one after the other (the second waits up to :data:`SQLITE_BUSY_TIMEOUT_S`)
    instead of both reading and one failing with "database is locked" when it tries to write.
    """

    @event.listens_for(engine, "connect")
    def _connect(dbapi_connection, _record):
        dbapi_connection.isolation_level = None
        cursor = dbapi_connection.cursor()
        cursor.execute("PRAGMA foreign_keys = ON")
        cursor.close()

    @event.listens_for(engine, "begin")
    def _begin(connection):
        write = connection.get_execution_options().get(WRITE_OPTION, False)
        connection.exec_driver_sql("BEGIN IMMEDIATE" if write else "BEGIN")


def connect(url=DEFAULT_URL, *, create: bool = False) -> Engine:
    """Open the database at ``url`` and return its SQLAlchemy engine.

    Parameters
    ----------
    url : str, path or sqlalchemy.engine.URL
        Any SQLAlchemy URL (``sqlite:///params.sqlite``, ``postgresql+psycopg://user@host/db``,
        ...); a plain path (no ``://``) means SQLite at that path. ``sqlite://`` is an in-memory
        database that lives as long as the returned engine.
    create : bool
        Allow a SQLite file that does not exist yet (it is created on first write). Without it a
        missing SQLite file is an error, so a typo does not silently query an empty database.

    Returns
    -------
    sqlalchemy.engine.Engine
        Call ``engine.dispose()`` when done to close its connections.

    Raises
    ------
    DataError
        If the URL is malformed, names an unknown database driver, or cannot be connected to, or a
        SQLite file does not exist (and ``create`` is false) or its folder does not exist.
    """
    if isinstance(url, Engine):
        return url
    parsed = parse_url(url)
    shown = parsed.render_as_string(hide_password=True)
    parsed = _honour_uri_arguments(parsed)
    sqlite_file = sqlite_database_file(parsed)
    if sqlite_file is not None:
        if sqlite_file.is_dir():
            raise DataError(f"the database {shown!r} is a folder, not a SQLite file", field="url",
                            value=shown)
        if not create and not sqlite_file.is_file():
            raise DataError(f"no database at {shown!r} (export results into it first)",
                            field="url", value=shown)
        if create and not sqlite_file.parent.is_dir():
            raise DataError(f"the folder {str(sqlite_file.parent)!r} of the database {shown!r} "
                            "does not exist", field="url", value=shown)
    pysqlite = (parsed.get_backend_name() == "sqlite"
                and parsed.get_driver_name() in ("pysqlite", ""))
    try:
        engine = create_engine(parsed, **({"connect_args": {"timeout": SQLITE_BUSY_TIMEOUT_S}}
                                          if pysqlite else {}))
    except (ArgumentError, NoSuchModuleError, ImportError, TypeError, ValueError) as error:
        raise DataError(f"cannot open the database URL {shown!r} ({type(error).__name__}: {error})",
                        field="url", value=shown) from None
    if pysqlite:
        _add_sqlite_transactions(engine)
    try:
        with engine.connect():
            pass
    except SQLAlchemyError as error:
        engine.dispose()
        raise DataError(f"cannot connect to the database {shown!r} ({error_text(error)})",
                        field="url", value=shown) from None
    return engine


def error_text(error: SQLAlchemyError) -> str:
    original = getattr(error, "orig", None)
    text = str(original if original is not None else error)
    return text.splitlines()[0] if text else type(error).__name__


class Database:
    """Context manager: an engine for a URL (disposed at exit) or a caller's engine (left open)."""

    def __init__(self, url, *, create: bool):
        self.owned = not isinstance(url, Engine)
        self.engine = connect(url, create=create)
        self.shown = (self.engine.url if not self.owned else parse_url(url)).render_as_string(
            hide_password=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if self.owned:
            self.engine.dispose()
        return False
