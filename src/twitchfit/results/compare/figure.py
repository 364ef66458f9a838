"""The figure of a model comparison: every fit over the data, and its residuals.

Traces: per trace, the data with each fit's mean prediction (the mean of its posterior predictive
draws, :class:`.fits.ComparedFit`) above, data minus prediction below. Times-only fits: per feature
(t_c, t_half, f_peak), the target with its spread and each fit's prediction with its 90 %
predictive interval. Fits without a posterior are listed in the legend as not drawn.
"""
from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from .ranking import ModelComparison


def _label(row) -> str:
    elpd = "" if row.elpd_loo is None else f", elpd_loo {row.elpd_loo:.1f}"
    return f"{row.rank}. {row.name} ({row.model}{elpd})"


def _features_axis(ax, fits, rows, name) -> None:
    reference = next(fit for fit in fits if fit.predicted)
    features = [str(value) for value in reference.coordinates[name]]
    target = reference.summary.targets[0] if reference.summary.targets else {}
    for index, feature in enumerate(features):
        sd = target.get(f"{feature}_sd")
        ax.errorbar(index - 0.3, reference.observed[name][index], yerr=sd or 0.0, fmt="ks",
                    capsize=4, label="target \u00b1 spread" if index == 0 else None)
    width = 0.5 / max(1, len(fits))
    for position, (fit, row) in enumerate(zip(fits, rows)):
        if name not in fit.predicted:
            continue
        low, high = fit.predicted_interval[name]
        mean = fit.predicted[name]
        x = np.arange(len(features)) - 0.15 + position * width
        ax.errorbar(x, mean, yerr=[mean - low, high - mean], fmt="o", capsize=3,
                    color=f"C{position}", label=_label(row))
    ax.set_xticks(np.arange(len(features)), [feature for feature in features])
    ax.set_ylabel("target and predicted (ms; f_peak in signal units)")
    ax.set_title("predicted features (90 % predictive interval) vs targets")


def comparison_figure(comparison: ModelComparison, fits) -> Figure:
    """The comparison figure (see the module docstring).

    Parameters
    ----------
    comparison : ModelComparison
    fits : sequence of ComparedFit
        The same fits (any order).
    """
    by_label = {fit.label: fit for fit in fits}
    fits = [by_label[row.result] for row in comparison.rows]
    rows = list(comparison.rows)
    drawn = [fit for fit in fits if fit.predicted]
    variables = list(drawn[0].variables) if drawn else []
    traces = [name for name in variables if not str(name).startswith("features")]
    features = [name for name in variables if str(name).startswith("features")]
    columns = max(1, len(traces) + len(features))
    figure = Figure(figsize=(6.4 * columns, 6.4 if traces else 4.4))
    grid = figure.add_gridspec(2 if traces else 1, columns,
                               height_ratios=[3, 1.3] if traces else [1])
    for column, name in enumerate(traces):
        top = figure.add_subplot(grid[0, column])
        bottom = figure.add_subplot(grid[1, column], sharex=top)
        reference = drawn[0]
        time, data = reference.coordinates[name], reference.observed[name]
        top.plot(time, data, ".", color="0.6", markersize=2, label="data")
        for position, (fit, row) in enumerate(zip(fits, rows)):
            if name not in (fit.predicted or {}):
                top.plot([], [], " ", label=f"{_label(row)}: no posterior, not drawn")
                continue
            top.plot(time, fit.predicted[name], color=f"C{position}", lw=1.4, label=_label(row))
            bottom.plot(time, data - fit.predicted[name], color=f"C{position}", lw=0.8)
        bottom.axhline(0.0, color="k", lw=0.6)
        top.set_ylabel(f"{name} (signal units)")
        top.set_title(f"{name}: data and each fit's mean prediction")
        top.legend(fontsize=7, loc="upper right")
        bottom.set_ylabel("data \u2212 fit")
        bottom.set_xlabel("time from the stimulus (ms)")
    for offset, name in enumerate(features):
        ax = figure.add_subplot(grid[0, len(traces) + offset])
        _features_axis(ax, fits, rows, name)
        ax.legend(fontsize=7)
    if not variables:
        ax = figure.add_subplot(grid[0, 0])
        ax.text(0.5, 0.5, "no fit has a posterior to draw", ha="center", va="center")
        ax.set_axis_off()
    figure.suptitle(f"{len(rows)} fits of the same data, best (PSIS-LOO) first", fontsize=10)
    return figure
