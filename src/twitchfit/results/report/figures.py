"""The figures of a fit's report: the figures written with the fit, the prior-versus-posterior
marginals drawn from ``posterior.nc``, and the feasibility map."""
from __future__ import annotations

import functools
import math
import warnings
from pathlib import Path

import numpy as np

from ...errors import DataError
from ..contents import result_member
from ..folder import POSTERIOR_FILE
from ..summary import Summary, prior_entry
from ..summary.file import SUMMARY_FILE
from .html import escape_html, figure_html, figure_png, get_field, is_number


def read_posterior_draws(result_dir, names) -> dict[str, np.ndarray]:
    """The posterior draws of ``names`` from ``posterior.nc``, flattened over walkers and steps.

    Parameters
    ----------
    result_dir : path
        A result folder.
    names : iterable of str
        Variables of the posterior group (natural units: rates 1/ms, times ms).

    Returns
    -------
    dict of str to ndarray
        One 1-d array per name found in the file (names absent from the file are left out).

    Raises
    ------
    DataError
        If ``posterior.nc`` is missing or cannot be read, leads outside the result folder or is not
        a NetCDF file (:func:`twitchfit.results.contents.result_member`).
    """
    path = result_member(result_dir, POSTERIOR_FILE, "netcdf", POSTERIOR_FILE)
    if path is None:
        raise DataError("no posterior draws (posterior.nc missing)", file=str(Path(result_dir)),
                        field=POSTERIOR_FILE, value=None)
    names = tuple(names)
    status = path.stat()
    key = (str(path), status.st_size, status.st_mtime_ns, status.st_ino, names)
    if key not in _DRAWS_READ:
        _DRAWS_READ.clear()  # one folder at a time: its report's sections and draws.csv
        _DRAWS_READ[key] = _read_draws(path, names)
    return dict(_DRAWS_READ[key])


#: The draws last read (a report reads them for its static figure, its interactive figures and
#: draws.csv): ``{(path, size, mtime, inode, names): draws}``. Callers must not modify the arrays.
_DRAWS_READ: dict = {}


def _read_draws(path: Path, names: tuple) -> dict[str, np.ndarray]:
    # only the posterior group, through xarray alone: arviz's import (about 4 s on a loaded
    # 2-core machine) and its opening of every group cost more than the report's figures
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        import xarray as xr

        try:
            with xr.open_dataset(str(path), engine="h5netcdf", group="posterior") as posterior:
                return {name: np.asarray(posterior[name].values, dtype=float).ravel()
                        for name in names if name in posterior.data_vars}
        except (OSError, ValueError, KeyError) as error:
            raise DataError(f"cannot read the posterior draws: {error}", file=str(path),
                            field=POSTERIOR_FILE, value=None) from None


# -- the prior-versus-posterior marginals ---------------------------------------------------------

def _log_ticks(ax, decades: float) -> None:
    """Readable ticks on a logarithmic x axis: decades when wide, 1-2-5 steps when narrow."""
    from matplotlib import ticker

    subs = (1.0,) if decades > 2.5 else (1.0, 2.0, 5.0)
    ax.xaxis.set_major_locator(ticker.LogLocator(base=10.0, subs=subs))
    ax.xaxis.set_major_formatter(ticker.FuncFormatter(lambda x, _: f"{x:.3g}"))
    ax.xaxis.set_minor_formatter(ticker.NullFormatter())


def _unit_of(summary, name: str) -> str:
    if isinstance(summary, Summary):
        return summary.data_unit(name)
    return (get_field(summary, f"units.parameters.{name}")
            or get_field(summary, f"parameters.{name}.unit") or "")


