"""The parameter database: fit results in SQL tables, queried as pandas DataFrames, exported flat.

Result folders (``DIR/<name>/summary.json``, see :mod:`twitchfit.results.folder`) are exported into any database
SQLAlchemy can reach; a plain path (no ``://``) means SQLite at that path. The tables:

``schema_meta``
    ``key``, ``value``: ``schema_version`` (:data:`SCHEMA_VERSION`) and the twitchfit version that
    created the database.
``fits``
    One row per fit, ``name`` unique: the title, the condition (``muscle``, ``species``,
    ``temperature_c`` in degrees C, ``literature``), ``model``, ``status`` (``ok``, ``not_converged``,
    ``infeasible``), ``feasible``, ``converged``, the least-squares goodness of fit (``ls_chisqr``,
    ``ls_redchi``, ``ls_aic``, ``ls_bic``, ``ls_n_data``, ``ls_success``), ``n_draws`` of the posterior,
    provenance (``spec_path``, ``spec_sha256``, ``data_sha256``, ``twitchfit_version``, ``seed``),
    ``created_at`` (UTC ISO 8601 time of the export that wrote the row), ``result_hash`` (SHA-256 hex of
    the ``summary.json`` bytes) and ``summary_json`` (the whole summary text, so nothing is lost).
``parameters``
    One row per fit and declared parameter: ``unit``, ``vary``, the spec's ``initial``, ``lower`` and
    ``upper``, the least-squares ``ls_value`` and ``ls_stderr``, the posterior ``mean``, ``sd``,
    ``median``, ``q05``, ``q95`` (5 and 95 % quantiles), ``n_draws``, ``n_non_finite``, the ``prior`` in
    words and its ``prior_dist``, and ``from_prior`` (the posterior 90 % interval is wider than half the
    prior's). A fixed parameter (``vary`` false) has its fixed value as ``ls_value`` and no posterior
    statistics. Infeasible fits have no posterior statistics at all.
``derived``
    The same statistics for derived quantities (``t_c``, ``t_half``, ``f_peak``, ``impulse`` and, with
    mechanics constants, the viscoelastic constants), with ``ls_value`` the quantity at the least-squares
    parameters.
``targets``
    One row per fitted quantity: ``target_index`` (position in the spec), ``kind`` (``features`` or
    ``trace``), ``quantity`` (``t_c``, ``t_half``, ``f_peak`` or ``trace``), ``value`` and ``sd`` (for a
    trace: no value, ``sd`` the stated noise sd or none where it was fitted), ``sd_origin``, ``unit``,
    ``signal`` (traces), ``literature`` and ``source`` (literature targets), ``path`` and ``sha256`` of
    the data file (traces).

``data_sha256`` rule. Each target contributes one item, in spec order: a trace its file's SHA-256 hex, a
literature features target ``literature:<row id>``; features typed into the spec contribute nothing (the
spec hash covers them). No items: null. One item: that item itself (so a single trace's ``data_sha256`` is
``sha256sum`` of its file). Several: the SHA-256 hex of the items, each followed by a newline, in order.

Export semantics (:func:`export_results`): every summary is read and checked before anything is written,
and the whole export is one transaction, so a failure leaves the database exactly as it was. A fit whose
name and ``result_hash`` are already present is left alone (``created_at`` kept); the same name with a
different hash (a refit) has its rows replaced, keeping its ``fit_id``.

Queries (:func:`list_fits`, :func:`get_fit`, :func:`parameters_table`, :func:`derived_table`) take a URL,
a path, or an engine from :func:`connect` (needed for an in-memory ``sqlite://`` database, which lives only
as long as its engine). Flat copies for people without SQL: :func:`export_csv`, :func:`export_parquet`
(needs ``pip install "twitchfit[parquet]"``) and :func:`export_json`.
"""
from __future__ import annotations

import difflib
import hashlib
import json
import math
import os
from contextlib import ExitStack
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import pandas as pd
from sqlalchemy import (
    Boolean,
    Column,
    Float,
    ForeignKey,
    Integer,
    MetaData,
    String,
    Table,
    Text,
    UniqueConstraint,
    create_engine,
    delete,
    event,
    insert,
    inspect,
    select,
    update,
)
from sqlalchemy.dialects.mysql import LONGTEXT
from sqlalchemy.engine import URL, Engine, make_url
from sqlalchemy.exc import ArgumentError, NoSuchModuleError, SQLAlchemyError

from ..errors import DataError, TwitchfitError
from .folder import SUMMARY_FILE, atomic_path, parse_summary, read_summary_bytes, write_json

#: Version of the table layout; a database written by a newer layout is refused.
SCHEMA_VERSION = 1
#: Where :func:`export_results` writes when no URL is given (SQLite, relative to the working folder).
DEFAULT_URL = "sqlite:///params.sqlite"
#: Fit statuses written by :func:`twitchfit.fit.pipeline.run_fit`.
STATUSES = ("ok", "not_converged", "infeasible")
#: Columns of the statistics a parameter or derived quantity has.
STATISTICS = ("ls_value", "ls_stderr", "mean", "sd", "median", "q05", "q95")
#: Summary-statistic keys of a posterior entry.
_POSTERIOR_KEYS = ("mean", "sd", "median", "q05", "q95")
#: Display order of parameters and derived quantities (others follow alphabetically).
PARAMETER_ORDER = ("k1", "k1_star", "k2", "k2_star", "k3", "p0", "amplitude", "onset", "baseline",
                   "scale", "noise_sd")
DERIVED_ORDER = ("t_c", "t_half", "f_peak", "impulse", "tau3", "tau2_star", "c1", "c12", "c2")
#: Fit columns shown with each row of a parameters or derived table.
_FIT_COLUMNS = ("name", "species", "muscle", "temperature_c", "status")

_LONG_TEXT = Text().with_variant(LONGTEXT(), "mysql")

metadata = MetaData()

schema_meta = Table(
    "schema_meta", metadata,
    Column("key", String(64), primary_key=True),
    Column("value", String(255), nullable=False),
)

