"""Figures: the paper's twitch figures, the feasibility map, and the fit figures.

Figures are built on :class:`matplotlib.figure.Figure` directly (no pyplot state, no display needed)
and written with :func:`save_figure`. Nothing here computes a result that is not also available as
numbers.
"""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from .errors import DataError
from .model.registry import get_model

PAPER_STYLE = {"P": ("tab:green", "SR permeability P"), "C": ("tab:blue", "free calcium C"),
               "F": ("tab:red", "force F")}


def check_figure_path(path, field: str = "plot") -> Path:
    """Check that ``path`` can take a figure: a file (not a folder) with a suffix matplotlib can
    write.

    Raises
    ------
    DataError
        Naming ``path`` and ``field``, with the formats matplotlib writes.
    """
    from .files import check_output_path

    path = check_output_path(path, field)
    formats = Figure().canvas.get_supported_filetypes()
    suffix = path.suffix.lower().lstrip(".")
    if suffix not in formats:
        what = (f"unknown figure format {suffix!r}" if suffix
                else "no suffix to tell the figure format")
        raise DataError(f"{what}; use one of {', '.join('.' + name for name in sorted(formats))}",
                        file=str(path), field=field, value=path.suffix)
    return path


def save_figure(figure: Figure, path, dpi: int = 120, crop: bool = True) -> Path:
    """Write ``figure`` to ``path`` (format from the suffix) atomically and return the path.

    With ``crop`` the image is cropped to what is drawn (``bbox_inches="tight"``), which draws the
    figure twice; a figure its builder has laid out (the result folder's figures: ``tight_layout``
    or the corner package's margins) is written as laid out, in one draw.
    """
    from .files import atomic_path

    path = Path(path)
    check_figure_path(path)
    with atomic_path(path) as temporary:
        figure.savefig(temporary, dpi=dpi, bbox_inches="tight" if crop else None)
    return path


def draw_normalised_states(ax, frame) -> None:
    """The paper's Fig. 4: P, C and F, each normalised to its peak, on one axis."""
    for column, (colour, label) in PAPER_STYLE.items():
        values = frame[column].to_numpy()
        peak = np.max(values)
        ax.plot(frame["t"], values / peak if peak > 0 else values, color=colour, label=label)
    ax.set_xlabel("time after stimulus (ms)")
    ax.set_ylabel("normalised to peak")
    ax.set_title("P, C and F (cf. paper Fig. 4)")
    ax.legend(frameon=False)


def draw_twitch(ax, frame, features, paper_features=None) -> None:
    """The paper's Fig. 5: the force twitch with t_c and t_1/2 marked."""
    force = frame["F"].to_numpy()
    t_c, t_half, f_peak = float(features.t_c), float(features.t_half), float(features.f_peak)
    ax.plot(frame["t"], force, color="tab:red", label="force F (exact)")
    ax.axvline(t_c, color="0.4", lw=0.8, ls="--")
    ax.axvline(t_c + t_half, color="0.4", lw=0.8, ls=":")
    ax.plot([t_c], [f_peak], "o", color="black", ms=4)
    ax.plot([t_c + t_half], [f_peak / 2], "o", color="black", ms=4)
    # Both labels sit where the curve is not: t_c right of its arrow above the peak (the curve's
    # maximum), t_1/2 to the right of the half-relaxation point, above the falling curve.
    ax.annotate("", xy=(0, 1.07 * f_peak), xytext=(t_c, 1.07 * f_peak),
                arrowprops={"arrowstyle": "<->", "color": "0.3"})
    ax.annotate(f"t_c = {t_c:.2f} ms", (t_c, 1.07 * f_peak), xytext=(6, 0),
                textcoords="offset points", ha="left", va="center", fontsize=9)
    ax.annotate("", xy=(t_c, 0.5 * f_peak), xytext=(t_c + t_half, 0.5 * f_peak),
                arrowprops={"arrowstyle": "<->", "color": "0.3"})
    ax.annotate(f"t_1/2 = {t_half:.2f} ms", (t_c + t_half, 0.5 * f_peak), xytext=(8, 6),
                textcoords="offset points", ha="left", va="bottom", fontsize=9)
    ax.set_ylim(-0.04 * f_peak, 1.25 * f_peak)
    if paper_features is not None:
        ax.text(0.98, 0.95, f"paper (ode45): t_c {paper_features['t_c']} ms, "
                f"t_1/2 {paper_features['t_half']} ms", transform=ax.transAxes, ha="right",
                va="top", fontsize=8, color="0.3")
    ax.set_xlabel("time after stimulus (ms)")
    ax.set_ylabel("force (model units)")
    ax.set_title("Isometric twitch (cf. paper Fig. 5)")


