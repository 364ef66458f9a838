"""The figure of a model comparison: every fit over the data, and its residuals.

Traces: per trace, the data with each fit's mean prediction (the mean of its posterior predictive
draws, :class:`.fits.ComparedFit`) above, data minus prediction below. Times-only fits: per feature
(t_c, t_half, f_peak), one panel: the target with its spread and each fit's prediction (mean of
its posterior predictive draws) with its 90 % predictive interval. Fits without a posterior are
listed in the legend as not drawn.
"""
from __future__ import annotations

from matplotlib.figure import Figure

from .ranking import ModelComparison


def _label(row) -> str:
    elpd = "" if row.elpd_loo is None else f", elpd_loo {row.elpd_loo:.1f}"
    return f"{row.rank}. {row.name} ({row.model}{elpd})"


def _feature_axis(ax, fits, rows, name, index) -> None:
    """One feature of a features target: the target with its spread, each fit's prediction with
    its 90 % predictive interval."""
    reference = next(fit for fit in fits if fit.predicted)
    feature = str(reference.coordinates[name][index])
    target = next((entry for entry in reference.summary.targets
                   if entry.get("kind") == "features"), {})
    ax.errorbar([0], [reference.observed[name][index]], yerr=target.get(f"{feature}_sd") or 0.0,
                fmt="ks", capsize=4, label="target \u00b1 spread")
    for position, (fit, row) in enumerate(zip(fits, rows), start=1):
        if name not in (fit.predicted or {}):
            continue
        mean = fit.predicted[name][index]
        low, high = fit.predicted_interval[name][0][index], fit.predicted_interval[name][1][index]
        ax.errorbar([position], [mean], yerr=[[mean - low], [high - mean]], fmt="o", capsize=3,
                    color=f"C{position - 1}", label=_label(row))
    ax.set_xticks([])
    unit = "ms" if feature in ("t_c", "t_half") else "signal units"
    ax.set_title(f"{feature} ({unit})")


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
    features = [(name, index) for name in variables if str(name).startswith("features")
                for index in range(len(drawn[0].observed[name]))]
    columns = max(1, len(traces) + len(features))
    figure = Figure(figsize=(6.4 * len(traces) + 3.2 * len(features) or 6.4,
                             6.4 if traces else 4.4))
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
    for offset, (name, index) in enumerate(features):
        ax = figure.add_subplot(grid[0, len(traces) + offset])
        _feature_axis(ax, fits, rows, name, index)
        if offset == 0:
            figure.legend(*ax.get_legend_handles_labels(), loc="upper center", fontsize=7,
                          ncol=2, bbox_to_anchor=(0.5, 0.0))
    if not variables:
        ax = figure.add_subplot(grid[0, 0])
        ax.text(0.5, 0.5, "no fit has a posterior to draw", ha="center", va="center")
        ax.set_axis_off()
    figure.suptitle(f"{len(rows)} fits of the same data, best (PSIS-LOO) first", fontsize=10)
    return figure
