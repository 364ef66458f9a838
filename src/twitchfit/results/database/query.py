"""Queries of the parameter database, as pandas DataFrames: the fits, one fit, statistics tables.

Each takes a URL, a path, or an engine from :func:`twitchfit.results.database.connect` (needed for
an in-memory ``sqlite://`` database, which lives only as long as its engine).
"""
from __future__ import annotations

import difflib

import pandas as pd
from sqlalchemy import Boolean, Float, Integer, select
from sqlalchemy.exc import SQLAlchemyError

from ...errors import DataError
from ...model.vocabulary import STATUSES
from .connect import DEFAULT_URL, Database, error_text, short_repr
from .rows import derived_order, ordered, parameter_order
from .schema import STATISTICS, check_schema, derived, fits, parameters, targets, trace_noise

#: Fit columns shown with each row of a parameters or derived table.
_FIT_COLUMNS = ("name", "species", "muscle", "temperature_c", "status")



def _dtype(column) -> str | None:
    kind = column.type
    if isinstance(kind, Boolean):
        return "boolean"
    if isinstance(kind, Integer):
        return "Int64"
    if isinstance(kind, Float):
        return "float64"
    return None


def frame_of(connection, statement) -> pd.DataFrame:
    """Run a select and return a DataFrame with dtypes from the column types (nullable ints,
    bools)."""
    columns = list(statement.selected_columns)
    rows = connection.execute(statement).all()
    frame = pd.DataFrame([tuple(row) for row in rows], columns=[c.key for c in columns],
                         dtype=object)
    for column in columns:
        dtype = _dtype(column)
        if dtype is not None:
            frame[column.key] = frame[column.key].astype(dtype)
        else:  # text: pandas' default string dtype where it has one (pandas 3), else object
            frame[column.key] = frame[column.key].infer_objects()
    return frame


def read_database(url, reader):
    with Database(url, create=False) as database:
        try:
            with database.engine.begin() as connection:
                check_schema(connection, database.shown)
                return reader(connection, database.shown)
        except SQLAlchemyError as error:
            raise DataError(f"cannot read the database {database.shown!r} ({error_text(error)})",
                            field="url",
                            value=database.shown) from None


def fit_columns(include_summary: bool):
    return [c for c in fits.c if include_summary or c.key != "summary_json"]


def _matches_text(series: pd.Series, text: str) -> pd.Series:
    wanted = str(text).casefold()
    return series.map(lambda value: isinstance(value, str)
                      and wanted in value.casefold()).astype(bool)