def twitch_figure(frame, features, paper_features=None) -> Figure:
    """Two panels: normalised P, C, F (Fig. 4) and the twitch with its features (Fig. 5)."""
    figure = Figure(figsize=(11, 4.2))
    left, right = figure.subplots(1, 2)
    draw_normalised_states(left, frame)
    draw_twitch(right, frame, features, paper_features)
    figure.tight_layout()
    return figure


#: Colours and markers of the feasibility map: their periods (12 and 11) are coprime, so the first
#: 132 rows and points all get a different pair; no green (the reachable region is green).
MAP_COLOURS = ("tab:blue", "tab:orange", "tab:red", "tab:purple", "tab:brown", "tab:pink",
               "tab:gray", "tab:olive", "tab:cyan", "black", "navy", "darkgoldenrod")
MAP_MARKERS = ("o", "s", "^", "v", "D", "P", "X", "h", "<", ">", "p")


def map_style(number: int) -> dict:
    """Marker and colour of the ``number``-th row or point of the feasibility map (0-based); no two
    of the first 132 are the same."""
    return {"marker": MAP_MARKERS[number % len(MAP_MARKERS)],
            "color": MAP_COLOURS[number % len(MAP_COLOURS)]}


def literature_row_label(row) -> str:
    """``Soleus, Cat, 37 °C (hatcher1985)``: muscle, species, motor-unit class (where the row is
    one), temperature and source of a Table 1 row (the source is the last part of its id)."""
    parts = [str(row[key]) for key in ("muscle", "species")
             if key in row and isinstance(row[key], str) and row[key]]
    fibre = row.get("fibre_type")
    if isinstance(fibre, str) and fibre and "%" not in fibre:
        # one motor-unit class (kernell1983's slow, FR and FF units), not a fibre-type mix
        parts.append(re.sub(r"\s*\^\w+", "", fibre).strip().lower() + " units")
    low, high = row.get("temp_min_c"), row.get("temp_max_c")
    if low is not None and np.isfinite(low):
        same = high is None or not np.isfinite(high) or high == low
        parts.append(f"{low:g} °C" if same else f"{low:g}-{high:g} °C")
    label = ", ".join(parts) if parts else str(row["id"])
    source = str(row["id"]).rsplit("_", 1)[-1] if "_" in str(row["id"]) else ""
    return f"{label} ({source})" if source and parts else label


def _log_axis_ticks(axis, labels: bool = True) -> None:
    """Ticks 1-2-5 per decade on a log axis (evenly spaced round numbers on one narrower than a
    factor 4), labelled as plain numbers (0.02, 0.05, 0.1, ...) when ``labels``, unlabelled
    otherwise. Call it after the axis limits are set."""
    from matplotlib import ticker

    low, high = sorted(axis.get_view_interval())
    if low > 0 and high / low < 4.0:
        # narrower than a 1-2-5 step could label twice (a well-determined posterior): evenly
        # spaced round numbers
        axis.set_major_locator(ticker.MaxNLocator(4))
    else:
        axis.set_major_locator(ticker.LogLocator(base=10.0, subs=(1.0, 2.0, 5.0)))
    axis.set_major_formatter(ticker.FuncFormatter(lambda x, _: f"{x:.4g}") if labels
                             else ticker.NullFormatter())
    axis.set_minor_formatter(ticker.NullFormatter())