fits = Table(
    "fits", metadata,
    Column("fit_id", Integer, primary_key=True, autoincrement=True),
    Column("name", String(255), nullable=False, unique=True),
    Column("title", Text),
    Column("muscle", String(255)),
    Column("species", String(255)),
    Column("temperature_c", Float),
    Column("literature", String(255)),
    Column("model", String(64), nullable=False),
    Column("status", String(32), nullable=False),
    Column("feasible", Boolean, nullable=False),
    Column("converged", Boolean),
    Column("n_draws", Integer),
    Column("ls_chisqr", Float),
    Column("ls_redchi", Float),
    Column("ls_aic", Float),
    Column("ls_bic", Float),
    Column("ls_n_data", Integer),
    Column("ls_success", Boolean),
    Column("spec_path", Text),
    Column("spec_sha256", String(64)),
    Column("data_sha256", Text),
    Column("twitchfit_version", String(64)),
    Column("seed", Integer),
    Column("created_at", String(40), nullable=False),
    Column("result_hash", String(64), nullable=False),
    Column("summary_json", _LONG_TEXT, nullable=False),
)


def _statistics_columns():
    return [Column(name, Float) for name in STATISTICS] + [
        Column("n_draws", Integer), Column("n_non_finite", Integer)]


parameters = Table(
    "parameters", metadata,
    Column("parameter_id", Integer, primary_key=True, autoincrement=True),
    Column("fit_id", Integer, ForeignKey("fits.fit_id", ondelete="CASCADE"), nullable=False),
    Column("parameter", String(64), nullable=False),
    Column("unit", String(64)),
    Column("vary", Boolean, nullable=False),
    Column("initial", Float),
    Column("lower", Float),
    Column("upper", Float),
    *_statistics_columns(),
    Column("prior", Text),
    Column("prior_dist", String(64)),
    Column("from_prior", Boolean),
    UniqueConstraint("fit_id", "parameter", name="uq_parameters_fit_parameter"),
)

derived = Table(
    "derived", metadata,
    Column("derived_id", Integer, primary_key=True, autoincrement=True),
    Column("fit_id", Integer, ForeignKey("fits.fit_id", ondelete="CASCADE"), nullable=False),
    Column("quantity", String(64), nullable=False),
    Column("unit", String(64)),
    *[column for column in _statistics_columns() if column.name != "ls_stderr"],
    UniqueConstraint("fit_id", "quantity", name="uq_derived_fit_quantity"),
)

targets = Table(
    "targets", metadata,
    Column("target_id", Integer, primary_key=True, autoincrement=True),
    Column("fit_id", Integer, ForeignKey("fits.fit_id", ondelete="CASCADE"), nullable=False),
    Column("target_index", Integer, nullable=False),
    Column("kind", String(32), nullable=False),
    Column("quantity", String(32), nullable=False),
    Column("value", Float),
    Column("sd", Float),
    Column("sd_origin", String(32)),
    Column("unit", String(64)),
    Column("signal", String(32)),
    Column("literature", String(255)),
    Column("source", Text),
    Column("path", Text),
    Column("sha256", String(64)),
    UniqueConstraint("fit_id", "target_index", "quantity", name="uq_targets_fit_index_quantity"),
)

#: The tables in dependency order (parents first).
TABLES = (schema_meta, fits, parameters, derived, targets)
_CHILD_TABLES = (parameters, derived, targets)


class OptionalDependencyError(TwitchfitError, ImportError):
    """An optional extra (e.g. ``twitchfit[parquet]``) is needed but not installed."""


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


# --------------------------------------------------------------------------------------------------
# Connecting
# --------------------------------------------------------------------------------------------------
def _url_text(url) -> str:
    if isinstance(url, URL):
        return url.render_as_string(hide_password=True)
    return str(url)


def _parse_url(url) -> URL:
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
                        f"{_short(url)}", field="url", value=url)
    try:
        return make_url(url)
    except (ArgumentError, ValueError) as error:
        raise DataError(f"{url!r} is not a valid database URL ({error})", field="url",
                        value=url) from None


def _sqlite_file(url: URL) -> Path | None:
    """The file of a SQLite URL, or None for in-memory and non-SQLite databases."""
    if url.get_backend_name() != "sqlite":
        return None
    database = url.database or ""
    if database in ("", ":memory:") or database.startswith("file:"):
        return None
    return Path(database)


#: Seconds a SQLite connection waits for another writer (a concurrent export) before giving up.
SQLITE_BUSY_TIMEOUT_S = 120.0


#: Execution option of a connection whose transactions write (``BEGIN IMMEDIATE`` on SQLite).
WRITE_OPTION = "twitchfit_write"