def marginal_curves(summary, draws: dict, file: str = "summary.json") -> list[dict]:
    """What the prior-versus-posterior figure draws, per varied parameter (prepared, not drawn).

    Positive parameters are drawn on a logarithmic axis, with both densities per unit of ``ln x``
    (the prior density times ``x``), so the areas compare; others on a linear axis.

    The arguments are those of :func:`marginals_figure`. Returns a list of dict:
        Per parameter in ``draws`` that the summary declares: ``name``, ``positive`` (log axis),
        ``edges`` and ``density`` of the posterior histogram (41 edges, natural units; None
        without finite draws), ``prior_grid`` and ``prior_density`` (600 points; None without a
        prior), ``span`` (the axis range, natural units), ``least_squares`` and ``median`` (or
        None), ``title`` (name, unit and, on a second line, the 90 % width ratio), ``title_line``
        (the same on one line), ``axis_title``.
    """
    declared = get_field(summary, "parameters") or {}
    curves = []
    for name in (name for name in draws if name in declared):
        values = draws[name][np.isfinite(draws[name])]
        parameter = declared[name]
        where = f"parameters.{name}.prior"
        entry = parameter.get("prior")
        prior = prior_entry(entry, where, file).make(where, file) if entry else None
        positive = values.size > 0 and bool(np.all(values > 0)) and (
            prior is None or prior.support[0] >= 0.0)
        transform = np.log if positive else (lambda x: np.asarray(x, dtype=float))
        inverse = np.exp if positive else (lambda u: u)
        low, high = (np.quantile(transform(values), [0.001, 0.999]) if values.size
                     else (np.nan, np.nan))
        span_low, span_high = low, high
        if prior is not None:
            prior_low, prior_high = transform(np.asarray(prior.ppf([0.005, 0.995])))
            span_low, span_high = np.nanmin([low, prior_low]), np.nanmax([high, prior_high])
        width = span_high - span_low if span_high > span_low else 1.0
        span_low, span_high = span_low - 0.05 * width, span_high + 0.05 * width
        for bound, side in ((parameter.get("min"), "low"), (parameter.get("max"), "high")):
            if bound is None or (positive and bound <= 0):
                continue
            if side == "low":
                span_low = max(span_low, float(transform(bound)))
            else:
                span_high = min(span_high, float(transform(bound)))
        curve = {"name": name, "positive": positive, "edges": None, "density": None,
                 "prior_grid": None, "prior_density": None,
                 "span": (float(inverse(span_low)), float(inverse(span_high)))}
        if values.size:
            edges = (np.linspace(low, high, 41) if high > low
                     else np.linspace(low - 0.5, low + 0.5, 41))
            density, edges = np.histogram(transform(values), bins=edges, density=True)
            curve["edges"], curve["density"] = inverse(edges), density
        if prior is not None:
            grid = inverse(np.linspace(span_low, span_high, 600))
            prior_density = np.exp(prior.log_pdf(grid))
            curve["prior_grid"] = grid
            curve["prior_density"] = prior_density * grid if positive else prior_density
        least = get_field(summary, f"least_squares.parameters.{name}.value")
        median = get_field(summary, f"posterior.parameters.{name}.median")
        curve["least_squares"] = float(least) if is_number(least) else None
        curve["median"] = float(median) if is_number(median) else None
        ratio = get_field(summary, f"prior_vs_posterior.{name}.width_ratio")
        unit = _unit_of(summary, name)
        curve["axis_title"] = f"{name} ({unit})" if unit else name
        curve["title"] = curve["axis_title"] + (
            f"\n90 % width posterior/prior = {ratio:.3g}" if is_number(ratio) else "")
        curve["title_line"] = curve["title"].replace("\n", ", ")
        curves.append(curve)
    return curves