def _as_list(value, field: str) -> list:
    if isinstance(value, str):
        return [value]
    try:
        return list(value)
    except TypeError:
        raise DataError(f"must be text or a list of text (got {short_repr(value)})", field=field,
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
                raise DataError(f"must be one of {', '.join(STATUSES)} (got {short_repr(value)})",
                                field="status", value=value)
        keep &= frame["status"].isin(wanted)
    if model is not None:
        keep &= frame["model"].isin(_as_list(model, "model"))
    if feasible is not None:
        if not isinstance(feasible, bool):
            raise DataError(f"must be true or false (got {short_repr(feasible)})", field="feasible",
                            value=feasible)
        keep &= frame["feasible"].fillna(not feasible).astype(bool) == feasible
    if temperature_c is not None:
        temperature = frame["temperature_c"].astype(float)
        if isinstance(temperature_c, (tuple, list)):
            if len(temperature_c) != 2:
                raise DataError(f"must be a temperature or a (low, high) pair, degrees C (got "
                                f"{short_repr(temperature_c)})",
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
        frame = frame_of(connection, select(*fit_columns(False)).order_by(fits.c.name))
        return _filter_fits(frame, **filters)

    return read_database(url, reader)


def child_frame(connection, table, fit_ids=None, *, with_name: bool = True) -> pd.DataFrame:
    own = [c for c in table.c]
    columns = own[:2] + ([fits.c.name] if with_name else []) + own[2:]
    statement = select(*columns).join(fits, fits.c.fit_id == table.c.fit_id)
    if fit_ids is not None:
        statement = statement.where(table.c.fit_id.in_(list(fit_ids)))
    order = [fits.c.name] + ([table.c.target_index] if "target_index" in table.c else [])
    return frame_of(connection, statement.order_by(*order, own[0]))


def get_fit(url, name: str) -> dict:
    """One fit's rows: ``{"fit", "parameters", "derived", "targets", "trace_noise"}`` as
    DataFrames.

    ``fit`` has one row, including ``summary_json``; ``parameters`` and ``derived`` are in display
    order (the model's parameters, then the nuisance parameters; the twitch features, then the
    model's derived quantities); ``targets`` and ``trace_noise`` (one row per trace target) in spec
    order.

    Raises
    ------
    DataError
        If no fit has this name (close names are suggested), or the database cannot be read.
    """

    def reader(connection, shown):
        fit = frame_of(connection, select(*fit_columns(True)).where(fits.c.name == name))
        if fit.empty:
            known = list(connection.execute(select(fits.c.name)).scalars())
            close = difflib.get_close_matches(str(name), known, n=3)
            hint = f"; did you mean {', '.join(map(repr, close))}?" if close else (
                f"; the database has {len(known)} fits"
                + (" (twitchfit db list shows them)" if known else ""))
            raise DataError(f"no fit named {name!r}{hint}", file=shown, field="name", value=name)
        fit_id = int(fit["fit_id"].iloc[0])
        out = {"fit": fit}
        models = fit["model"].tolist()
        for table, key, order in ((parameters, "parameter", parameter_order(models)),
                                  (derived, "quantity", derived_order(models))):
            frame = child_frame(connection, table, [fit_id])
            out[table.name] = _sort_by_name_order(frame, key, order)
        out["targets"] = child_frame(connection, targets, [fit_id])
        out["trace_noise"] = child_frame(connection, trace_noise, [fit_id])
        return out

    return read_database(url, reader)


def _sort_by_name_order(frame: pd.DataFrame, key: str, order) -> pd.DataFrame:
    if frame.empty:
        return frame
    rank = {name: i for i, name in enumerate(ordered(frame[key].unique(), order))}
    sort_key = frame[key].map(rank)
    return (frame.assign(_rank=sort_key).sort_values(["name", "_rank"], kind="stable")
            .drop(columns="_rank").reset_index(drop=True))


def _statistics_table(url, table, key: str, order_of, *, statistic, wide, filters) -> pd.DataFrame:
    """Long or wide statistics of ``table``; ``order_of(model_names)`` gives the display order."""
    allowed = [c for c in STATISTICS if c in table.c]
    if statistic is None and wide:
        statistic = "median"
    if statistic is not None and statistic not in allowed:
        raise DataError(f"must be one of {', '.join(allowed)} (got {short_repr(statistic)})",
                        field="statistic", value=statistic)

    def reader(connection, _shown):
        fit_frame = _filter_fits(frame_of(connection, select(*fit_columns(False))), **filters)
        rows = child_frame(connection, table, fit_frame["fit_id"].tolist(), with_name=False)
        return fit_frame, rows

    fit_frame, rows = read_database(url, reader)
    order = order_of(fit_frame["model"].unique().tolist())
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
    names = ordered(long[key].unique(), order)
    if "vary" in long:
        long = _fixed_as_their_value(long, statistic)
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


#: Statistics that measure a spread: exactly 0 for a parameter held fixed.
_SPREADS = ("ls_stderr", "sd")


def _fixed_as_their_value(long: pd.DataFrame, statistic: str) -> pd.DataFrame:
    """``long`` with the statistic of every fixed parameter set from the value it was held at.

    A fixed parameter's posterior is a point mass at its value: its location statistics
    (``ls_value``, ``mean``, ``median``, ``q05``, ``q95``) are that value, its spreads
    (``ls_stderr``, ``sd``) 0, in fits with or without a posterior.
    """
    fixed = ~long["vary"].astype(bool)
    if not fixed.any():
        return long
    long = long.copy()
    long[statistic] = long[statistic].astype(float)
    long.loc[fixed, statistic] = 0.0 if statistic in _SPREADS else long.loc[fixed, "initial"]
    return long


def parameters_table(url=DEFAULT_URL, species=None, muscle=None, status=None, statistic=None,
                     wide=False, *, name=None, model=None, feasible=None,
                     temperature_c=None) -> pd.DataFrame:
    """Parameter statistics of many fits at once.

    ``parameters_table(db, species="cat", wide=True, statistic="median")`` gives one row per cat fit
    and one column per parameter holding its posterior median.

    Parameters
    ----------
    url : str, path, URL or Engine
    species, muscle, status, name, model, feasible, temperature_c : optional
        Filters on the fits, as in :func:`list_fits` (species and muscle: case-insensitive
        substring).
    statistic : str, optional
        One of ``ls_value``, ``ls_stderr``, ``mean``, ``sd``, ``median``, ``q05``, ``q95``. Long
        form: keep only that statistic (default: all of them). Wide form: the statistic in the cells
        (default ``median``).
    wide : bool
        False: one row per fit and parameter (columns name, species, muscle, temperature_c, status,
        parameter, unit, vary, initial, lower, upper, the statistics, n_draws, n_non_finite, prior,
        prior_dist, from_prior). True: one row per fit, one column per parameter; the units are in
        ``frame.attrs["units"]``. A fixed parameter shows the value it was held at (0 for the
        spreads ``ls_stderr`` and ``sd``), in every fit; parameters a fit lacks, and posterior
        statistics of varied parameters in fits without a posterior (infeasible), are NaN.
        ``status="ok"`` (or ``("ok", "check")``) leaves out the other fits.

    Returns
    -------
    pandas.DataFrame
        Values in each parameter's unit (the ``unit`` column; rates in 1/ms).
    """
    filters = {"name": name, "species": species, "muscle": muscle, "status": status,
               "model": model, "feasible": feasible, "temperature_c": temperature_c}
    return _statistics_table(url, parameters, "parameter", parameter_order, statistic=statistic,
                             wide=wide, filters=filters)


def derived_table(url=DEFAULT_URL, species=None, muscle=None, status=None, statistic=None,
                  wide=False, *, name=None, model=None, feasible=None,
                  temperature_c=None) -> pd.DataFrame:
    """Derived-quantity statistics (t_c, t_half in ms, f_peak, impulse, ...) of many fits at once.

    As :func:`parameters_table`, with a ``quantity`` column instead of ``parameter`` (no
    ``ls_stderr``).
    """
    filters = {"name": name, "species": species, "muscle": muscle, "status": status,
               "model": model, "feasible": feasible, "temperature_c": temperature_c}
    return _statistics_table(url, derived, "quantity", derived_order, statistic=statistic,
                             wide=wide, filters=filters)



def noise_table(url=DEFAULT_URL, species=None, muscle=None, status=None, *, noise_model=None,
                name=None, model=None, feasible=None, temperature_c=None) -> pd.DataFrame:
    """The noise model of every trace target of many fits: one row per fit and trace target.

    ``noise_table(db, noise_model="ar1")`` lists the traces fitted with AR(1) noise and their fitted
    coefficients.

    Parameters
    ----------
    url : str, path, URL or Engine
    species, muscle, status, name, model, feasible, temperature_c : optional
        Filters on the fits, as in :func:`list_fits`.
    noise_model : str or list of str, optional
        Keep only traces with this noise model (``white``, ``ar1``).

    Returns
    -------
    pandas.DataFrame
        Columns name, species, muscle, temperature_c, status, target_index, ``model`` (the noise
        model), ``requested`` (the spec's ``noise``), ``reason``, ``pre_stimulus_lag1`` (the
        pre-stimulus lag-1 autocorrelation), ``pre_stimulus_n`` (its samples), ``threshold`` (the
        ``auto`` rule's 2.5/sqrt(n)), and for AR(1) traces the fitted ``noise_ar1`` (dimensionless,
        per sample): ``ar1_ls_value``, ``ar1_mean``, ``ar1_sd``, ``ar1_median``, ``ar1_q05``,
        ``ar1_q95`` (NaN for white noise, and posterior statistics for fits without a posterior).
        Sorted by fit name and target.
    """
    filters = {"name": name, "species": species, "muscle": muscle, "status": status,
               "model": model, "feasible": feasible, "temperature_c": temperature_c}

    def reader(connection, _shown):
        fit_frame = _filter_fits(frame_of(connection, select(*fit_columns(False))), **filters)
        rows = child_frame(connection, trace_noise, fit_frame["fit_id"].tolist(),
                           with_name=False)
        return fit_frame, rows

    fit_frame, rows = read_database(url, reader)
    out = fit_frame[["fit_id", *_FIT_COLUMNS]].merge(rows, on="fit_id", how="inner")
    if noise_model is not None:
        out = out[out["model"].isin(_as_list(noise_model, "noise_model")).to_numpy()]
    out = out.sort_values(["name", "target_index"], kind="stable")
    return out.drop(columns=["fit_id", "trace_noise_id"]).reset_index(drop=True)
