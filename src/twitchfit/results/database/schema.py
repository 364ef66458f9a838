"""The tables of the parameter database and their layout version, with the upgrade from older
layouts.

``schema_meta`` holds ``schema_version`` (:data:`SCHEMA_VERSION`) and the twitchfit version that
created the database. A database of a newer layout is refused; an older one (twitchfit 0.1 wrote
layout 1, the releases before ``trace_noise`` layout 2) is upgraded in place by
:func:`upgrade_schema`, keeping its rows, when it is next exported into or read.
"""
from __future__ import annotations

import json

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
    insert,
    inspect,
    select,
    text,
    update,
)
from sqlalchemy.dialects.mysql import LONGTEXT

from ...errors import DataError
from .connect import short_repr

#: Version of the table layout; a database written by a newer layout is refused, an older one
#: upgraded (:func:`upgrade_schema`). 1: twitchfit 0.1. 2: ``fits.least_squares_seed`` and
#: ``fits.summary_format`` (the ``format_version`` of the summary a row was made from). 3: the table
#: ``trace_noise`` (each trace target's noise model). 4: ``targets.temperature_c`` (each target's
#: own temperature in a multi-condition fit; None elsewhere). 5: ``targets.recording``,
#: ``targets.species`` and ``targets.muscle``, and ``targets.temperature_c`` the fit's own where
#: the target has none (each row its target's condition,
#: :func:`~twitchfit.results.database.rows.target_conditions`).
SCHEMA_VERSION = 5
#: Columns of the statistics a parameter or derived quantity has.
STATISTICS = ("ls_value", "ls_stderr", "mean", "sd", "median", "q05", "q95")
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
    Column("least_squares_seed", Integer),
    Column("summary_format", Integer),
    Column("created_at", String(40), nullable=False),
    Column("result_hash", String(64), nullable=False),
    Column("summary_json", _LONG_TEXT, nullable=False),
)


def _child_keys(row_id: str):
    """The row id and the ``fit_id`` (deleted with its fit) of a table of a fit's rows."""
    return [Column(row_id, Integer, primary_key=True, autoincrement=True),
            Column("fit_id", Integer, ForeignKey("fits.fit_id", ondelete="CASCADE"),
                   nullable=False)]


def _statistics_columns():
    return [Column(name, Float) for name in STATISTICS] + [
        Column("n_draws", Integer), Column("n_non_finite", Integer)]


parameters = Table(
    "parameters", metadata,
    *_child_keys("parameter_id"),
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
    *_child_keys("derived_id"),
    Column("quantity", String(64), nullable=False),
    Column("unit", String(64)),
    *[column for column in _statistics_columns() if column.name != "ls_stderr"],
    UniqueConstraint("fit_id", "quantity", name="uq_derived_fit_quantity"),
)

targets = Table(
    "targets", metadata,
    *_child_keys("target_id"),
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
    Column("temperature_c", Float),
    Column("recording", String(64)),
    Column("species", String(255)),
    Column("muscle", String(255)),
    UniqueConstraint("fit_id", "target_index", "quantity", name="uq_targets_fit_index_quantity"),
)

trace_noise = Table(
    "trace_noise", metadata,
    *_child_keys("trace_noise_id"),
    Column("target_index", Integer, nullable=False),
    Column("model", String(32), nullable=False),
    Column("requested", String(32)),
    Column("reason", Text),
    Column("pre_stimulus_lag1", Float),
    Column("pre_stimulus_n", Integer),
    Column("threshold", Float),
    *[Column(f"ar1_{name}", Float) for name in STATISTICS if name != "ls_stderr"],
    UniqueConstraint("fit_id", "target_index", name="uq_trace_noise_fit_index"),
)

#: The tables in dependency order (parents first).
TABLES = (schema_meta, fits, parameters, derived, targets, trace_noise)
CHILD_TABLES = (parameters, derived, targets, trace_noise)
#: Tables an older layout lacks, with the layout that added them (its upgrade creates them).
_ADDED_IN = {"trace_noise": 3}


