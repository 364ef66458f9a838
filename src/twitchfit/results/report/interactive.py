"""The interactive part of a fit's report: the zoomable twitch (data, posterior band, residuals),
the prior-versus-posterior marginals and the pair plot of the posterior draws, and the CSV files
behind them.

The numbers come from the result folder: ``predictive.csv`` (the curves of ``fit.png``, written
with the fit, :mod:`twitchfit.fit.predictive_curves`), ``posterior.nc`` (the draws) and the
summary. :func:`write_draws_csv` writes the posterior draws as ``draws.csv`` beside the report;
:func:`section_interactive` is the section, whose figures are hidden when printing (the static
figures of the report are printed instead).
"""
from __future__ import annotations

from pathlib import Path
from urllib.parse import quote

import numpy as np

from ...errors import DataError
from ...files import atomic_path
from ...fit.predictive_curves import PREDICTIVE_FILE
from ..contents import result_member
from ..folder import POSTERIOR_FILE
from ..summary import Summary
from ..summary.file import SUMMARY_FILE
from .figures import feature_targets, marginal_curves, read_posterior_draws, varied_draws
from .freshness import REPORT_OUTPUT
from .html import escape_html
from .plotly_figures import figure_block, marginal_figure, pairs_figure, twitch_figure

#: The posterior draws as CSV, beside the report (one column per variable, one row per draw).
DRAWS_FILE = REPORT_OUTPUT
#: Draws drawn in the pair plot at most (every k-th draw; the CSV holds them all).
PAIR_DRAWS = 1000


def write_draws_csv(result_dir) -> Path | None:
    """Write ``result_dir/draws.csv`` (every posterior draw of every variable the summary lists,
    natural units) atomically; None where there is no posterior (or ``posterior.nc`` is missing
    or unreadable).

    Columns: ``draw`` (0..n-1, walkers then steps as in ``posterior.nc``), then the varied
    parameters and the derived quantities.

    Raises
    ------
    DataError
        If the summary cannot be read, ``posterior.nc`` leads outside the folder or is no NetCDF
        file (:func:`twitchfit.results.contents.result_member`), or the CSV cannot be written.
    """
    import pandas as pd

    from ..summary import read_summary

    folder = Path(result_dir)
    summary = read_summary(folder)
    posterior = summary.posterior or {}
    names = list(posterior.get("parameters") or {}) + list(posterior.get("derived") or {})
    if summary.posterior is None or not names:
        return None
    # a posterior.nc that leaves the folder or is no NetCDF file refuses the report; a missing or
    # unreadable one leaves out the CSV (the report says why its posterior figures are missing)
    if result_member(folder, POSTERIOR_FILE, "netcdf", POSTERIOR_FILE) is None:
        return None
    try:
        draws = read_posterior_draws(folder, names)
    except DataError:
        return None
    if not draws:
        return None
    frame = pd.DataFrame(draws)
    frame.insert(0, "draw", np.arange(len(frame)))
    path = folder / DRAWS_FILE
    with atomic_path(path) as temporary:
        frame.to_csv(temporary, index=False)
    return path


def read_predictive(folder: Path):
    """``predictive.csv`` of a result folder as a DataFrame, or None where it is missing.

    Raises
    ------
    DataError
        If the file is there but leads outside the result folder
        (:func:`twitchfit.results.contents.result_member`) or is not the table
        :mod:`twitchfit.fit.predictive_curves` writes.
    """
    import pandas as pd

    from ...fit.predictive_curves import COLUMNS

    path = result_member(folder, PREDICTIVE_FILE, "csv", PREDICTIVE_FILE)
    if path is None:
        return None
    try:
        frame = pd.read_csv(path)
    except (OSError, ValueError) as error:
        raise DataError(f"cannot read the predictive curves: {error}", file=str(path),
                        field=PREDICTIVE_FILE, value=None) from None
    missing = [column for column in COLUMNS if column not in frame.columns]
    if missing:
        raise DataError("not the predictive curves of a fit (no column "
                        f"{', '.join(missing)})", file=str(path), field=PREDICTIVE_FILE,
                        value=None)
    return frame