def draw_feasibility_map(ax, table=None, points=None, label_rows=True, model=None,
                         legend: str = "outside") -> None:
    """The reachable region of a twitch model in the (t_c, t_half) plane, with literature rows.

    Every row and point gets its own marker and colour (:func:`map_style`); rows the model
    cannot reach are drawn hollow.

    Parameters
    ----------
    ax : matplotlib Axes
    table : pandas.DataFrame, optional
        Literature rows with ``t_c_ms, t_half_ms`` (optional ``t_c_sd_ms, t_half_sd_ms``),
        ``feasible`` and ``id`` (optional ``muscle``, ``species``, ``temp_min_c``,
        ``temp_max_c`` for the legend); each is drawn with its spread and numbered.
    points : list of dict, optional
        Extra points (fits, a user's twitch), each with ``t_c``, ``t_half`` (ms), ``label`` and
        optional ``marker``, ``color`` and ``landed``: the ``(t_c, t_half)`` where a fit to that
        target landed, drawn hollow in the same style and joined to the target by a dotted line.
    label_rows : bool
        Number the rows next to their points (the numbers lead their legend entries).
    model : TwitchModel, optional
        Whose reachable region to draw (its :meth:`reachable_boundary`); default the paper's
        cascade.
    legend : {"outside", "inside", "none"}
        Where the legend goes: right of the axes (never over the data), in the upper left corner
        (inside the reachable region), or nowhere.
    """
    model = get_model("biomimetic") if model is None else model
    minimum_ratio, maximum_ratio = model.reachable_boundary()
    values = []
    if table is not None and len(table):
        values += list(table["t_c_ms"]) + list(table["t_half_ms"])
    for point in points or []:
        values += [point["t_c"], point["t_half"]] + list(point.get("landed") or ())
    low = min(values + [10.0]) / 2.0
    high = max(values + [100.0]) * 2.0
    grid = np.geomspace(low, high, 200)
    if minimum_ratio is not None and minimum_ratio == maximum_ratio:  # a single ray
        ax.plot(grid, minimum_ratio * grid, color="tab:green", lw=2.0,
                label=f"reachable by the {model.short_title}: t_1/2 = {minimum_ratio:.4f} t_c "
                      "only")
    elif minimum_ratio is not None or maximum_ratio is not None:
        lower = grid * (minimum_ratio if minimum_ratio is not None else low / high / 10)
        upper = grid * (maximum_ratio if maximum_ratio is not None else high / low * 10)
        ax.fill_between(grid, lower, upper, color="tab:green", alpha=0.12,
                        label=f"reachable by the {model.short_title}")
        for ratio in (minimum_ratio, maximum_ratio):
            if ratio is not None:
                ax.plot(grid, ratio * grid, color="tab:green", lw=1.2,
                        label=f"boundary t_1/2 = {ratio:.4f} t_c ({model.boundary_description})")
    else:  # every ratio: the whole plane, with the model's own lines of constant shape
        ax.fill_between(grid, low / 10, high * 10, color="tab:green", alpha=0.12,
                        label=f"reachable by the {model.short_title} (every ratio)")
    for label, ratio in model.ratio_lines().items():
        ax.plot(grid, ratio * grid, color="tab:green", lw=0.7, ls="--")
        ax.annotate(label, (grid[-40], ratio * grid[-40]), fontsize=7, color="tab:green",
                    xytext=(2, 2), textcoords="offset points")
    ax.plot(grid, grid, color="0.6", lw=0.7, ls=":", label="t_1/2 = t_c")
    number = 0
    if table is not None and len(table):
        for number, (_, row) in enumerate(table.iterrows(), start=1):
            style = map_style(number - 1)
            feasible = bool(row["feasible"])
            xerr = row.get("t_c_sd_ms")
            yerr = row.get("t_half_sd_ms")
            label = literature_row_label(row) + ("" if feasible else ", not reachable")
            ax.errorbar([row["t_c_ms"]], [row["t_half_ms"]],
                        xerr=None if xerr is None or not np.isfinite(xerr) else [xerr],
                        yerr=None if yerr is None or not np.isfinite(yerr) else [yerr],
                        fmt=style["marker"], ms=6, color=style["color"], lw=0.8, capsize=2,
                        mfc=style["color"] if feasible else "white", mew=1.0,
                        label=f"{number}  {label}" if label_rows else label)
            if label_rows:
                ax.annotate(str(number), (row["t_c_ms"], row["t_half_ms"]), fontsize=7,
                            xytext=(4, 3), textcoords="offset points", color="0.15")
    for offset, point in enumerate(points or []):
        default = map_style(number + offset)
        marker, colour = point.get("marker", default["marker"]), point.get("color",
                                                                           default["color"])
        ax.plot([point["t_c"]], [point["t_half"]], marker, ms=11, color=colour,
                mec="white" if marker == "*" else colour, mew=0.5, label=point.get("label"),
                zorder=4)
        landed = point.get("landed")
        if landed is not None:
            ax.plot([point["t_c"], landed[0]], [point["t_half"], landed[1]], color=colour, lw=0.8,
                    ls=":", zorder=3)
            ax.plot([landed[0]], [landed[1]], marker, ms=9, color=colour, mfc="white", mew=1.2,
                    zorder=4)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlim(low, high)
    ax.set_ylim(low, high)
    _log_axis_ticks(ax.xaxis)
    _log_axis_ticks(ax.yaxis)
    ax.set_xlabel("contraction time t_c (ms)")
    ax.set_ylabel("half-relaxation time t_1/2 (ms)")
    ax.set_title(f"What the {model.short_title} can reach")
    if legend == "outside":
        handles, _ = ax.get_legend_handles_labels()
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0), frameon=False,
                  borderaxespad=0.0, ncol=2 if len(handles) > 34 else 1)
    elif legend == "inside":
        ax.legend(fontsize=7, loc="upper left", frameon=False)


