"""Interactive figures as plotly.js figure specifications (plain ``{"data": [...], "layout":
{...}}`` dictionaries), and their place in a page.

The numbers are prepared elsewhere (:mod:`.interactive`, :mod:`.across`); the functions here only
say how to draw them. The page's script (:mod:`.javascript`) draws every ``div.plot`` from the JSON
beside it. No plotly Python object is built: the figures are plain JSON, so making them costs
next to nothing, and only plotly.js (shipped in the ``plotly`` package) is needed to draw them.
"""
from __future__ import annotations

import json
import math

import numpy as np

from ...files import json_ready
from .html import escape_html

#: Colours of series in the order they are used (plotly's default cycle).
COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
           "#7f7f7f", "#bcbd22", "#17becf")
#: Marker symbols, one per fibre type or model.
SYMBOLS = ("circle", "square", "diamond", "triangle-up", "cross", "x", "star", "triangle-down")
BAND_FILL = "rgba(214, 39, 40, 0.22)"


def figure_block(figure_id: str, figure: dict, caption: str, height: int = 420) -> str:
    """A ``<figure class="interactive">`` drawing ``figure`` (hidden when printing).

    The specification is a ``<script type="application/json">`` element (``</`` escaped, so no
    text of a summary can end it early); ``caption`` is HTML.
    """
    text = json.dumps(json_ready(figure), allow_nan=False, separators=(",", ":"))
    text = text.replace("</", "<\\/")
    identifier = escape_html(figure_id)
    return (f'<figure class="interactive" id="figure-{identifier}">'
            f'<div class="plot" id="plot-{identifier}" data-figure="data-{identifier}" '
            f'style="height:{int(height)}px"></div>'
            f'<script type="application/json" id="data-{identifier}" class="figure-data">{text}'
            f"</script><figcaption>{caption}</figcaption></figure>")


def base_layout(**layout) -> dict:
    """Layout shared by every figure: white, compact, a legend outside the axes."""
    merged = {"template": None, "paper_bgcolor": "white", "plot_bgcolor": "white",
              "margin": {"l": 60, "r": 20, "t": 30, "b": 50},
              "font": {"family": "Helvetica, Arial, sans-serif", "size": 12},
              "hovermode": "closest", "legend": {"font": {"size": 10}}}
    merged.update(layout)
    return merged


def axis(title: str, log: bool = False, **extra) -> dict:
    ticks = {"type": "log", "dtick": "D2"} if log else {"type": "linear"}
    return {"title": {"text": title}, **ticks, "showline": True, "linecolor": "#444",
            "gridcolor": "#e6e6e6", "zeroline": False, "mirror": True, **extra}


def band_traces(time, low, median, high, least, x_axis="x", y_axis="y", legend=True) -> list:
    """The posterior predictive band (5-95 %), its median and the least-squares curve."""
    traces = []
    if low is not None and np.any(np.isfinite(low)):
        traces += [
            {"type": "scatter", "x": time, "y": low, "mode": "lines", "line": {"width": 0},
             "hoverinfo": "skip", "showlegend": False, "xaxis": x_axis, "yaxis": y_axis},
            {"type": "scatter", "x": time, "y": high, "mode": "lines", "line": {"width": 0},
             "fill": "tonexty", "fillcolor": BAND_FILL, "name": "posterior predictive 5-95 %",
             "showlegend": legend, "xaxis": x_axis, "yaxis": y_axis},
            {"type": "scatter", "x": time, "y": median, "mode": "lines",
             "line": {"color": COLOURS[3], "width": 1.5}, "name": "posterior median",
             "showlegend": legend, "xaxis": x_axis, "yaxis": y_axis}]
    traces.append({"type": "scatter", "x": time, "y": least, "mode": "lines",
                   "line": {"color": COLOURS[0], "width": 1.2, "dash": "dash"},
                   "name": "least squares", "showlegend": legend, "xaxis": x_axis,
                   "yaxis": y_axis})
    return traces


#: Points from which a scatter is drawn with WebGL (faster for many, slower to start for few).
WEBGL_POINTS = 5000


def _scatter_type(values) -> str:
    return "scattergl" if len(values) > WEBGL_POINTS else "scatter"