def twitch_panels(summary: Summary, frame) -> list[dict]:
    """The panels of the zoomable twitch (:func:`.plotly_figures.twitch_figure`), from the
    predictive curves ``frame``."""
    panels = []
    for name, rows in frame.groupby("panel", sort=False):
        is_trace = name != "features"
        signal = str(rows["signal"].iloc[0])
        unit = "" if rows["unit"].isna().iloc[0] else str(rows["unit"].iloc[0])
        least = rows["least_squares"].to_numpy(dtype=float)
        panel = {name_: rows[column].to_numpy(dtype=float) for name_, column in (
            ("time", "time_ms"), ("q05", "q05"), ("median", "median"), ("q95", "q95"),
            ("data", "data"), ("residual", "residual"))}
        panel.update(least_squares=least, is_trace=is_trace, name=str(name), targets=[],
                     signal_label=f"{signal} ({unit})" if unit and unit != "1" else signal)
        if not is_trace:
            normalise = signal.startswith("force / peak")
            for index, target in feature_targets(summary):
                f_peak = target.get("f_peak")
                peak = 1.0 if normalise else (float(f_peak) if f_peak is not None
                                              else float(np.nanmax(least)))
                suffix = "" if len(feature_targets(summary)) == 1 else f" (target {index})"
                panel["targets"] += [
                    {"x": target["t_c"], "y": peak, "x_sd": target.get("t_c_sd"),
                     "y_sd": None if normalise else target.get("f_peak_sd"), "symbol": "circle",
                     "name": "target t_c" + suffix},
                    {"x": target["t_c"] + target["t_half"], "y": peak / 2.0,
                     "x_sd": target.get("t_half_sd"), "y_sd": None, "symbol": "square",
                     "name": "target t_c + t_1/2 at half peak" + suffix}]
        panels.append(panel)
    return panels


def _link(folder: Path, name: str, text: str) -> str:
    return (f'<li><a class="download" href="{escape_html(quote(name))}" download>'
            f"<code>{escape_html(name)}</code></a> {text}</li>")


def section_interactive(summary: Summary, folder: Path) -> str:
    """The ``interactive`` section: zoomable twitch, marginals, pair plot and the CSV files.

    Raises
    ------
    DataError
        If ``predictive.csv`` or ``posterior.nc`` is there but unreadable in a way that names a
        broken result folder (see :func:`read_predictive`, :func:`.figures.read_posterior_draws`).
    """
    parts = ['<section id="interactive" class="interactive">', "<h2>Explore</h2>",
             '<p class="lead">Drag to zoom, double-click to reset, hover for values. These '
             "figures are not printed; the static figures below are.</p>"]
    frame = read_predictive(folder)
    if frame is None:
        parts.append(f'<p class="note">No <code>{PREDICTIVE_FILE}</code> in the result folder '
                     "(a fit written before twitchfit kept its curves): see the static twitch "
                     "figure below.</p>")
    else:
        for number, panel in enumerate(twitch_panels(summary, frame)):
            what = ("the data, the posterior predictive band (5-95 %, model curves without "
                    "noise), its median and the least-squares curve, with the residuals of the "
                    "least-squares fit below" if panel["is_trace"] else
                    "the posterior predictive band (5-95 %), its median, the least-squares "
                    "twitch and the targets with their spreads")
            parts.append(figure_block(f"twitch-{number}", twitch_figure(panel),
                                      f"Twitch, {escape_html(panel['name'])}: {what}.",
                                      height=520 if panel["is_trace"] else 420))
    draws, note = varied_draws(summary, folder, "Posterior figures")
    parts.append(note)
    if draws:
        curves = marginal_curves(summary, draws, file=str(folder / SUMMARY_FILE))
        parts.append('<div class="marginals">')
        for curve in curves:
            parts.append(figure_block(f"marginal-{curve['name']}", marginal_figure(curve),
                                      f"<b>{escape_html(curve['title_line'])}</b>: prior (green) "
                                      "and posterior (red); least squares dashed blue, "
                                      "posterior median red.", height=300))
        parts.append("</div>")
        names = [curve["name"] for curve in curves]
        step = max(1, int(np.ceil(len(draws[names[0]]) / PAIR_DRAWS))) if names else 1
        if len(names) >= 2:
            parts.append(figure_block(
                "pairs", pairs_figure(names, [draws[name][::step] for name in names],
                                      [curve["positive"] for curve in curves],
                                      [summary.data_unit(name) for name in names]),
                f"Pairs of the posterior draws (every {step}th draw, "
                f"{len(draws[names[0]][::step])} shown): box- or lasso-select in one panel to "
                "see the same draws in the others.", height=max(420, 170 * len(names))))
    downloads = []
    if frame is not None:
        downloads.append(_link(folder, PREDICTIVE_FILE, "the twitch's curves: per panel and "
                               "time (ms), the data, the least-squares curve, the posterior "
                               "5 %, 50 % and 95 % curves and the residuals"))
    if draws:  # written beside the report by write_draws_csv
        downloads.append(_link(folder, DRAWS_FILE, "every posterior draw of the varied "
                               "parameters and derived quantities (natural units)"))
    downloads.append(_link(folder, SUMMARY_FILE, "every number of this report (plain JSON)"))
    parts.append('<h3>Numbers behind the figures</h3><ul class="downloads">'
                 + "".join(downloads) + "</ul>")
    parts.append("</section>")
    return "".join(parts)