def feasibility_figure(table=None, points=None, model=None) -> Figure:
    """:func:`draw_feasibility_map` with its legend (the rows by muscle, species and temperature)
    to the right of the map.

    A point with ``landed`` (where its fit ended) is drawn twice: filled at the target, hollow
    where the fit landed; the figure's note says so. ``model``: whose region (default the
    cascade's; the table's ``feasible`` column should then be that model's).
    """
    figure = Figure(figsize=(13, 8))
    ax = figure.add_axes([0.07, 0.08, 0.55, 0.86])
    draw_feasibility_map(ax, table, points, model=model)
    words = "the linear cascade" if model is None else f"the {model.short_title}"
    notes = [f"hollow Table 1 markers: not reachable by {words}"]
    if any(point.get("landed") is not None for point in points or []):
        notes.append("a fit's filled marker: its target; hollow, joined by a dotted line: where "
                     "the fit landed")
    ax.text(0.0, -0.08, "; ".join(notes), transform=ax.transAxes, fontsize=7.5, va="top",
            color="0.25")
    return figure


# -- fit figures -----------------------------------------------------------------------------------

def _labels(names, units) -> list[str]:
    return [f"{name} ({units.get(name, '')})" if units.get(name) else name for name in names]


class _CornerContourFilter:
    """Drops the corner package's "Too few points to create valid contours" log records."""

    def filter(self, record) -> bool:
        return not str(record.getMessage()).startswith("Too few points to create valid contours")


def corner_figure(posterior, least_squares_values=None, units=None, log_scale=None):
    """Corner plot of the posterior (the corner package), least-squares optimum marked.

    Parameters
    ----------
    posterior : PosteriorResult
    least_squares_values : array_like, shape (ndim,), optional
        Natural values of the optimum (red lines).
    units : dict of str to str, optional
        Unit of each parameter, for the axis labels.
    log_scale : sequence of bool, shape (ndim,), optional
        Which parameters to draw on logarithmic axes (those the fit samples in their logarithm,
        :attr:`ParameterSpec.log_scale`); their histograms have bins of equal width in ``ln x``,
        so a wide log-uniform posterior is flat rather than a spike at the lower bound.
    """
    import logging

    import corner

    flat = posterior.flat_samples()
    ndim = flat.shape[1]
    logs = [False] * ndim if log_scale is None else [bool(value) for value in log_scale]
    logs = [use and bool(np.all(flat[:, j] > 0)) for j, use in enumerate(logs)]
    figure = Figure(figsize=(2.2 * ndim + 1, 2.2 * ndim + 1))
    # corner logs "Too few points to create valid contours" on the root logger for narrow pairs;
    # the figure is complete without those contours, so only that message is dropped (and the
    # NullHandler keeps logging.warning from configuring the root logger behind the user's back)
    root = logging.getLogger()
    quiet, handler = _CornerContourFilter(), logging.NullHandler()
    root.addFilter(quiet)
    root.addHandler(handler)
    truths = None if least_squares_values is None else list(least_squares_values)
    try:
        # corner cannot mark truths on a single parameter (its 1 x 1 grid is not an array)
        corner.corner(flat, labels=_labels(posterior.names, units or {}), fig=figure,
                      truths=truths if ndim > 1 else None,
                      truth_color="tab:red", quantiles=[0.05, 0.5, 0.95], show_titles=True,
                      title_fmt=".3g", title_kwargs={"fontsize": 8}, label_kwargs={"fontsize": 8},
                      axes_scale=["log" if use else "linear" for use in logs])
    finally:
        root.removeFilter(quiet)
        root.removeHandler(handler)
    if ndim == 1 and truths is not None:
        figure.axes[0].axvline(truths[0], color="tab:red")
    grid = np.array(figure.axes).reshape(ndim, ndim)
    for i in range(ndim):
        for j in range(i + 1):
            # plain 1-2-5 numbers on log axes (corner writes 6 x 10^-2); labels only where corner
            # shows them (bottom row, first column)
            if logs[j]:
                _log_axis_ticks(grid[i, j].xaxis, labels=i == ndim - 1)
            if logs[i] and j < i:
                _log_axis_ticks(grid[i, j].yaxis, labels=j == 0)
    return figure