def _stored_version(connection):
    """The ``schema_version`` row of ``schema_meta`` (text), or None."""
    return connection.execute(select(schema_meta.c.value).where(
        schema_meta.c.key == "schema_version")).scalar_one_or_none()


def check_schema(connection, shown: str) -> None:
    """Refuse a database that is not a twitchfit database of a known layout; upgrade an older layout
    (inside the caller's transaction, so a reader of a 0.1 database sees the current columns)."""
    names = set(inspect(connection).get_table_names())
    missing = [table.name for table in TABLES
               if table.name not in names and table.name not in _ADDED_IN]
    if missing:
        raise DataError(f"{shown!r} is not a twitchfit parameter database (no table "
                        f"{missing[0]!r})",
                        field="url", value=shown)
    version = _check_version(_stored_version(connection), shown)
    if version < SCHEMA_VERSION:
        upgrade_schema(connection, shown)
        return
    absent = [name for name, since in _ADDED_IN.items() if since <= version and name not in names]
    if absent:
        raise DataError(f"{shown!r} is not a twitchfit parameter database of layout {version} "
                        f"(no table {absent[0]!r})", field="url", value=shown)


def _check_version(version, shown: str) -> int:
    """The layout version as a number; refuse a missing, malformed or newer one."""
    try:
        number = int(version)
    except (TypeError, ValueError):
        raise DataError(f"no valid schema_version (got {short_repr(version)})",
                        field="schema_meta.schema_version",
                        value=version, file=shown) from None
    if number > SCHEMA_VERSION:
        raise DataError(f"the database has table layout {number}, newer than this twitchfit's "
                        f"{SCHEMA_VERSION}; upgrade twitchfit", field="schema_meta.schema_version",
                        value=number, file=shown)
    return number


def ensure_schema(connection, shown: str) -> None:
    """Create missing tables and the schema_meta rows, or upgrade an older layout (inside the
    caller's transaction)."""
    from ...version import __version__

    metadata.create_all(connection, checkfirst=True)
    version = _stored_version(connection)
    if version is None:
        connection.execute(insert(schema_meta), [
            {"key": "schema_version", "value": str(SCHEMA_VERSION)},
            {"key": "created_by", "value": f"twitchfit {__version__}"}])
    elif _check_version(version, shown) < SCHEMA_VERSION:
        upgrade_schema(connection, shown)


def _upgrade_1_to_2(connection) -> None:
    """Layout 1 (twitchfit 0.1) to 2: add ``fits.least_squares_seed`` and ``fits.summary_format``,
    filled from each row's stored ``summary_json`` (every row of a layout-1 database came from a
    format-1 summary)."""
    connection.execute(text("ALTER TABLE fits ADD COLUMN least_squares_seed INTEGER"))
    connection.execute(text("ALTER TABLE fits ADD COLUMN summary_format INTEGER"))
    rows = connection.execute(select(fits.c.fit_id, fits.c.summary_json)).all()
    for fit_id, summary_json in rows:
        try:
            summary = json.loads(summary_json)
        except (TypeError, ValueError):
            summary = {}
        provenance = summary.get("provenance") if isinstance(summary, dict) else None
        seed = provenance.get("least_squares_seed") if isinstance(provenance, dict) else None
        version = summary.get("format_version", 1) if isinstance(summary, dict) else 1
        connection.execute(update(fits).where(fits.c.fit_id == fit_id).values(
            least_squares_seed=(seed if isinstance(seed, int) and not isinstance(seed, bool)
                                else None),
            summary_format=version if isinstance(version, int) else 1))