def _add_sqlite_transactions(engine: Engine) -> None:
    """Make pysqlite honour transactions fully (DDL included) and enforce foreign keys.

    The ``sqlite3`` module otherwise commits DDL on its own and begins transactions late; this is the
    recipe from the SQLAlchemy documentation ("Serializable isolation / Savepoints / Transactional DDL").
    A connection with the execution option :data:`WRITE_OPTION` (an export) begins with ``BEGIN
    IMMEDIATE``, taking the write lock before its first read: two exports into one file then run one
    after the other (the second waits up to :data:`SQLITE_BUSY_TIMEOUT_S`) instead of both reading and one
    failing with "database is locked" when it tries to write.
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
        Any SQLAlchemy URL (``sqlite:///params.sqlite``, ``postgresql+psycopg://user@host/db``, ...);
        a plain path (no ``://``) means SQLite at that path. ``sqlite://`` is an in-memory database
        that lives as long as the returned engine.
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
    parsed = _parse_url(url)
    shown = parsed.render_as_string(hide_password=True)
    sqlite_file = _sqlite_file(parsed)
    if sqlite_file is not None:
        if sqlite_file.is_dir():
            raise DataError(f"the database {shown!r} is a folder, not a SQLite file", field="url",
                            value=shown)
        if not create and not sqlite_file.is_file():
            raise DataError(f"no database at {shown!r} (export results into it first)",
                            field="url", value=shown)
        if create and not sqlite_file.parent.is_dir():
            raise DataError(f"the folder {str(sqlite_file.parent)!r} of the database {shown!r} does "
                            "not exist", field="url", value=shown)
    pysqlite = parsed.get_backend_name() == "sqlite" and parsed.get_driver_name() in ("pysqlite", "")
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
        raise DataError(f"cannot connect to the database {shown!r} ({_error_text(error)})",
                        field="url", value=shown) from None
    return engine


def _error_text(error: SQLAlchemyError) -> str:
    original = getattr(error, "orig", None)
    text = str(original if original is not None else error)
    return text.splitlines()[0] if text else type(error).__name__


class _Database:
    """Context manager: an engine for a URL (disposed at exit) or a caller's engine (left open)."""

    def __init__(self, url, *, create: bool):
        self.owned = not isinstance(url, Engine)
        self.engine = connect(url, create=create)
        self.shown = self.engine.url.render_as_string(hide_password=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if self.owned:
            self.engine.dispose()
        return False


def _check_schema(connection, shown: str) -> None:
    """Refuse a database that is not a twitchfit database of a known layout."""
    names = set(inspect(connection).get_table_names())
    missing = [table.name for table in TABLES if table.name not in names]
    if missing:
        raise DataError(f"{shown!r} is not a twitchfit parameter database (no table "
                        f"{missing[0]!r})",
                        field="url", value=shown)
    version = connection.execute(select(schema_meta.c.value).where(
        schema_meta.c.key == "schema_version")).scalar_one_or_none()
    _check_version(version, shown)


def _check_version(version, shown: str) -> None:
    try:
        number = int(version)
    except (TypeError, ValueError):
        raise DataError(f"no valid schema_version (got {_short(version)})",
                        field="schema_meta.schema_version",
                        value=version, file=shown) from None
    if number > SCHEMA_VERSION:
        raise DataError(f"the database has table layout {number}, newer than this twitchfit's "
                        f"{SCHEMA_VERSION}; upgrade twitchfit", field="schema_meta.schema_version",
                        value=number, file=shown)


def _ensure_schema(connection, shown: str) -> None:
    """Create missing tables and the schema_meta rows (inside the caller's transaction)."""
    from .. import __version__

    metadata.create_all(connection, checkfirst=True)
    version = connection.execute(select(schema_meta.c.value).where(
        schema_meta.c.key == "schema_version")).scalar_one_or_none()
    if version is None:
        connection.execute(insert(schema_meta), [
            {"key": "schema_version", "value": str(SCHEMA_VERSION)},
            {"key": "created_by", "value": f"twitchfit {__version__}"}])
    else:
        _check_version(version, shown)


# --------------------------------------------------------------------------------------------------
# Reading and checking summaries
# --------------------------------------------------------------------------------------------------
_NO_VALUE = object()


def _short(value, limit: int = 80) -> str:
    """``repr`` of a value, cut to ``limit`` characters for messages."""
    text = repr(value)
    return text if len(text) <= limit else text[:limit - 3] + "..."


class _Checker:
    """Typed access to a summary's fields; failures name the file, the dotted field and the value."""

    def __init__(self, file: str):
        self.file = file

    def fail(self, message: str, field: str, value=_NO_VALUE):
        if value is not _NO_VALUE:
            message = f"{message} (got {_short(value)})"
        raise DataError(message, file=self.file, field=field,
                        value=None if value is _NO_VALUE else value)

    def get(self, mapping: dict, key: str, where: str, kind: str, *, required: bool = True):
        field = f"{where}.{key}" if where else key
        if key not in mapping:
            if required:
                self.fail("missing field", field)
            return None
        return self.check(mapping[key], field, kind)

    def check(self, value, field: str, kind: str):
        optional = kind.endswith("?")
        kind = kind.rstrip("?")
        if value is None:
            if optional:
                return None
            self.fail(f"must be {_KIND_TEXT[kind]}, not null", field, value)
        if kind == "number":
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                self.fail("must be a number", field, value)
            if not math.isfinite(value):
                self.fail("must be a finite number", field, value)
            return float(value)
        if kind == "int":
            if isinstance(value, bool) or not isinstance(value, int):
                self.fail("must be a whole number", field, value)
            return value
        types = {"str": str, "bool": bool, "dict": dict, "list": list}
        if not isinstance(value, types[kind]):
            self.fail(f"must be {_KIND_TEXT[kind]}, not {type(value).__name__}", field, value)
        return value


_KIND_TEXT = {"number": "a number", "int": "a whole number", "str": "text", "bool": "true or false",
              "dict": "an object", "list": "a list"}


@dataclass(frozen=True)
class _LoadedResult:
    """One result folder's summary, checked and turned into rows."""

    folder: str
    name: str
    result_hash: str
    fit: dict
    parameters: list
    derived: list
    targets: list


def _load_result(result_dir) -> _LoadedResult:
    """Read and check one result folder's ``summary.json`` and build its database rows.

    Raises
    ------
    DataError
        If the folder has no ``summary.json``, it is not valid UTF-8 JSON, or a field the database
        needs is missing or of the wrong type (naming the file, the dotted field and the value).
    """
    folder = Path(result_dir)
    raw, path = read_summary_bytes(folder)
    summary = parse_summary(raw, path)
    text = raw.decode("utf-8")
    check = _Checker(str(path))
    result_hash = hashlib.sha256(raw).hexdigest()
    fit = _fit_row(check, summary, text, result_hash)
    return _LoadedResult(str(folder), fit["name"], result_hash, fit,
                         _parameter_rows(check, summary), _derived_rows(check, summary),
                         _target_rows(check, summary))


def _fit_row(check: _Checker, summary: dict, text: str, result_hash: str) -> dict:
    name = check.get(summary, "name", "", "str")
    if not name.strip():
        check.fail("must not be empty", "name", name)
    status = check.get(summary, "status", "", "str")
    if status not in STATUSES:
        check.fail(f"must be one of {', '.join(STATUSES)}", "status", status)
    condition = check.get(summary, "condition", "", "dict")
    least = check.get(summary, "least_squares", "", "dict")
    provenance = check.get(summary, "provenance", "", "dict")
    # Checked for its type only: an infeasible fit may carry a posterior too (where the target lies within
    # the tolerance of the reachable region, the posterior of the closest reachable twitches is sampled).
    check.get(summary, "posterior", "", "dict?")
    diagnostics = check.get(summary, "diagnostics", "", "dict?", required=False) or {}
    converged = check.get(diagnostics, "converged", "diagnostics", "bool?", required=False)
    n_draws = check.get(diagnostics, "n_draws", "diagnostics", "int?", required=False)
    return {
        "name": name,
        "title": check.get(summary, "title", "", "str?"),
        "muscle": check.get(condition, "muscle", "condition", "str?", required=False),
        "species": check.get(condition, "species", "condition", "str?", required=False),
        "temperature_c": check.get(condition, "temperature_c", "condition", "number?", required=False),
        "literature": check.get(condition, "literature", "condition", "str?", required=False),
        "model": check.get(summary, "model", "", "str"),
        "status": status,
        "feasible": check.get(summary, "feasible", "", "bool"),
        "converged": converged,
        "n_draws": n_draws,
        "ls_chisqr": check.get(least, "chisqr", "least_squares", "number?", required=False),
        "ls_redchi": check.get(least, "redchi", "least_squares", "number?", required=False),
        "ls_aic": check.get(least, "aic", "least_squares", "number?", required=False),
        "ls_bic": check.get(least, "bic", "least_squares", "number?", required=False),
        "ls_n_data": check.get(least, "n_data", "least_squares", "int?", required=False),
        "ls_success": check.get(least, "success", "least_squares", "bool?", required=False),
        "spec_path": check.get(provenance, "spec_path", "provenance", "str?"),
        "spec_sha256": check.get(provenance, "spec_sha256", "provenance", "str"),
        "data_sha256": data_sha256(summary, _checker=check),
        "twitchfit_version": check.get(provenance, "twitchfit_version", "provenance", "str"),
        "seed": check.get(provenance, "seed", "provenance", "int?"),
        "result_hash": result_hash,
        "summary_json": text,
    }


def data_sha256(summary: dict, *, _checker: _Checker | None = None) -> str | None:
    """The combined data hash of a summary (the rule is in the module docstring).

    Parameters
    ----------
    summary : dict
        A fit's ``summary.json`` contents.

    Returns
    -------
    str or None
        A SHA-256 hex digest, ``literature:<row id>``, or None when no target comes from a file or the
        literature table.
    """
    check = _checker or _Checker("summary")
    items = []
    for index, target in enumerate(check.get(summary, "targets", "", "list")):
        where = f"targets[{index}]"
        target = check.check(target, where, "dict")
        kind = check.get(target, "kind", where, "str")
        if kind == "trace":
            data = check.get(target, "data", where, "dict")
            items.append(check.get(data, "sha256", f"{where}.data", "str"))
        else:
            literature = check.get(target, "literature", where, "str?", required=False)
            if literature is not None:
                items.append(f"literature:{literature}")
    if not items:
        return None
    if len(items) == 1:
        return items[0]
    return hashlib.sha256("".join(item + "\n" for item in items).encode("utf-8")).hexdigest()


def _posterior_block(check: _Checker, summary: dict, part: str) -> dict:
    posterior = summary.get("posterior")
    if posterior is None:
        return {}
    return check.get(posterior, part, "posterior", "dict")


def _statistics(check: _Checker, block: dict, name: str, where: str) -> dict:
    """Posterior statistics of one entry (all None when absent)."""
    row = {key: None for key in (*_POSTERIOR_KEYS, "n_draws", "n_non_finite")}
    if name not in block:
        return row
    where = f"{where}.{name}"
    entry = check.check(block[name], where, "dict")
    for key in _POSTERIOR_KEYS:
        row[key] = check.get(entry, key, where, "number?")
    row["n_draws"] = check.get(entry, "n", where, "int?", required=False)
    row["n_non_finite"] = check.get(entry, "n_non_finite", where, "int?", required=False)
    return row


def _parameter_rows(check: _Checker, summary: dict) -> list:
    declared = check.get(summary, "parameters", "", "dict")
    least = check.get(check.get(summary, "least_squares", "", "dict"), "parameters", "least_squares",
                      "dict")
    posterior = _posterior_block(check, summary, "parameters")
    widths = check.get(summary, "prior_vs_posterior", "", "dict?", required=False) or {}
    rows = []
    for name, entry in declared.items():
        where = f"parameters.{name}"
        entry = check.check(entry, where, "dict")
        vary = check.get(entry, "vary", where, "bool")
        initial = check.get(entry, "value", where, "number")
        if name in least:
            fitted = check.check(least[name], f"least_squares.parameters.{name}", "dict")
            ls_value = check.get(fitted, "value", f"least_squares.parameters.{name}", "number?")
            ls_stderr = check.get(fitted, "stderr", f"least_squares.parameters.{name}", "number?")
        elif vary:
            check.fail("a varied parameter has no least-squares entry", f"least_squares.parameters.{name}")
        else:
            ls_value, ls_stderr = initial, None
        prior = check.get(entry, "prior", where, "dict?", required=False)
        prior_text = prior_dist = None
        if prior is not None:
            prior_text = check.get(prior, "describe", f"{where}.prior", "str?", required=False)
            if prior_text is None:
                prior_text = check.get(prior, "description", f"{where}.prior", "str?", required=False)
            prior_dist = check.get(prior, "dist", f"{where}.prior", "str?", required=False)
        width = widths.get(name)
        from_prior = None
        if width is not None:
            width = check.check(width, f"prior_vs_posterior.{name}", "dict")
            from_prior = check.get(width, "from_prior", f"prior_vs_posterior.{name}", "bool?",
                                   required=False)
        rows.append({
            "parameter": name, "unit": check.get(entry, "unit", where, "str?", required=False),
            "vary": vary, "initial": initial,
            "lower": check.get(entry, "min", where, "number?", required=False),
            "upper": check.get(entry, "max", where, "number?", required=False),
            "ls_value": ls_value, "ls_stderr": ls_stderr,
            **_statistics(check, posterior, name, "posterior.parameters"),
            "prior": prior_text, "prior_dist": prior_dist, "from_prior": from_prior,
        })
    for name in posterior:
        if name not in declared:
            check.fail("posterior of a parameter that is not declared", f"posterior.parameters.{name}")
    return rows


def _derived_rows(check: _Checker, summary: dict) -> list:
    least = check.get(summary, "least_squares_derived", "", "dict")
    posterior = _posterior_block(check, summary, "derived")
    units = check.get(check.get(summary, "units", "", "dict"), "derived", "units", "dict?",
                      required=False) or {}
    rows = []
    for name in _ordered(set(least) | set(posterior), DERIVED_ORDER):
        rows.append({
            "quantity": name,
            "unit": check.get(units, name, "units.derived", "str?", required=False),
            "ls_value": check.get(least, name, "least_squares_derived", "number?", required=False),
            **_statistics(check, posterior, name, "posterior.derived"),
        })
    return rows


def _target_rows(check: _Checker, summary: dict) -> list:
    units = check.get(check.get(summary, "units", "", "dict"), "derived", "units", "dict?",
                      required=False) or {}
    rows = []
    for index, target in enumerate(check.get(summary, "targets", "", "list")):
        where = f"targets[{index}]"
        target = check.check(target, where, "dict")
        kind = check.get(target, "kind", where, "str")
        base = {"target_index": index, "kind": kind, "value": None, "sd": None, "sd_origin": None,
                "unit": None, "signal": None, "literature": None, "source": None, "path": None,
                "sha256": None}
        if kind == "features":
            base["literature"] = check.get(target, "literature", where, "str?", required=False)
            base["source"] = check.get(target, "source", where, "str?", required=False)
            for quantity in ("t_c", "t_half", "f_peak"):
                value = check.get(target, quantity, where, "number?", required=quantity != "f_peak")
                if value is None:
                    continue
                origin = check.get(target, f"{quantity}_sd_origin", where, "str?", required=False)
                rows.append({**base, "quantity": quantity, "value": value,
                             "sd": check.get(target, f"{quantity}_sd", where, "number?"),
                             "sd_origin": origin or "spec",
                             "unit": "ms" if quantity != "f_peak" else units.get("f_peak")})
        elif kind == "trace":
            data = check.get(target, "data", where, "dict")
            noise = check.get(target, "noise_sd", where, "number?", required=False)
            rows.append({**base, "quantity": "trace", "sd": noise,
                         "sd_origin": "spec" if noise is not None else "fitted",
                         "unit": check.get(data, "unit", f"{where}.data", "str?", required=False),
                         "signal": check.get(target, "signal", where, "str?", required=False),
                         "path": check.get(data, "source", f"{where}.data", "str"),
                         "sha256": check.get(data, "sha256", f"{where}.data", "str")})
        else:
            check.fail("must be 'features' or 'trace'", f"{where}.kind", kind)
    return rows


def _ordered(names, order) -> list:
    rank = {name: i for i, name in enumerate(order)}
    return sorted(names, key=lambda name: (rank.get(name, len(rank)), name))


# --------------------------------------------------------------------------------------------------
# Export
# --------------------------------------------------------------------------------------------------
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

    Raises
    ------
    DataError
        If a folder has no ``summary.json``, a summary is malformed, two folders hold the same fit
        name, the URL is bad, or the database refuses the write. Nothing is written in any of these
        cases: all summaries are checked first, and the writes are one transaction.
    """
    if isinstance(result_dirs, (str, os.PathLike)):
        result_dirs = [result_dirs]
    loaded = [_load_result(folder) for folder in result_dirs]
    seen = {}
    for item in loaded:
        if item.name in seen:
            raise DataError(f"fit name {item.name!r} is also in {seen[item.name]}; export one of them",
                            file=str(Path(item.folder) / SUMMARY_FILE), field="name", value=item.name)
        seen[item.name] = str(Path(item.folder) / SUMMARY_FILE)
    new_file = None if isinstance(url, Engine) else _sqlite_file(_parse_url(url))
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
    with _Database(url, create=True) as database:
        try:
            with database.engine.connect().execution_options(**{WRITE_OPTION: True}) as connection, \
                    connection.begin():
                _ensure_schema(connection, database.shown)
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
                            f"written ({_error_text(error)})", field="url",
                            value=database.shown) from None
        return ExportReport(database.shown, tuple(inserted), tuple(replaced), tuple(unchanged))


def _insert_children(connection, fit_id: int, item: _LoadedResult) -> None:
    for table, rows in ((parameters, item.parameters), (derived, item.derived),
                        (targets, item.targets)):
        if rows:
            connection.execute(insert(table), [{**row, "fit_id": fit_id} for row in rows])


def _insert_fit(connection, item: _LoadedResult, created_at: str) -> None:
    result = connection.execute(insert(fits).values(**item.fit, created_at=created_at))
    _insert_children(connection, result.inserted_primary_key[0], item)


def _replace_fit(connection, fit_id: int, item: _LoadedResult, created_at: str) -> None:
    for table in _CHILD_TABLES:
        connection.execute(delete(table).where(table.c.fit_id == fit_id))
    connection.execute(update(fits).where(fits.c.fit_id == fit_id).values(**item.fit,
                                                                          created_at=created_at))
    _insert_children(connection, fit_id, item)


# --------------------------------------------------------------------------------------------------
# Queries
# --------------------------------------------------------------------------------------------------
def _dtype(column) -> str | None:
    kind = column.type
    if isinstance(kind, Boolean):
        return "boolean"
    if isinstance(kind, Integer):
        return "Int64"
    if isinstance(kind, Float):
        return "float64"
    return None


def _frame(connection, statement) -> pd.DataFrame:
    """Run a select and return a DataFrame with dtypes from the column types (nullable ints, bools)."""
    columns = list(statement.selected_columns)
    rows = connection.execute(statement).all()
    frame = pd.DataFrame([tuple(row) for row in rows], columns=[c.key for c in columns], dtype=object)
    for column in columns:
        dtype = _dtype(column)
        if dtype is not None:
            frame[column.key] = frame[column.key].astype(dtype)
        else:  # text: pandas' default string dtype where it has one (pandas 3), else object
            frame[column.key] = frame[column.key].infer_objects()
    return frame


def _read(url, reader):
    with _Database(url, create=False) as database:
        try:
            with database.engine.begin() as connection:
                _check_schema(connection, database.shown)
                return reader(connection, database.shown)
        except SQLAlchemyError as error:
            raise DataError(f"cannot read the database {database.shown!r} ({_error_text(error)})",
                            field="url",
                            value=database.shown) from None


def _fit_columns(include_summary: bool):
    return [c for c in fits.c if include_summary or c.key != "summary_json"]


def _matches_text(series: pd.Series, text: str) -> pd.Series:
    wanted = str(text).casefold()
    return series.map(lambda value: isinstance(value, str) and wanted in value.casefold()).astype(bool)


def _as_list(value, field: str) -> list:
    if isinstance(value, str):
        return [value]
    try:
        return list(value)
    except TypeError:
        raise DataError(f"must be text or a list of text (got {_short(value)})", field=field,
                        value=value) from None


def _filter_fits(frame: pd.DataFrame, *, name=None, species=None, muscle=None, status=None,
                 model=None, feasible=None, temperature_c=None) -> pd.DataFrame:
    keep = pd.Series(True, index=frame.index)
    if name is not None:
        keep &= frame["name"].isin(_as_list(name, "name"))
    if species is not None:
        keep &= _matches_text(frame["species"], species)
    if muscle is not None:
        keep &= _matches_text(frame["muscle"], muscle)
    if status is not None:
        wanted = _as_list(status, "status")
        for value in wanted:
            if value not in STATUSES:
                raise DataError(f"must be one of {', '.join(STATUSES)} (got {_short(value)})",
                                field="status", value=value)
        keep &= frame["status"].isin(wanted)
    if model is not None:
        keep &= frame["model"].isin(_as_list(model, "model"))
    if feasible is not None:
        if not isinstance(feasible, bool):
            raise DataError(f"must be true or false (got {_short(feasible)})", field="feasible",
                            value=feasible)
        keep &= frame["feasible"].fillna(not feasible).astype(bool) == feasible
    if temperature_c is not None:
        temperature = frame["temperature_c"].astype(float)
        if isinstance(temperature_c, (tuple, list)):
            if len(temperature_c) != 2:
                raise DataError(f"must be a temperature or a (low, high) pair, degrees C (got "
                                f"{_short(temperature_c)})",
                                field="temperature_c", value=temperature_c)
            low, high = (float(v) for v in temperature_c)
            keep &= (temperature >= low) & (temperature <= high)
        else:
            keep &= (temperature - float(temperature_c)).abs() <= 1e-9
    return frame[keep.to_numpy()].reset_index(drop=True)


def list_fits(url=DEFAULT_URL, *, name=None, species=None, muscle=None, status=None, model=None,
              feasible=None, temperature_c=None) -> pd.DataFrame:
    """The fits in the database (one row each, without ``summary_json``), sorted by name.

    Parameters
    ----------
    url : str, path, URL or Engine
    name : str or list of str, optional
        Exact fit names.
    species, muscle : str, optional
        Case-insensitive substring (``"cat"`` matches ``"Cat"``; ``"frog"`` matches
        ``"Frog (Rana temporaria)"``).
    status : str or list of str, optional
        ``ok``, ``not_converged``, ``infeasible``.
    model : str or list of str, optional
    feasible : bool, optional
    temperature_c : float or (float, float), optional
        The temperature, degrees C (equal to within 1e-9), or an inclusive range.

    Raises
    ------
    DataError
        If the database does not exist or is not a twitchfit database, or a filter value is invalid.
    """
    filters = {"name": name, "species": species, "muscle": muscle, "status": status,
               "model": model, "feasible": feasible, "temperature_c": temperature_c}

    def reader(connection, _shown):
        frame = _frame(connection, select(*_fit_columns(False)).order_by(fits.c.name))
        return _filter_fits(frame, **filters)

    return _read(url, reader)


def _child_frame(connection, table, fit_ids=None, *, with_name: bool = True) -> pd.DataFrame:
    own = [c for c in table.c]
    columns = own[:2] + ([fits.c.name] if with_name else []) + own[2:]
    statement = select(*columns).join(fits, fits.c.fit_id == table.c.fit_id)
    if fit_ids is not None:
        statement = statement.where(table.c.fit_id.in_(list(fit_ids)))
    order = [fits.c.name] + ([table.c.target_index] if table is targets else [])
    return _frame(connection, statement.order_by(*order, own[0]))


def get_fit(url, name: str) -> dict:
    """One fit's rows: ``{"fit", "parameters", "derived", "targets"}`` as DataFrames.

    ``fit`` has one row, including ``summary_json``; ``parameters`` and ``derived`` are in display
    order (k1, k1_star, ..., then t_c, t_half, ...); ``targets`` in spec order.

    Raises
    ------
    DataError
        If no fit has this name (close names are suggested), or the database cannot be read.
    """

    def reader(connection, shown):
        fit = _frame(connection, select(*_fit_columns(True)).where(fits.c.name == name))
        if fit.empty:
            known = list(connection.execute(select(fits.c.name)).scalars())
            close = difflib.get_close_matches(str(name), known, n=3)
            hint = f"; did you mean {', '.join(map(repr, close))}?" if close else (
                f"; the database has {len(known)} fits" + (" (see list_fits)" if known else ""))
            raise DataError(f"no fit named {name!r}{hint}", file=shown, field="name", value=name)
        fit_id = int(fit["fit_id"].iloc[0])
        out = {"fit": fit}
        for table, key, order in ((parameters, "parameter", PARAMETER_ORDER),
                                  (derived, "quantity", DERIVED_ORDER)):
            frame = _child_frame(connection, table, [fit_id])
            out[table.name] = _sort_by_name_order(frame, key, order)
        out["targets"] = _child_frame(connection, targets, [fit_id])
        return out

    return _read(url, reader)


def _sort_by_name_order(frame: pd.DataFrame, key: str, order) -> pd.DataFrame:
    if frame.empty:
        return frame
    rank = {name: i for i, name in enumerate(_ordered(frame[key].unique(), order))}
    sort_key = frame[key].map(rank)
    return (frame.assign(_rank=sort_key).sort_values(["name", "_rank"], kind="stable")
            .drop(columns="_rank").reset_index(drop=True))


def _statistics_table(url, table, key: str, order, *, statistic, wide, filters) -> pd.DataFrame:
    allowed = [c for c in STATISTICS if c in table.c]
    if statistic is None and wide:
        statistic = "median"
    if statistic is not None and statistic not in allowed:
        raise DataError(f"must be one of {', '.join(allowed)} (got {_short(statistic)})",
                        field="statistic", value=statistic)

    def reader(connection, _shown):
        fit_frame = _filter_fits(_frame(connection, select(*_fit_columns(False))), **filters)
        rows = _child_frame(connection, table, fit_frame["fit_id"].tolist(), with_name=False)
        return fit_frame, rows

    fit_frame, rows = _read(url, reader)
    info = fit_frame[["fit_id", *_FIT_COLUMNS]]
    long = info.merge(rows, on="fit_id", how="inner")
    long = _sort_by_name_order(long, key, order)
    units = dict(zip(long[key], long["unit"])) if not long.empty else {}
    long = long.drop(columns=["fit_id", table.c[0].key])
    if not wide:
        if statistic is not None:
            long = long[[*_FIT_COLUMNS, key, "unit", statistic]]
        long.attrs["statistic"] = statistic
        return long
    names = _ordered(long[key].unique(), order)
    pivot = long.pivot(index="name", columns=key, values=statistic)
    out = fit_frame[list(_FIT_COLUMNS)].sort_values("name").merge(
        pivot.reset_index(), on="name", how="left")
    out = out[[*_FIT_COLUMNS, *names]]
    for column in names:
        out[column] = out[column].astype(float)
    out.columns.name = None
    out.attrs["statistic"] = statistic
    out.attrs["units"] = {name: units.get(name) for name in names}
    return out.reset_index(drop=True)


def parameters_table(url=DEFAULT_URL, species=None, muscle=None, status=None, statistic=None,
                     wide=False, *, name=None, model=None, feasible=None,
                     temperature_c=None) -> pd.DataFrame:
    """Parameter statistics of many fits at once.

    ``parameters_table(db, species="cat", wide=True, statistic="median")`` gives one row per cat fit and
    one column per parameter holding its posterior median.

    Parameters
    ----------
    url : str, path, URL or Engine
    species, muscle, status, name, model, feasible, temperature_c : optional
        Filters on the fits, as in :func:`list_fits` (species and muscle: case-insensitive substring).
    statistic : str, optional
        One of ``ls_value``, ``ls_stderr``, ``mean``, ``sd``, ``median``, ``q05``, ``q95``. Long form:
        keep only that statistic (default: all of them). Wide form: the statistic in the cells
        (default ``median``).
    wide : bool
        False: one row per fit and parameter (columns name, species, muscle, temperature_c, status,
        parameter, unit, vary, initial, lower, upper, the statistics, n_draws, n_non_finite, prior,
        prior_dist, from_prior). True: one row per fit, one column per parameter; the units are in
        ``frame.attrs["units"]``. Parameters a fit lacks, and posterior statistics of fits without a
        posterior (infeasible) or of fixed parameters, are NaN.

    Returns
    -------
    pandas.DataFrame
        Rates in 1/ms (see the ``unit`` column).
    """
    filters = {"name": name, "species": species, "muscle": muscle, "status": status,
               "model": model, "feasible": feasible, "temperature_c": temperature_c}
    return _statistics_table(url, parameters, "parameter", PARAMETER_ORDER, statistic=statistic,
                             wide=wide, filters=filters)


def derived_table(url=DEFAULT_URL, species=None, muscle=None, status=None, statistic=None,
                  wide=False, *, name=None, model=None, feasible=None,
                  temperature_c=None) -> pd.DataFrame:
    """Derived-quantity statistics (t_c, t_half in ms, f_peak, impulse, ...) of many fits at once.

    As :func:`parameters_table`, with a ``quantity`` column instead of ``parameter`` (no ``ls_stderr``).
    """
    filters = {"name": name, "species": species, "muscle": muscle, "status": status,
               "model": model, "feasible": feasible, "temperature_c": temperature_c}
    return _statistics_table(url, derived, "quantity", DERIVED_ORDER, statistic=statistic,
                             wide=wide, filters=filters)


# --------------------------------------------------------------------------------------------------
# Flat exports
# --------------------------------------------------------------------------------------------------
def read_tables(url=DEFAULT_URL, *, include_summary: bool = False) -> dict:
    """All tables as DataFrames: ``schema_meta``, ``fits``, ``parameters``, ``derived``, ``targets``.

    The child tables carry the fit ``name`` next to ``fit_id``. ``fits.summary_json`` (the whole
    summary text) is left out unless ``include_summary``.
    """

    def reader(connection, _shown):
        out = {"schema_meta": _frame(connection, select(schema_meta).order_by(schema_meta.c.key)),
               "fits": _frame(connection, select(*_fit_columns(include_summary))
                              .order_by(fits.c.name))}
        for table in _CHILD_TABLES:
            out[table.name] = _child_frame(connection, table)
        return out

    return _read(url, reader)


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

    Every file is first written under a temporary name (:func:`twitchfit.results.folder.atomic_path`); only when
    all are complete are they renamed into place, so a failure part-way leaves no new file behind.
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
    ``summary_json`` column is left out unless ``include_summary`` (it exceeds spreadsheet cell limits).

    Returns
    -------
    list of pathlib.Path
        The files written.
    """
    return _write_tables(read_tables(url, include_summary=include_summary), out_dir, "csv",
                         lambda frame, path: frame.to_csv(path, index=False))


def require_pyarrow():
    """Raise :class:`OptionalDependencyError` unless pyarrow (``twitchfit[parquet]``) is installed."""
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
        records.append({key: (None if _is_missing(value) else _plain(value))
                        for key, value in row.items()})
    return records


def _is_missing(value) -> bool:
    try:
        return bool(pd.isna(value))
    except (TypeError, ValueError):
        return False


def _plain(value):
    if hasattr(value, "item"):
        return value.item()
    return value


def export_json(url, out_file, *, include_summary: bool = False) -> Path:
    """Write the database as plain JSON: a list of fits, each with its parameters, derived, targets.

    Each fit is an object of the ``fits`` columns plus ``"parameters"``, ``"derived"`` and
    ``"targets"`` lists of row objects (without the row and fit ids); nulls for missing values. With
    ``include_summary`` each fit also has ``"summary"``, its parsed ``summary.json``.

    Returns
    -------
    pathlib.Path
        The file written.
    """
    tables = read_tables(url, include_summary=include_summary)
    children = {}
    for table in _CHILD_TABLES:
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
        for table in _CHILD_TABLES:
            fit[table.name] = children[table.name].get(fit_id, [])
        payload.append(fit)
    out_file = Path(out_file)
    if out_file.parent != Path(""):
        _prepare_folder(out_file.parent)
    write_json(payload, out_file)
    return out_file


# --------------------------------------------------------------------------------------------------
# Text for the command line
# --------------------------------------------------------------------------------------------------
def _number(value, digits: int = 4) -> str:
    if _is_missing(value):
        return "-"
    return f"{float(value):.{digits}g}"


def _text(value) -> str:
    return "-" if _is_missing(value) else str(value)


def _table_text(header, rows, indent: str = "") -> list:
    widths = [max(len(str(cell)) for cell in column) for column in zip(header, *rows)]
    lines = []
    for row in (header, *rows):
        cells = [str(cell).ljust(width) for cell, width in zip(row, widths)]
        lines.append((indent + "  ".join(cells)).rstrip())
    return lines


def format_export_report(report: ExportReport) -> str:
    """One line per outcome of :func:`export_results` (inserted, replaced, unchanged)."""
    head = (f"{report.database}: {len(report.inserted)} inserted, {len(report.replaced)} replaced "
            f"(refit), {len(report.unchanged)} unchanged")
    lines = [head]
    for label, names in (("inserted", report.inserted), ("replaced", report.replaced),
                         ("unchanged", report.unchanged)):
        if names:
            lines.append(f"  {label}: {', '.join(names)}")
    return "\n".join(lines)


def format_fit_list(frame: pd.DataFrame) -> str:
    """The fits of :func:`list_fits` as a text table (name, species, muscle, °C, status, exported)."""
    if frame.empty:
        return "no fits"
    rows = []
    for fit in frame.itertuples(index=False):
        temperature = "-" if _is_missing(fit.temperature_c) else f"{fit.temperature_c:g}"
        rows.append([fit.name, _text(fit.species), _text(fit.muscle), temperature, fit.status,
                     _text(fit.created_at)])
    lines = _table_text(["name", "species", "muscle", "°C", "status", "exported (UTC)"], rows)
    lines.append(f"{len(rows)} fit{'s' if len(rows) != 1 else ''}")
    return "\n".join(lines)


def format_fit(details: dict) -> str:
    """One fit from :func:`get_fit` as text: condition, provenance, parameters, derived, targets."""
    fit = details["fit"].iloc[0]
    temperature = "-" if _is_missing(fit["temperature_c"]) else f"{fit['temperature_c']:g} °C"
    feasible = "feasible" if bool(fit["feasible"]) else "infeasible targets"
    lines = [f"{fit['name']}: {_text(fit['title'])}",
             f"  condition: species {_text(fit['species'])}, muscle {_text(fit['muscle'])}, "
             f"{temperature}" + ("" if _is_missing(fit["literature"])
                                 else f", literature {fit['literature']}"),
             (f"  status {fit['status']} ({feasible}), model {fit['model']}, "
              f"seed {_text(fit['seed'])}, posterior draws {_text(fit['n_draws'])}"),
             f"  spec {_text(fit['spec_path'])} (sha256 {_text(fit['spec_sha256'])})",
             f"  data {_text(fit['data_sha256'])}",
             (f"  twitchfit {_text(fit['twitchfit_version'])}, exported {fit['created_at']}, "
              f"result sha256 {fit['result_hash']}"), ""]
    header = ["parameter", "unit", "least sq.", "stderr", "post. median", "90 % interval", "prior"]
    rows = []
    for row in details["parameters"].itertuples(index=False):
        interval = "-" if _is_missing(row.q05) else f"[{_number(row.q05)}, {_number(row.q95)}]"
        fixed = "" if bool(row.vary) else " (fixed)"
        rows.append([row.parameter, _text(row.unit), _number(row.ls_value) + fixed,
                     _number(row.ls_stderr), _number(row.median), interval, _text(row.prior)])
    lines += _table_text(header, rows, "  ")
    if not details["derived"].empty:
        lines.append("")
        rows = []
        for row in details["derived"].itertuples(index=False):
            interval = "-" if _is_missing(row.q05) else f"[{_number(row.q05)}, {_number(row.q95)}]"
            rows.append([row.quantity, _text(row.unit), _number(row.ls_value), _number(row.median),
                         interval])
        lines += _table_text(["derived", "unit", "least sq.", "post. median", "90 % interval"], rows,
                             "  ")
    if not details["targets"].empty:
        lines += ["", "  targets:"]
        for row in details["targets"].itertuples(index=False):
            if row.kind == "trace":
                noise = ("noise sd fitted" if _is_missing(row.sd)
                         else f"noise sd {_number(row.sd)} {_text(row.unit)}")
                lines.append(f"    [{row.target_index}] trace ({_text(row.signal)}) {row.path} "
                             f"(sha256 {row.sha256}), {noise}")
            else:
                origin = "" if _is_missing(row.sd_origin) else f" (sd from {row.sd_origin})"
                source = "" if _is_missing(row.literature) else f", literature {row.literature}"
                lines.append(f"    [{row.target_index}] {row.quantity} = {_number(row.value)} +- "
                             f"{_number(row.sd)} {_text(row.unit)}{origin}{source}")
    return "\n".join(lines)
