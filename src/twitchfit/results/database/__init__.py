"""The parameter database: fit results in SQL tables, queried as pandas DataFrames, exported flat.

Result folders (``DIR/<name>/summary.json``, see :mod:`twitchfit.results.folder`) are exported into
any database SQLAlchemy can reach; a plain path (no ``://``) means SQLite at that path. The tables:

``schema_meta``
    ``key``, ``value``: ``schema_version`` (:data:`SCHEMA_VERSION`) and the twitchfit version that
    created the database. A database of an older layout (1: twitchfit 0.1; 2: without
    ``trace_noise``) is upgraded in place, keeping its rows (:func:`upgrade_schema`; the new table
    is filled from each fit's stored ``summary_json``); a newer one is refused.
``fits``
    One row per fit, ``name`` unique: the title, the condition (``muscle``, ``species``,
    ``temperature_c`` in degrees C, ``literature``), ``model``, ``status`` (``ok``,
    ``check``, ``not_converged``, ``infeasible``; free text), ``feasible``, ``converged``, the
    least-squares goodness of fit (``ls_chisqr``, ``ls_redchi``, ``ls_aic``, ``ls_bic``,
    ``ls_n_data``, ``ls_success``),
    ``n_draws`` of the posterior, provenance (``spec_path``, ``spec_sha256``, ``data_sha256``,
    ``twitchfit_version``, ``seed`` (the sampler's), ``least_squares_seed``), ``summary_format``
    (the ``format_version`` of the summary file), ``created_at`` (UTC ISO 8601 time of the export
    that wrote the row), ``result_hash`` (SHA-256 hex of the ``summary.json`` bytes) and
    ``summary_json`` (the whole summary text, so nothing is lost).
``parameters``
    One row per fit and declared parameter: ``unit``, ``vary``, the spec's ``initial``, ``lower``
    and ``upper``, the least-squares ``ls_value`` and ``ls_stderr``, the posterior ``mean``, ``sd``,
    ``median``, ``q05``, ``q95`` (5 and 95 % quantiles), ``n_draws``, ``n_non_finite``, the
    ``prior`` in words and its ``prior_dist``, and ``from_prior`` (the posterior 90 % interval is
    wider than half the prior's). A fixed parameter (``vary`` false) has its fixed value as
    ``ls_value`` and no posterior statistics. Infeasible fits have no posterior statistics at all.
``derived``
    The same statistics for derived quantities (``t_c``, ``t_half``, ``f_peak``, ``impulse`` and,
    with mechanics constants, the viscoelastic constants), with ``ls_value`` the quantity at the
    least-squares parameters.
``targets``
    One row per fitted quantity: ``target_index`` (position in the spec), ``kind`` (``features`` or
    ``trace``), ``quantity`` (``t_c``, ``t_half``, ``f_peak`` or ``trace``), ``value`` and ``sd``
    (for a trace: no value, ``sd`` the stated noise sd or none where it was fitted), ``sd_origin``,
    ``unit``, ``signal`` (traces), ``literature`` and ``source`` (literature targets), ``path`` and
    ``sha256`` of the data file (traces).
``trace_noise``
    One row per fit and trace target: ``target_index``, the noise ``model`` (``white``, ``ar1``),
    ``requested`` (the spec's ``noise``: ``white``, ``ar1``, ``auto``), ``reason`` (the choice in
    words), ``pre_stimulus_lag1`` and ``pre_stimulus_n`` (the pre-stimulus segment's lag-1
    autocorrelation and samples, at the fit's resolution), ``threshold`` (``auto``'s 2.5/sqrt(n)),
    and for an AR(1) trace the fitted ``noise_ar1`` (dimensionless, per sample): ``ar1_ls_value``,
    ``ar1_mean``, ``ar1_sd``, ``ar1_median``, ``ar1_q05``, ``ar1_q95`` (null for white noise). A
    summary of twitchfit 0.1 (no noise record) gives ``white`` with a reason saying so.

``data_sha256`` rule (:func:`twitchfit.results.summary.inputs_fingerprint`, the one definition of
"which data made this fit"). Each target contributes one item, in spec order: a trace its file's
SHA-256 hex, a literature features target ``literature:<row id>``; features typed into the spec
contribute nothing (the spec hash covers them). No items: null. One item: that item itself (so a
single trace's ``data_sha256`` is ``sha256sum`` of its file). Several: the SHA-256 hex of the items,
each followed by a newline, in order.

Export semantics (:func:`export_results`): every summary is read and checked before anything is
written, and the whole export is one transaction, so a failure leaves the database exactly as it
was. A fit whose name and ``result_hash`` are already present is left alone (``created_at`` kept);
the same name with a different hash (a refit) has its rows replaced, keeping its ``fit_id``.

Queries (:func:`list_fits`, :func:`get_fit`, :func:`parameters_table`, :func:`derived_table`,
:func:`noise_table`) take a
URL, a path, or an engine from :func:`connect` (needed for an in-memory ``sqlite://`` database,
which lives only as long as its engine). Flat copies for people without SQL: :func:`export_csv`,
:func:`export_parquet` (needs ``pip install "twitchfit[parquet]"``) and :func:`export_json`.

Modules: :mod:`.connect` (URLs and engines), :mod:`.schema` (tables, layout version, upgrades),
:mod:`.rows` (a summary as rows, display order), :mod:`.export`, :mod:`.query`, :mod:`.flat` (CSV,
Parquet, JSON) and :mod:`.text` (command-line text).
"""
from __future__ import annotations

from .connect import DEFAULT_URL, SQLITE_BUSY_TIMEOUT_S, WRITE_OPTION, connect
from .export import ExportReport, export_results
from .flat import (
    OptionalDependencyError,
    export_csv,
    export_json,
    export_parquet,
    read_tables,
    require_pyarrow,
)
from .query import derived_table, get_fit, list_fits, noise_table, parameters_table
from .rows import POSTERIOR_KEYS, data_sha256, derived_order, parameter_order
from .schema import (
    SCHEMA_VERSION,
    STATISTICS,
    TABLES,
    derived,
    fits,
    metadata,
    parameters,
    schema_meta,
    targets,
    trace_noise,
    upgrade_schema,
)
from .text import format_export_report, format_fit, format_fit_list

__all__ = [
    "DEFAULT_URL", "POSTERIOR_KEYS", "SCHEMA_VERSION", "SQLITE_BUSY_TIMEOUT_S", "STATISTICS",
    "TABLES", "WRITE_OPTION", "ExportReport", "OptionalDependencyError", "connect",
    "data_sha256", "derived", "derived_order", "derived_table", "export_csv", "export_json",
    "export_parquet", "export_results", "fits", "format_export_report", "format_fit",
    "format_fit_list", "get_fit", "list_fits", "metadata", "noise_table", "parameter_order",
    "parameters", "parameters_table", "read_tables", "require_pyarrow", "schema_meta", "targets",
    "trace_noise", "upgrade_schema",
]
