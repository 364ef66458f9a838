"""The fits a model comparison is made of: each result folder's summary and, from its
``posterior.nc``, the pointwise log-likelihood, the observed data and the mean prediction.

Fits compare only if they fit the same data: the same data items (a trace file's SHA-256, a
Table 1 row, or the values of times typed into a spec; :func:`data_key`) and, where both have a
posterior, exactly the same data points (``observed_data`` of ``posterior.nc``: the same window,
preprocessing and down-sampling). Anything else is refused with one line naming the folder.

Not for computing the comparison itself (:mod:`.ranking`) or drawing it (:mod:`.figure`).
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...errors import DataError
from ..contents import result_member
from ..fingerprint import combined_data_sha256, target_data_items
from ..folder import POSTERIOR_FILE
from ..summary import Summary, read_summary

#: The features of a features target, in the order of ``observed_data``.
FEATURES = ("t_c", "t_half", "f_peak")


@dataclass(frozen=True)
class ComparedFit:
    """One fit as the comparison needs it.

    Attributes
    ----------
    folder : Path
        The result folder.
    summary : Summary
    log_likelihood : ndarray, shape (chain, draw, n_data) or None
        The pointwise log-likelihood of every data point (natural log; the fit's noise model: for
        AR traces the conditional density of each sample given those before it), targets in the
        order of :attr:`variables`; None without a posterior.
    parameters : dict of str to ndarray, each shape (chain, draw), or None
        The varied parameters at the draws of :attr:`log_likelihood` (for the relative
        efficiency of PSIS-LOO).
    variables : tuple of str
        The ``observed_data`` variables (one per target), sorted by name.
    observed : dict of str to ndarray
        Per variable, its data points (traces: the signal; features targets: t_c, t_half[,
        f_peak] in ms and signal units).
    coordinates : dict of str to ndarray
        Per variable, the time of each sample (ms) or the feature names.
    predicted : dict of str to ndarray
        Per variable, the mean of the posterior predictive draws: the model's mean prediction (the
        simulated noise averages out over the draws).
    predicted_interval : dict of str to (ndarray, ndarray)
        Per variable, the 5 % and 95 % quantiles of the posterior predictive draws.
    """

    folder: Path
    summary: Summary
    log_likelihood: np.ndarray | None
    parameters: dict | None
    variables: tuple = ()
    observed: dict | None = None
    coordinates: dict | None = None
    predicted: dict | None = None
    predicted_interval: dict | None = None

    @property
    def label(self) -> str:
        """The folder as given (unique within a comparison)."""
        return str(self.folder)

    @property
    def n_data(self) -> int:
        """Number of data points (of the posterior's log-likelihood, or of least squares)."""
        if self.log_likelihood is not None:
            return int(self.log_likelihood.shape[-1])
        return int(self.summary.least_squares.get("n_data") or 0)


def data_key(summary: Summary) -> tuple:
    """What identifies a fit's data: per target, a trace's file SHA-256, or a features target's
    Table 1 row and values (t_c, t_half, f_peak; their spreads belong to the likelihood, not the
    data)."""
    key = []
    for target in summary.targets:
        if target.get("kind") == "trace":
            key.append(("trace", (target.get("data") or {}).get("sha256")))
        else:
            key.append(("features", target.get("literature"),
                        tuple(target.get(feature) for feature in FEATURES)))
    return tuple(key)


def data_sha256(summary: Summary) -> str | None:
    """The fit's combined data hash (:func:`twitchfit.results.fingerprint.combined_data_sha256`)."""
    return combined_data_sha256(target_data_items(summary.targets))


def _describe(key: tuple) -> str:
    parts = []
    for item in key:
        if item[0] == "trace":
            parts.append(f"trace sha256 {str(item[1])[:12]}")
        else:
            values = ", ".join(f"{name} {value:g}" for name, value in zip(FEATURES, item[2])
                               if value is not None)
            parts.append(f"Table 1 row {item[1]}" if item[1] else f"times {values}")
    return "; ".join(parts) or "no data"


def _groups(path: Path) -> dict:
    """The groups of ``posterior.nc`` the comparison reads, loaded into memory."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        import xarray as xr

        out = {}
        try:
            for group in ("log_likelihood", "observed_data", "posterior", "posterior_predictive"):
                with xr.open_dataset(str(path), engine="h5netcdf", group=group) as dataset:
                    out[group] = dataset.load()
        except (OSError, ValueError, KeyError) as error:
            raise DataError(f"cannot read its {group} group: {error}", file=str(path),
                            field=POSTERIOR_FILE, value=None) from None
    return out


def _from_posterior(folder: Path, summary: Summary, path: Path) -> ComparedFit:
    groups = _groups(path)
    log_likelihood = groups["log_likelihood"]
    variables = tuple(sorted(str(name) for name in log_likelihood.data_vars))
    if not variables:
        raise DataError("holds no pointwise log-likelihood", file=str(path),
                        field="log_likelihood", value=None)
    pointwise = np.concatenate(
        [np.asarray(log_likelihood[name].transpose("chain", "draw", ...).values, dtype=float)
         .reshape(log_likelihood.sizes["chain"], log_likelihood.sizes["draw"], -1)
         for name in variables], axis=-1)
    draws = log_likelihood["draw"].values
    posterior = groups["posterior"]
    varied = [name for name, entry in summary.parameters.items()
              if entry.vary and name in posterior.data_vars]
    parameters = {name: np.asarray(posterior[name].sel(draw=draws).transpose("chain", "draw")
                                   .values, dtype=float) for name in varied}
    observed, coordinates, predicted, interval = {}, {}, {}, {}
    for name in variables:
        data = groups["observed_data"].get(name)
        if data is None:
            raise DataError(f"has no observed data for its log-likelihood variable {name!r}",
                            file=str(path), field="observed_data", value=name)
        observed[name] = np.asarray(data.values, dtype=float).ravel()
        coordinates[name] = np.asarray(data[data.dims[0]].values).ravel()
        draws_of = groups["posterior_predictive"].get(name)
        if draws_of is not None:
            values = np.asarray(draws_of.values, dtype=float).reshape(-1, observed[name].size)
            predicted[name] = values.mean(axis=0)
            interval[name] = (np.quantile(values, 0.05, axis=0), np.quantile(values, 0.95, axis=0))
    return ComparedFit(folder, summary, pointwise, parameters, variables, observed, coordinates,
                       predicted, interval)


def load_fit(folder) -> ComparedFit:
    """Read one result folder for the comparison.

    Raises
    ------
    DataError
        If the folder is not a result folder (no readable ``summary.json``), or its
        ``posterior.nc`` cannot be read or lacks the pointwise log-likelihood.
    """
    folder = Path(folder)
    summary = read_summary(folder)
    path = result_member(folder, POSTERIOR_FILE, "netcdf", POSTERIOR_FILE)
    if path is None:
        return ComparedFit(folder, summary, None, None)
    return _from_posterior(folder, summary, path)


def check_same_data(fits) -> None:
    """Refuse fits of different data (see the module docstring).

    Raises
    ------
    DataError
        Naming the first folder whose data differ from the first fit's, and how.
    """
    first = fits[0]
    reference = data_key(first.summary)
    with_posterior = next((fit for fit in fits if fit.log_likelihood is not None), None)
    for fit in fits[1:]:
        key = data_key(fit.summary)
        if key != reference:
            raise DataError(f"fits other data than {first.label} ({_describe(key)} vs "
                            f"{_describe(reference)}); only fits of the same data compare",
                            file=fit.label, field="RESULT_DIR", value=None)
    for fit in fits:
        if fit.log_likelihood is None or fit is with_posterior:
            continue
        same = (fit.variables == with_posterior.variables and all(
            np.array_equal(fit.observed[name], with_posterior.observed[name])
            for name in fit.variables))
        if not same:
            sizes = {label: sum(values.size for values in item.observed.values())
                     for label, item in ((fit.label, fit), (with_posterior.label, with_posterior))}
            raise DataError(f"fits the same file as {with_posterior.label} but other data points "
                            f"({sizes[fit.label]} vs {sizes[with_posterior.label]}: another "
                            "window, preprocessing or down-sampling); only fits of the same data "
                            "compare", file=fit.label, field="observed_data", value=None)


def load_fits(folders) -> list[ComparedFit]:
    """:func:`load_fit` of every folder, checked to fit the same data (:func:`check_same_data`).

    Raises
    ------
    DataError
        If fewer than two folders are given, one is given twice, is not a result folder, or they
        fit different data.
    """
    folders = [Path(folder) for folder in folders]
    if len(folders) < 2:
        raise DataError("a comparison needs at least two result folders",
                        field="RESULT_DIR", value=" ".join(map(str, folders)))
    seen = {}
    for folder in folders:
        key = folder.resolve()
        if key in seen:
            raise DataError(f"is given twice (also as {seen[key]})", file=str(folder),
                            field="RESULT_DIR", value=str(folder))
        seen[key] = folder
    fits = [load_fit(folder) for folder in folders]
    check_same_data(fits)
    return fits