def marginals_figure(summary, draws: dict, file: str = "summary.json"):
    """Prior density and posterior histogram of every varied parameter, one panel each.

    Positive parameters are drawn on a logarithmic axis, with both densities per unit of ``ln x``
    (the prior density times ``x``), so the areas compare; others on a linear axis
    (:func:`marginal_curves` prepares the numbers).

    Parameters
    ----------
    summary : Summary or dict
        The fit's summary (priors, bounds, least-squares values, prior-versus-posterior widths), or
        the part of its plain JSON holding them (at least ``parameters``).
    draws : dict of str to ndarray
        Posterior draws per parameter (natural units).
    file : str
        For error messages.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.figure import Figure

    curves = marginal_curves(summary, draws, file)
    columns = min(3, max(1, len(curves)))
    rows = max(1, math.ceil(len(curves) / columns))
    figure = Figure(figsize=(4.3 * columns, 3.3 * rows))
    axes = figure.subplots(rows, columns, squeeze=False).ravel()
    for ax in axes[len(curves):]:
        ax.set_visible(False)
    for ax, curve in zip(axes, curves):
        if curve["edges"] is not None:
            ax.stairs(curve["density"], curve["edges"], fill=True, color="tab:red", alpha=0.35,
                      label="posterior draws")
        if curve["prior_grid"] is not None:
            ax.plot(curve["prior_grid"], curve["prior_density"], color="tab:green", lw=2.0,
                    label="prior")
        low, high = curve["span"]
        if curve["positive"]:
            ax.set_xscale("log")
            _log_ticks(ax, math.log10(high / low))
        ax.set_xlim(low, high)
        if curve["least_squares"] is not None:
            ax.axvline(curve["least_squares"], color="tab:blue", ls="--", lw=1.0,
                       label="least squares")
        if curve["median"] is not None:
            ax.axvline(curve["median"], color="tab:red", lw=1.0, label="posterior median")
        ax.set_title(curve["title"], fontsize=9)
        ax.set_ylabel("density per unit ln x" if curve["positive"] else "density", fontsize=8)
        ax.set_ylim(bottom=0.0)
        ax.tick_params(labelsize=7)
    if curves:
        axes[0].legend(fontsize=7, frameon=False)
    figure.tight_layout()
    return figure


def predicted_quantity(summary: Summary, quantity: str):
    """Posterior median of a derived quantity, or the least-squares value without a posterior."""
    median = get_field(summary, f"posterior.derived.{quantity}.median")
    if is_number(median):
        return float(median), "posterior median"
    value = get_field(summary, f"least_squares_derived.{quantity}")
    if is_number(value):
        return float(value), "least squares"
    return None, ""


def feature_targets(summary: Summary) -> list[tuple[int, dict]]:
    return [(index, target) for index, target in enumerate(summary.targets)
            if isinstance(target, dict) and target.get("kind") != "trace"
            and is_number(target.get("t_c")) and is_number(target.get("t_half"))]


def fit_map_points(summary: Summary, name: str, **style) -> list[dict]:
    """The points of one fit on the feasibility map: each features target with ``landed`` at the
    fit's predicted (t_c, t_half), or the prediction alone for a fit without such targets.

    Parameters
    ----------
    summary : Summary
    name : str
        The legend label of the fit.
    **style
        ``marker`` and ``color``, if the map should not choose them.
    """
    t_c, source = predicted_quantity(summary, "t_c")
    t_half, _ = predicted_quantity(summary, "t_half")
    landed = ((t_c, t_half) if t_c is not None and t_half is not None and t_c > 0 and t_half > 0
              else None)
    targets = feature_targets(summary)
    points = [{"t_c": float(target["t_c"]), "t_half": float(target["t_half"]),
               "label": name if len(targets) == 1 else f"{name} (target {index})",
               "landed": landed, **style} for index, target in targets]
    if not targets and landed is not None:
        points.append({"t_c": t_c, "t_half": t_half, "label": f"{name} (predicted, {source})",
                       **style})
    return points


@functools.cache
def _shipped_literature():
    """The shipped Table 1, read once per process (every report of ``report --index`` draws it).
    Callers must not modify it."""
    from ...inputs.literature import load_literature

    return load_literature()


def feasibility_png(points: list[dict]) -> bytes:
    from ...plots import feasibility_figure

    return figure_png(feasibility_figure(table=_shipped_literature(), points=points))


def varied_draws(summary: Summary, folder: Path, what: str) -> tuple[dict, str]:
    """The posterior draws of the varied parameters (:func:`read_posterior_draws`), or None and a
    note saying why ``what`` is not drawn (HTML; empty when there are draws or no posterior).

    Raises
    ------
    DataError
        If ``posterior.nc`` leads outside the folder or is no NetCDF file (that refuses the
        report; a missing or unreadable one is a note).
    """
    posterior = summary.posterior or {}
    varied = list(posterior.get("parameters") or {})
    if summary.posterior is None or not varied:
        return None, ""
    result_member(folder, POSTERIOR_FILE, "netcdf", POSTERIOR_FILE)
    try:
        # the derived quantities too: the same read serves draws.csv
        everything = read_posterior_draws(folder, varied + list(posterior.get("derived") or {}))
        return {name: everything[name] for name in varied if name in everything}, ""
    except DataError as error:
        return None, (f"<p class=\"note\">{escape_html(what)} not drawn: "
                    f"{escape_html(error.one_line())}</p>")


def section_figures(summary: Summary, folder: Path) -> str:
    parts = ['<section id="figures">', "<h2>Figures</h2>"]
    captions = {
        "fit": "The twitch: the posterior predictive band (5&ndash;95 % of the model twitches "
               "drawn from the posterior, red) and its median, the least-squares twitch (dashed "
               "blue), and the targets (feature times with their spreads) or the data points. "
               "A fit to twitch times alone (no peak force) says nothing of the twitch's size: "
               "every twitch is drawn over its own peak (F / F_peak), where the targets sit at 1 "
               "and 1/2.",
        "corner": "Corner plot: the posterior of each varied parameter (diagonal, with its 5 %, "
                  "50 % and 95 % quantiles) and of each pair (off-diagonal); the least-squares "
                  "optimum is marked in red. Narrow ridges show combinations the data fix while "
                  "the single parameters vary.",
        "residuals": "Residuals of each trace at the least-squares optimum: against time "
                     "(left; for AR(1) noise also the whitened residuals, which the noise model "
                     "says are independent) and their autocorrelations (right) with the "
                     "&plusmn;2/&radic;n band of white noise. Bars outside the band at many lags "
                     "mean correlation the noise model does not describe.",
        "chains": "Chains: every walker of the sampler over the steps, per parameter; the shaded "
                  "start is discarded as burn-in. Well-mixed chains look like stationary noise.",
    }
    listed = get_field(summary, "files.figures") or {}
    if not isinstance(listed, dict):
        raise DataError("must be a JSON object naming the figures", file=str(folder / SUMMARY_FILE),
                        field="files.figures", value=type(listed).__name__)
    for key in ("fit", "residuals", "corner", "chains"):
        name = listed.get(key) or (f"{key}.png" if key == "fit" else None)
        if name is None:
            continue
        path = result_member(folder, name, "png", f"files.figures.{key}", in_summary=True)
        if path is None:
            parts.append(f"<p class=\"note\">Figure <code>{escape_html(name)}</code> is missing "
                         "from the result folder.</p>")
            continue
        caption = captions[key]
        if key == "fit" and summary.posterior is None:
            caption = ("The twitch of the least-squares fit (dashed blue) with the targets "
                       "(feature times with their spreads) or the data points. No posterior was "
                       "sampled, so there is no posterior band.")
        parts.append(figure_html(path.read_bytes(), f"{key} figure", caption, f"figure-{key}"))

    draws, note = varied_draws(summary, folder, "Prior-versus-posterior figure")
    parts.append(note)
    if draws is not None:
        png = figure_png(marginals_figure(summary, draws, file=str(folder / SUMMARY_FILE)))
        parts.append(figure_html(
            png, "prior versus posterior marginals",
            "Prior versus posterior, per varied parameter: the prior density (green) and a "
            "histogram of the posterior draws (red), with the least-squares value (dashed "
            "blue) and the posterior median (red line). A posterior much narrower than its "
            "prior was determined by the data; one that follows its prior was not. Positive "
            "parameters on a log axis, both densities per unit of ln x.", "figure-marginals"))

    points = fit_map_points(summary, "this fit", marker="*", color="black")
    if points:
        parts.append(figure_html(
            feasibility_png(points), "feasibility map",
            "Where this fit lies on the map of what the linear cascade can reach (green), next to "
            "the rows of the paper's Table 1 (hollow: not reachable). Black star: the fit's "
            "target; hollow star joined to it: where the fit landed (its predicted t_c and "
            "t_1/2), far from the target when the target is out of reach.", "figure-feasibility"))
    parts.append("</section>")
    return "".join(parts)