#: Most steps of a walker :func:`chains_figure` draws: about one per pixel of its axes.
CHAIN_POINTS = 1200


def chains_figure(posterior, units=None):
    """Trace of every walker for every parameter; burn-in shaded.

    A chain longer than :data:`CHAIN_POINTS` steps is drawn at every k-th step (k the smallest
    that keeps it under that, the last step always drawn): about one point per pixel, what the
    figure can show, at a fraction of the drawing time of every step.
    """
    chain = posterior.full_chain
    ndim = chain.shape[2]
    figure = Figure(figsize=(9, 1.8 * ndim + 0.6))
    axes = figure.subplots(ndim, 1, sharex=True, squeeze=False)[:, 0]
    stride = max(1, -(-chain.shape[0] // CHAIN_POINTS))
    steps = np.arange(chain.shape[0])[::stride]
    if steps.size and steps[-1] != chain.shape[0] - 1:
        steps = np.append(steps, chain.shape[0] - 1)
    labels = _labels(posterior.names, units or {})
    for j, ax in enumerate(axes):
        # one collection of the walkers' lines (one artist: a third less drawing time than a line
        # per walker, the same picture)
        ax.add_collection(LineCollection(
            [np.column_stack([steps, chain[steps, walker, j]]) for walker in range(chain.shape[1])],
            colors="k", alpha=0.15, linewidths=0.4))
        ax.autoscale_view()
        ax.axvspan(0, posterior.burn, color="tab:orange", alpha=0.15)
        ax.set_ylabel(labels[j], fontsize=8)
    axes[0].set_title(f"{chain.shape[1]} walkers, {chain.shape[0]} steps; burn-in {posterior.burn} "
                      f"(shaded), thin {posterior.thin}; converged: {posterior.converged}",
                      fontsize=9)
    axes[-1].set_xlabel("step")
    figure.tight_layout()
    return figure


def fit_figure(problem, prepared_traces, least_values, posterior=None, title="", n_draws=200,
               seed=0):
    """Posterior predictive twitch band (5-95 %) and median, with the targets or traces drawn on it.

    Parameters
    ----------
    problem : twitchfit.fit.problem.Problem
    prepared_traces : sequence of PreparedTrace
        For the data points of trace targets.
    least_values : ndarray, shape (ndim,)
        The least-squares optimum (drawn as a dashed line).
    posterior : PosteriorResult, optional
        Without it only the least-squares curve is drawn.
    """
    from .fit.predictive_curves import band_draws, features_grid
    from .fit.problem import TraceData

    # A features panel, then per trace its data panel and, under it, its residuals.
    ratios = ([3.0] if problem.features else []) + [3.0, 1.0] * len(problem.traces)
    ratios = ratios or [3.0]
    figure = Figure(figsize=(7.5, 1.4 * sum(ratios)))
    grid = figure.add_gridspec(len(ratios), 1, height_ratios=ratios)
    axes = [figure.add_subplot(grid[row, 0]) for row in range(len(ratios))]
    draws = band_draws(posterior, n_draws, seed)
    panel = 0
    if problem.features:
        ax = axes[panel]
        panel += 1
        best = problem.full_parameters(least_values[None, :])
        grid = features_grid(problem, least_values)
        probe = TraceData(grid, np.zeros_like(grid), 1.0)
        # Twitch times alone say nothing of the force's size: draw every twitch over its own peak
        # (F / F_peak), where the targets sit at 1 and 1/2 whatever the amplitude's posterior.
        normalise = all(target.f_peak is None for target in problem.features)
        # Targets at conditions of their own (temperatures): one twitch per target, at its own.
        probes = ([TraceData(grid, np.zeros_like(grid), 1.0, label=target.label)
                   for target in problem.features] if problem.multi_condition else [probe])
        for probe in probes:
            _draw_band(ax, problem, probe, least_values, draws, normalise=normalise)
        for target in problem.features:
            peak = 1.0 if normalise else (target.f_peak if target.f_peak is not None else float(
                np.max(problem.predicted_trace(best, probe))))
            ax.errorbar([target.t_c], [peak], xerr=[target.t_c_sd],
                        yerr=None if target.f_peak_sd is None else [target.f_peak_sd], fmt="o",
                        color="black", capsize=3,
                        label="target t_c" + ("" if normalise else " (and f_peak)"))
            ax.errorbar([target.t_c + target.t_half], [peak / 2.0], xerr=[target.t_half_sd],
                        fmt="s", color="black", capsize=3, label="target t_c + t_1/2 at half peak")
        ax.set_xlabel("time after stimulus (ms)")
        ax.set_ylabel("force / peak force (F / F_peak)" if normalise else "force (model units)")
        if normalise:
            ax.set_ylim(-0.03, 1.12)
        ax.legend(fontsize=7, frameon=False)
    for trace, ready in zip(problem.traces, prepared_traces):
        ax = axes[panel]
        panel += 1
        ax.plot(ready.time_ms, ready.signal, ".", ms=2, color="0.5",
                label="data (baseline subtracted)")
        _draw_band(ax, problem, trace, least_values, draws)
        ax.set_ylabel(f"{trace.kind} ({ready.trace.unit})")
        ax.legend(fontsize=7, frameon=False)
        below = axes[panel]
        panel += 1
        best = problem.full_parameters(np.asarray(least_values, dtype=float)[None, :])
        residual = trace.signal - problem.predicted_trace(best, trace)[0]
        below.plot(trace.time_ms, residual, ".", ms=2, color="tab:blue")
        below.axhline(0.0, color="black", lw=0.6)
        below.sharex(ax)
        below.set_xlabel("time after stimulus (ms)")
        below.set_ylabel(f"residual ({ready.trace.unit})", fontsize=8)
        below.set_title("data - least-squares model (fitted samples; residuals.png shows their "
                        "autocorrelation)", fontsize=7)
    axes[0].set_title(title, fontsize=10)
    figure.tight_layout()
    return figure


def _draw_band(ax, problem, trace, least_values, draws, normalise: bool = False) -> None:
    """Posterior predictive band and median and the least-squares curve at ``trace``'s times;
    with ``normalise`` every curve is divided by its own peak (F / F_peak, dimensionless)."""
    from .fit.predictive_curves import band_curves

    curves = band_curves(problem, trace, least_values, draws, normalise=normalise)
    best = curves["least_squares"]
    if draws is not None:
        low, median, high = curves["q05"], curves["median"], curves["q95"]
        ax.fill_between(trace.time_ms, low, high, color="tab:red", alpha=0.25,
                        label="posterior predictive 5-95 %")
        ax.plot(trace.time_ms, median, color="tab:red", lw=1.2, label="posterior median")
    ax.plot(trace.time_ms, best, color="tab:blue", lw=1.0, ls="--", label="least squares")


def internal_forces_figure(frame, lead_lag_result, constants=None) -> Figure:
    """External force F, active-state force F_A = (dF/dC) C and the dashpot force F_C = F_A - F.

    Parameters
    ----------
    frame : pandas.DataFrame
        From :func:`twitchfit.model.mechanics.internal_forces` (columns ``t, F, F_A, F_C``).
    lead_lag_result : twitchfit.model.mechanics.LeadLag
    constants : twitchfit.model.mechanics.ViscoelasticConstants, optional
        Written into the title when given.
    """
    figure = Figure(figsize=(8, 4.5))
    ax = figure.subplots()
    ax.plot(frame["t"], frame["F"], color="tab:red", label="external force F")
    ax.plot(frame["t"], frame["F_A"], color="tab:purple",
            label="active-state force F_A = (dF/dC) C")
    ax.plot(frame["t"], frame["F_C"], color="0.4", ls="--",
            label="F_C = F_A - F (active dashpot c1)")
    ax.axhline(0.0, color="0.7", lw=0.6)
    ax.axvline(lead_lag_result.force_peak_time, color="tab:red", lw=0.7, ls=":",
               label=f"F peak, t_c = {lead_lag_result.force_peak_time:.3g} ms")
    if lead_lag_result.crossing_time is not None:
        ax.axvline(lead_lag_result.crossing_time, color="0.2", lw=0.7, ls="-.",
                   label=f"F_A = F at {lead_lag_result.crossing_time:.3g} ms")
    title = ("F_A leads F during the rise" if lead_lag_result.leads_during_rise
             else "F_A does not lead F throughout the rise")
    title += ("; lags it during relaxation" if lead_lag_result.lags_during_relaxation
              else "; does not lag it throughout relaxation")
    if constants is not None:
        c2 = "inf" if not np.isfinite(constants.c2) else f"{constants.c2:.3g}"
        title += (f"\ntau3 {constants.tau3:.3g} ms, tau2* {constants.tau2_star:.3g} ms, "
                  f"c1 {constants.c1:.3g}, c12 {constants.c12:.3g}, c2 {c2}")
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("time after stimulus (ms)")
    ax.set_ylabel("force (model units)")
    ax.legend(fontsize=7, frameon=False)
    figure.tight_layout()
    return figure


def residuals_figure(problem, least_values, max_lag: int = 30) -> Figure:
    """Residuals of every trace at the least-squares optimum, against time and as autocorrelations.

    Parameters
    ----------
    problem : twitchfit.fit.problem.Problem
    least_values : array_like, shape (ndim,)
        Natural values of the varied parameters (the optimum).
    max_lag : int
        Largest lag of the autocorrelation panel (samples).

    Returns
    -------
    matplotlib.figure.Figure
        One row per trace: left, data minus model (signal units) against time (ms) and, for an
        AR(1) or AR(p) trace, the whitened residuals (innovations); right, their autocorrelations
        at lags 1..max_lag with the +-2/sqrt(n) band of white noise.
    """
    from .fit.noise import autocorrelation

    theta = np.asarray(least_values, dtype=float)[None, :]
    raw = problem.trace_residuals(theta, whitened=False)
    white = problem.trace_residuals(theta, whitened=True)
    figure = Figure(figsize=(10.0, 2.8 * max(1, len(problem.traces)) + 0.3))
    axes = figure.subplots(max(1, len(problem.traces)), 2, squeeze=False)
    for row, trace in zip(axes, problem.traces):
        e, w = raw[trace.label][0], white[trace.label][0]
        ar1 = trace.noise != "white"
        row[0].plot(trace.time_ms, e, lw=0.6, color="tab:blue", label="data - model")
        if ar1:
            row[0].plot(trace.time_ms, w, lw=0.6, color="tab:orange", alpha=0.8,
                        label="whitened (innovations)")
        row[0].axhline(0.0, color="black", lw=0.5)
        row[0].set_xlabel("time after the stimulus (ms)")
        row[0].set_ylabel(f"{trace.label} residual")
        row[0].legend(fontsize=7, loc="upper right")
        lags = max(1, min(max_lag, e.size - 1))
        k = np.arange(1, lags + 1)
        row[1].bar(k - 0.2, autocorrelation(e, lags), width=0.4, color="tab:blue",
                   label="data - model")
        if ar1:
            row[1].bar(k + 0.2, autocorrelation(w, lags), width=0.4, color="tab:orange",
                       label="whitened")
        band = 2.0 / np.sqrt(e.size)
        row[1].axhspan(-band, band, color="0.85", zorder=0, label="white noise +-2/sqrt(n)")
        row[1].axhline(0.0, color="black", lw=0.5)
        row[1].set_xlabel("lag (samples)")
        row[1].set_ylabel("autocorrelation")
        row[1].set_title(f"noise model: {trace.noise}", fontsize=9)
        row[1].legend(fontsize=7, loc="upper right")
    figure.tight_layout()
    return figure


def _panel_grid(n: int, width: float = 3.2, height: float = 2.6):
    columns = min(3, max(1, n))
    rows = int(np.ceil(n / columns))
    figure = Figure(figsize=(width * columns, height * rows + 0.4))
    axes = figure.subplots(rows, columns, squeeze=False).ravel()
    for ax in axes[n:]:
        ax.set_visible(False)
    return figure, axes[:n]


def sbc_rank_figure(summary: dict) -> Figure:
    """Rank histograms of a simulation-based calibration study, 99 % band of a uniform histogram
    shaded.

    Parameters
    ----------
    summary : dict
        :func:`twitchfit.fit.calibration.sbc_summary`.
    """
    names = list(summary["parameters"])
    figure, axes = _panel_grid(len(names))
    bins = summary["rank_bins"]
    edges = np.linspace(0, summary["rank_draws"] + 1, bins + 1)
    for ax, name in zip(axes, names):
        entry = summary["parameters"][name]
        histogram = entry["histogram"]
        low, high = histogram["band_99"]
        ax.axhspan(low, high, color="0.85", zorder=0)
        ax.axhline(histogram["expected"], color="0.5", lw=0.8, zorder=1)
        ax.bar(edges[:-1], histogram["counts"], width=np.diff(edges), align="edge",
               color="tab:blue", edgecolor="white", zorder=2)
        p_value = histogram["p_value"]
        covered = entry["coverage"]["90"]["observed"]
        ax.set_title(f"{name}: chi-square p = {p_value:.2g}\n90 % interval coverage "
                     f"{100 * covered:.0f} %" if p_value is not None and covered is not None
                     else name,
                     fontsize=8)
        ax.set_xlabel(f"rank of the truth among {summary['rank_draws']} draws", fontsize=8)
        ax.set_xlim(0, summary["rank_draws"] + 1)
        ax.set_ylabel("replicates per bin", fontsize=8)
    figure.suptitle(f"Simulation-based calibration: {summary['n_ranked']} replicates; grey: 99 % "
                    "band of a uniform histogram", fontsize=9)
    figure.tight_layout()
    return figure


def recovery_figure(summary: dict) -> Figure:
    """Posterior medians and 90 % intervals of every recovery replicate, sorted, truth as a line."""
    names = list(summary["parameters"])
    figure, axes = _panel_grid(len(names))
    replicates = [r for r in summary["replicates"] if r["posterior"] is not None]
    for ax, name in zip(axes, names):
        truth = summary["parameters"][name]["truth"]
        rows = sorted((r["posterior"][name] for r in replicates), key=lambda entry: entry["median"])
        positions = np.arange(len(rows))
        for position, entry in zip(positions, rows):
            covered = entry["q05"] <= truth <= entry["q95"]
            ax.plot([entry["q05"], entry["q95"]], [position, position],
                    color="tab:blue" if covered else "tab:red", lw=0.8)
        ax.plot([entry["median"] for entry in rows], positions, "k.", ms=2)
        ax.axvline(truth, color="k", lw=1.0)
        coverage = summary["parameters"][name]["coverage"]["90"]["observed"]
        ax.set_title(f"{name}: truth {truth:.4g}; 90 % coverage "
                     f"{'-' if coverage is None else f'{100 * coverage:.0f} %'}", fontsize=8)
        ax.set_yticks([])
        ax.xaxis.set_major_locator(MaxNLocator(4))
        ax.tick_params(axis="x", labelsize=7)
        ax.set_xlabel("posterior median and 90 % interval (red: misses)", fontsize=8)
    figure.suptitle(f"Recovery: {len(replicates)} replicates at fixed parameters", fontsize=9)
    figure.tight_layout()
    return figure


def bootstrap_figure(summary: dict) -> Figure:
    """Posterior and block-bootstrap 90 % intervals of every quantity of a bootstrap, side by side.

    One panel per quantity (:func:`twitchfit.fit.bootstrap.bootstrap_summary`): the posterior's
    interval and median (blue), the bootstrap's (orange), the least-squares value as a vertical
    line, and the ratio of the widths in the title.
    """
    quantities = summary["quantities"]
    names = list(quantities)
    figure, axes = _panel_grid(len(names), width=3.0, height=1.6)
    rows = (("posterior", "tab:blue", 1.0), ("bootstrap", "tab:orange", 0.0))
    for ax, name in zip(axes, names):
        entry = quantities[name]
        for key, colour, position in rows:
            interval = entry[key]
            if interval is None or interval["q05"] is None:
                continue
            ax.plot([interval["q05"], interval["q95"]], [position, position], color=colour, lw=3)
            ax.plot([interval["median"]], [position], "k|", ms=10)
        if entry["least_squares"] is not None:
            ax.axvline(entry["least_squares"], color="k", lw=0.8, ls=":")
        ratio = entry["width_ratio"]
        ax.set_title(f"{name}: bootstrap / posterior width "
                     f"{'-' if ratio is None else f'{ratio:.2g}'}", fontsize=8)
        ax.set_yticks([0.0, 1.0], ["bootstrap", "posterior"], fontsize=7)
        ax.set_ylim(-0.7, 1.7)
        ax.xaxis.set_major_locator(MaxNLocator(4))
        ax.tick_params(axis="x", labelsize=7)
    blocks = ", ".join(f"{b['samples']} samples ({b['ms']:.3g} ms)"
                       for b in summary["block_length"]["targets"])
    figure.suptitle(f"{summary['name']}: 90 % intervals; block bootstrap of {summary['n_used']} "
                    f"refits, block {blocks}", fontsize=9)
    figure.tight_layout()
    return figure