def _upgrade_2_to_3(connection) -> None:
    """Layout 2 to 3: create ``trace_noise`` and fill it from each row's stored ``summary_json``
    (:func:`~twitchfit.results.database.rows.trace_noise_rows`; a summary that cannot be read, as
    in the upgrade from layout 1, gives no rows)."""
    from ..summary import parse_summary_file
    from .rows import trace_noise_rows

    trace_noise.create(connection, checkfirst=True)
    for fit_id, summary_json in connection.execute(select(fits.c.fit_id, fits.c.summary_json)):
        try:
            summary = parse_summary_file(summary_json.encode("utf-8"), "summary_json")
        except (AttributeError, DataError):
            continue
        rows = trace_noise_rows(summary)
        if rows:
            connection.execute(insert(trace_noise), [{**row, "fit_id": fit_id} for row in rows])


def _upgrade_3_to_4(connection) -> None:
    """Layout 3 to 4: add ``targets.temperature_c``, filled from each row's stored
    ``summary_json`` (:func:`~twitchfit.results.database.rows.target_temperatures`; None for a fit
    without a temperature model, or a summary that cannot be read)."""
    from .rows import target_temperatures

    if "temperature_c" not in {column["name"] for column in inspect(connection).get_columns(
            "targets")}:
        connection.execute(text("ALTER TABLE targets ADD COLUMN temperature_c FLOAT"))
    for fit_id, summary_json in connection.execute(
            select(fits.c.fit_id, fits.c.summary_json)).all():
        try:
            temperatures = target_temperatures(json.loads(summary_json))
        except (TypeError, ValueError):
            continue
        for index, temperature in enumerate(temperatures):
            connection.execute(update(targets).where(
                (targets.c.fit_id == fit_id) & (targets.c.target_index == index)).values(
                temperature_c=temperature))


def _upgrade_4_to_5(connection) -> None:
    """Layout 4 to 5: add ``targets.recording``, ``species`` and ``muscle``, and fill them and
    ``temperature_c`` from each row's stored ``summary_json``
    (:func:`~twitchfit.results.database.rows.target_conditions`; a summary that cannot be read
    leaves its rows' new columns None)."""
    from .rows import target_conditions

    present = {column["name"] for column in inspect(connection).get_columns("targets")}
    for name, kind in (("recording", "VARCHAR(64)"), ("species", "VARCHAR(255)"),
                       ("muscle", "VARCHAR(255)")):
        if name not in present:
            connection.execute(text(f"ALTER TABLE targets ADD COLUMN {name} {kind}"))
    for fit_id, summary_json in connection.execute(
            select(fits.c.fit_id, fits.c.summary_json)).all():
        try:
            conditions = target_conditions(json.loads(summary_json))
        except (TypeError, ValueError, AttributeError):
            continue
        for index, condition in enumerate(conditions):
            connection.execute(update(targets).where(
                (targets.c.fit_id == fit_id) & (targets.c.target_index == index)).values(
                **condition))


#: The upgrade from each layout to the next.
_UPGRADES = {1: _upgrade_1_to_2, 2: _upgrade_2_to_3, 3: _upgrade_3_to_4, 4: _upgrade_4_to_5}


def upgrade_schema(connection, shown: str = "database") -> int:
    """Upgrade the tables of an older layout to :data:`SCHEMA_VERSION`, keeping every row.

    Runs inside the caller's transaction (on SQLite, DDL is transactional here too), so a failure
    leaves the database as it was.

    Parameters
    ----------
    connection : sqlalchemy.engine.Connection
        In a transaction.
    shown : str
        The database URL for messages.

    Returns
    -------
    int
        The layout version before the upgrade.

    Raises
    ------
    DataError
        If the stored version is missing, malformed or newer than this twitchfit's.
    """
    start = _check_version(_stored_version(connection), shown)
    for version in range(start, SCHEMA_VERSION):
        _UPGRADES[version](connection)
    if start < SCHEMA_VERSION:
        connection.execute(update(schema_meta).where(schema_meta.c.key == "schema_version").values(
            value=str(SCHEMA_VERSION)))
    return start