def twitch_figure(panel: dict) -> dict:
    """One panel of the fit's twitch: band, median, least squares, the data or the targets and,
    for a trace, the residuals below on a shared (zoomable) time axis.

    Parameters
    ----------
    panel : dict
        ``time``, ``least_squares``, ``q05``, ``median``, ``q95``, ``data``, ``residual`` (arrays,
        ms and signal units), ``signal_label`` (y axis title), ``targets`` (list of
        ``{"x", "y", "x_sd", "y_sd", "name"}``) and ``is_trace``.
    """
    traces = []
    is_trace = panel["is_trace"]
    if is_trace:
        traces.append({"type": _scatter_type(panel["time"]), "x": panel["time"],
                       "y": panel["data"],
                       "mode": "markers", "marker": {"size": 3, "color": "#888"},
                       "name": "data (baseline subtracted)"})
    traces += band_traces(panel["time"], panel["q05"], panel["median"], panel["q95"],
                          panel["least_squares"])
    for target in panel["targets"]:
        traces.append({"type": "scatter", "x": [target["x"]], "y": [target["y"]],
                       "mode": "markers", "name": target["name"],
                       "marker": {"color": "black", "size": 8, "symbol": target["symbol"]},
                       "error_x": {"type": "data", "array": [target["x_sd"] or 0.0],
                                   "visible": target["x_sd"] is not None},
                       "error_y": {"type": "data", "array": [target["y_sd"] or 0.0],
                                   "visible": target["y_sd"] is not None}})
    layout = base_layout(xaxis=axis("time after stimulus (ms)", anchor="y2" if is_trace else "y"),
                         yaxis=axis(panel["signal_label"],
                                    domain=[0.32, 1.0] if is_trace else [0.0, 1.0]))
    if is_trace:
        traces.append({"type": _scatter_type(panel["time"]), "x": panel["time"],
                       "y": panel["residual"],
                       "mode": "markers", "marker": {"size": 3, "color": COLOURS[0]},
                       "name": "residual (data - least squares)", "yaxis": "y2"})
        layout["yaxis2"] = axis("residual", domain=[0.0, 0.24], anchor="x")
        layout["xaxis"]["title"] = {"text": "time after stimulus (ms)"}
    return {"data": traces, "layout": layout}


def marginal_figure(marginal: dict) -> dict:
    """Prior density and posterior histogram of one parameter (see
    :func:`.figures.marginal_curves` for the fields of ``marginal``)."""
    traces = []
    if marginal["edges"] is not None:
        edges = np.asarray(marginal["edges"])
        centres = np.sqrt(edges[:-1] * edges[1:]) if marginal["positive"] else (
            0.5 * (edges[:-1] + edges[1:]))
        traces.append({"type": "bar", "x": centres, "y": marginal["density"],
                       "width": np.diff(edges), "marker": {"color": "rgba(214, 39, 40, 0.4)"},
                       "name": "posterior draws", "hovertemplate": "%{x:.4g}: %{y:.3g}"})
    if marginal["prior_grid"] is not None:
        traces.append({"type": "scatter", "x": marginal["prior_grid"],
                       "y": marginal["prior_density"], "mode": "lines", "name": "prior",
                       "line": {"color": COLOURS[2], "width": 2}})
    shapes = []
    for value, colour, dash in ((marginal["least_squares"], COLOURS[0], "dash"),
                                (marginal["median"], COLOURS[3], "solid")):
        if value is not None:
            shapes.append({"type": "line", "xref": "x", "yref": "paper", "x0": value, "x1": value,
                           "y0": 0, "y1": 1, "line": {"color": colour, "dash": dash,
                                                       "width": 1}})
    low, high = marginal["span"]
    x_range = ([math.log10(low), math.log10(high)] if marginal["positive"] else [low, high])
    layout = base_layout(
        xaxis=axis(marginal["axis_title"], log=marginal["positive"], range=x_range),
        yaxis=axis("density per unit ln x" if marginal["positive"] else "density",
                   rangemode="tozero"),
        shapes=shapes, showlegend=False, bargap=0, margin={"l": 55, "r": 10, "t": 25, "b": 45})
    return {"data": traces, "layout": layout}


def pairs_figure(names: list, columns: list, positive: list, units: list) -> dict:
    """A scatter-plot matrix of posterior draws (``columns``: one array per name)."""
    dimensions = [{"label": f"{name} ({unit})" if unit else name, "values": values}
                  for name, values, unit in zip(names, columns, units)]
    layout = base_layout(dragmode="select", showlegend=False,
                         margin={"l": 70, "r": 20, "t": 20, "b": 70})
    for number, is_positive in enumerate(positive, start=1):
        suffix = "" if number == 1 else str(number)
        for letter in ("x", "y"):
            layout[f"{letter}axis{suffix}"] = {"type": "log" if is_positive else "linear",
                                               "showline": True, "linecolor": "#444",
                                               "gridcolor": "#eee", "tickfont": {"size": 9}}
    trace = {"type": "splom", "dimensions": dimensions, "showupperhalf": False,
             "diagonal": {"visible": False},
             "marker": {"size": 2.5, "color": "rgba(214, 39, 40, 0.35)"}}
    return {"data": [trace], "layout": layout}
