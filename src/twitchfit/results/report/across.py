"""Results across fits, for the index: one plain row per fit (the fit table and its CSV), the fits
on the interactive feasibility map, rates and twitch times against temperature by species and fibre
type, and the fits of the same data side by side.

Every name comes from the summaries: the rates are the varied parameters whose unit is ``1/ms``
(whatever the model calls them), the times the derived ``t_c`` and ``t_half``. This module
prepares numbers; :mod:`.plotly_figures` says how they are drawn.
"""
from __future__ import annotations

import hashlib
import math
from urllib.parse import quote

import numpy as np

from ..fingerprint import combined_data_sha256, target_data_items
from ..summary import Summary
from .figures import feature_targets, predicted_quantity
from .html import escape_html, format_number, get_field, is_number
from .plotly_figures import COLOURS, SYMBOLS, axis, base_layout, figure_block

#: The fit table as CSV, beside the index.
FITS_CSV = "fits.csv"
#: Unit of the rates plotted against temperature.
RATE_UNIT = "1/ms"
#: Share of fast (or slow) fibres from which a muscle counts as fast (slow).
MAJORITY = 0.75


def fibre_class(row) -> str:
    """``fast``, ``slow``, ``mixed`` or ``unspecified``: the fibre type of a literature row, from
    its ``fast_fraction`` and ``slow_fraction`` (at least :data:`MAJORITY` of one kind), or the
    motor-unit class its ``fibre_type`` names (``Slow``, ``Fast-...``)."""
    if row is None:
        return "unspecified"
    fast, slow = row.get("fast_fraction"), row.get("slow_fraction")
    fast = float(fast) if is_number(fast) and math.isfinite(float(fast)) else None
    slow = float(slow) if is_number(slow) and math.isfinite(float(slow)) else None
    fast = fast / 100.0 if fast is not None and fast > 1.0 else fast
    slow = slow / 100.0 if slow is not None and slow > 1.0 else slow
    if fast is not None and fast >= MAJORITY:
        return "fast"
    if slow is not None and slow >= MAJORITY:
        return "slow"
    if fast is not None or slow is not None:
        return "mixed"
    text = str(row.get("fibre_type") or "").strip().lower()
    if text.startswith("slow"):
        return "slow"
    if text.startswith("fast"):
        return "fast"
    return "unspecified"


def data_key(summary: Summary) -> str:
    """Which data a fit was made from, as 12 hex digits: the same for fits of the same traces and
    literature rows (:func:`twitchfit.results.fingerprint.target_data_items`) and of the same
    twitch times typed into their specs, whatever the model, priors or noise model."""
    items = [str(item) for item in target_data_items(summary.targets)]
    for target in summary.targets:
        if target.get("kind") != "trace" and target.get("literature") is None:
            items.append("features:" + ",".join(
                repr(target.get(name)) for name in ("t_c", "t_c_sd", "t_half", "t_half_sd",
                                                     "f_peak", "f_peak_sd")))
    combined = combined_data_sha256(items) or "none"
    return hashlib.sha256(combined.encode("utf-8")).hexdigest()[:12]


def _literature_row(summary: Summary, table):
    literature = summary.condition.literature or next(
        (target.get("literature") for target in summary.targets if target.get("literature")),
        None)
    if literature is None or table is None:
        return None
    matches = table[table["id"] == literature]
    return None if matches.empty else matches.iloc[0].to_dict()


def _interval(summary: Summary, group: str, name: str) -> dict:
    stats = get_field(summary, f"posterior.{group}.{name}") or {}
    values = {key: stats.get(key) for key in ("median", "q05", "q95")}
    if not is_number(values["median"]):
        least = (get_field(summary, f"least_squares.parameters.{name}.value")
                 if group == "parameters" else get_field(summary, f"least_squares_derived.{name}"))
        values = {"median": least if is_number(least) else None, "q05": None, "q95": None}
    return {key: float(value) if is_number(value) else None for key, value in values.items()}


def fit_row(summary: Summary, link: str, table=None) -> dict:
    """One fit as a plain row: what the index table shows, the CSV holds and the cross-fit
    figures draw.

    Returns
    -------
    dict
        ``name``, ``link`` (its report, relative to the index), ``title``, ``status``, ``model``,
        ``species``, ``muscle``, ``temperature_c``, ``fibre``, ``data``
        (:func:`data_key`), ``warnings`` (count), ``t_c`` and ``t_half`` predicted (posterior
        median or least squares), ``t_c_target``, ``t_half_target`` (first features target, or
        None), ``source`` of the prediction, and ``rates``: ``{name: {"median", "q05",
        "q95"}}`` for every varied parameter in ``1/ms``, ``times``: the same for ``t_c`` and
        ``t_half``.
    """
    targets = feature_targets(summary)
    t_c, source = predicted_quantity(summary, "t_c")
    t_half, _ = predicted_quantity(summary, "t_half")
    units = summary.units.get("parameters") or {}
    varied = [name for name, entry in summary.parameters.items() if entry.vary]
    return {
        "name": summary.name, "link": link, "title": summary.title, "status": summary.status,
        "model": summary.model, "species": summary.condition.species,
        "muscle": summary.condition.muscle, "temperature_c": summary.condition.temperature_c,
        "fibre": fibre_class(_literature_row(summary, table)), "data": data_key(summary),
        "warnings": len(summary.warnings), "t_c": t_c, "t_half": t_half, "source": source,
        "t_c_target": float(targets[0][1]["t_c"]) if targets else None,
        "t_half_target": float(targets[0][1]["t_half"]) if targets else None,
        "rates": {name: _interval(summary, "parameters", name) for name in varied
                  if units.get(name) == RATE_UNIT},
        "times": {name: _interval(summary, "derived", name) for name in ("t_c", "t_half")},
    }


def fits_frame(rows: list[dict]):
    """The fit table as a DataFrame (one row per fit; the rates as ``<name>_median``, ``_q05``,
    ``_q95`` columns, named by each model's own vocabulary)."""
    import pandas as pd

    records = []
    for row in rows:
        record = {key: row[key] for key in (
            "name", "title", "status", "model", "species", "muscle", "temperature_c", "fibre",
            "data", "warnings", "t_c", "t_c_target", "t_half", "t_half_target", "source")}
        for group in ("times", "rates"):
            for name, values in row[group].items():
                for key, value in values.items():
                    record[f"{name}_{key}"] = value
        records.append(record)
    return pd.DataFrame.from_records(records)


def _hover(row: dict) -> str:
    return (f"<b>{escape_html(row['title'] or row['name'])}</b><br>{escape_html(row['name'])}"
            f"<br>status {escape_html(row['status'])}, model {escape_html(row['model'])}")


def map_figure(rows: list[dict], literature, boundaries: dict) -> dict:
    """The fits on the feasibility map: the reachable regions, the rows of Table 1, each fit's
    target and where it landed (hover names the fit; ``customdata`` is ``[name, link]``).

    ``boundaries`` maps a model's short title to the smallest ``t_half / t_c`` it can reach
    (:meth:`twitchfit.model.base.TwitchModel.reachable_boundary`).
    """
    values = [value for row in rows for value in (row["t_c"], row["t_half"], row["t_c_target"],
                                                  row["t_half_target"]) if value]
    if literature is not None and len(literature):
        values += list(literature["t_c_ms"]) + list(literature["t_half_ms"])
    low, high = min(values + [10.0]) / 2.0, max(values + [100.0]) * 2.0
    traces = []
    for title, minimum_ratio in boundaries.items():
        traces.append({"type": "scatter", "x": [low, high, high, low],
                       "y": [minimum_ratio * low, minimum_ratio * high, high * 10, high * 10],
                       "fill": "toself", "fillcolor": "rgba(44, 160, 44, 0.12)",
                       "line": {"color": "rgba(44, 160, 44, 0.9)", "width": 1},
                       "name": f"reachable by the {title} (t_1/2 >= {minimum_ratio:.4f} t_c)",
                       "hoverinfo": "skip"})
    if literature is not None and len(literature):
        traces.append({"type": "scatter", "x": list(literature["t_c_ms"]),
                       "y": list(literature["t_half_ms"]), "mode": "markers",
                       "name": "Table 1 of the paper",
                       "marker": {"size": 7, "color": "#999", "symbol": [
                           "circle" if feasible else "circle-open"
                           for feasible in literature["feasible"]]},
                       "text": [f"{row['muscle']}, {row['species']}" for _, row in
                                literature.iterrows()],
                       "hovertemplate": "%{text}<br>t_c %{x:.3g} ms, t_1/2 %{y:.3g} ms"
                                        "<extra>Table 1</extra>"})
    placed = [row for row in rows if row["t_c_target"] or row["t_c"]]
    targets = [row for row in placed if row["t_c_target"] and row["t_half_target"]]
    lines_x, lines_y = [], []
    for row in targets:
        if row["t_c"] and row["t_half"]:
            lines_x += [row["t_c_target"], row["t_c"], None]
            lines_y += [row["t_half_target"], row["t_half"], None]
    if lines_x:
        traces.append({"type": "scatter", "x": lines_x, "y": lines_y, "mode": "lines",
                       "line": {"color": "#555", "dash": "dot", "width": 1},
                       "hoverinfo": "skip", "name": "target to prediction"})
    for label, chosen, x_key, y_key, symbol in (
            ("fits: target", targets, "t_c_target", "t_half_target", "star"),
            ("fits: predicted", [row for row in placed if row["t_c"] and row["t_half"]], "t_c",
             "t_half", "star-open")):
        if not chosen:
            continue
        traces.append({
            "type": "scatter", "meta": "fits", "x": [row[x_key] for row in chosen],
            "y": [row[y_key] for row in chosen], "mode": "markers", "name": label,
            "customdata": [[row["name"], row["link"]] for row in chosen],
            "text": [_hover(row) for row in chosen],
            "hovertemplate": "%{text}<br>t_c %{x:.4g} ms, t_1/2 %{y:.4g} ms<extra></extra>",
            "marker": {"size": 13, "symbol": symbol, "line": {"width": 1},
                       "color": [COLOURS[number % len(COLOURS)] for number, _ in
                                 enumerate(chosen)]},
            "selected": {"marker": {"size": 20, "color": "black"}},
            "unselected": {"marker": {"opacity": 0.35}}})
    layout = base_layout(
        xaxis=axis("contraction time t_c (ms)", log=True,
                   range=[math.log10(low), math.log10(high)]),
        yaxis=axis("half-relaxation time t_1/2 (ms)", log=True,
                   range=[math.log10(low), math.log10(high)]),
        legend={"font": {"size": 10}, "x": 0.01, "y": 0.99, "bgcolor": "rgba(255,255,255,0.7)"})
    return {"data": traces, "layout": layout}


def _species(row: dict) -> str:
    """The species as the figures group it (case ignored: "Cat" and "cat" are one)."""
    return str(row["species"] or "unspecified").strip().lower()


#: Posterior draws and temperatures behind a temperature fit's curves on the index.
CURVE_DRAWS, CURVE_TEMPERATURES = 400, 41


def temperature_curve(result_dir) -> dict | None:
    """The 5/50/95 % curves of t_c and t_half against temperature of a fit with a temperature
    model (:mod:`twitchfit.results.prediction`), with its targets; None for any other fit.

    Returns
    -------
    dict or None
        ``temperatures`` (degrees C), ``t_c`` and ``t_half``: three lists (q05, median, q95, ms)
        over them, and ``targets``: ``temperature_c``, ``t_c``, ``t_half`` (ms) of each fitted
        twitch-times target.
    """
    from ...errors import DataError
    from ..prediction import read_temperature_draws
    from ..prediction_figure import temperature_band

    try:
        draws = read_temperature_draws(result_dir)
    except DataError:  # no temperature model, or no posterior: no curve
        return None
    points = [draws.temperature.reference_c,
              *(target["temperature_c"] for target in draws.targets)]
    temperatures = np.linspace(min(points) - 2.0, max(points) + 2.0, CURVE_TEMPERATURES)
    band = temperature_band(draws, temperatures, n_draws=CURVE_DRAWS)
    return {"temperatures": temperatures.tolist(),
            **{name: band[name].tolist() for name in ("t_c", "t_half")},
            "targets": [{key: target[key] for key in ("temperature_c", "t_c", "t_half")}
                        for target in draws.targets]}


def _curve_traces(row: dict, name: str, colour: str) -> list[dict]:
    """A temperature fit's band (5-95 %), median and targets for ``t_c`` or ``t_half``."""
    curve = row["temperature_curve"]
    low, median, high = curve[name]
    label = f"{row['name']} (temperature model)"
    temperatures = curve["temperatures"]
    targets = [target for target in curve["targets"] if is_number(target[name])]
    return [
        {"type": "scatter", "mode": "lines", "x": temperatures + temperatures[::-1],
         "y": high + low[::-1], "fill": "toself", "fillcolor": "rgba(31,119,180,0.15)",
         "line": {"width": 0}, "hoverinfo": "skip", "name": f"{label}, 90 % band",
         "legendgroup": label},
        {"type": "scatter", "mode": "lines", "x": temperatures, "y": median,
         "line": {"color": colour, "width": 2}, "name": f"{label}, median",
         "legendgroup": label,
         "hovertemplate": f"{escape_html(row['name'])}<br>%{{x:.3g}} \u00b0C: %{{y:.4g}} ms"
                          "<extra></extra>"},
        {"type": "scatter", "mode": "markers", "name": f"{label}: its targets",
         "x": [target["temperature_c"] for target in targets],
         "y": [target[name] for target in targets], "legendgroup": label,
         "marker": {"size": 9, "color": "white", "line": {"color": colour, "width": 2}},
         "customdata": [[row["name"], row["link"]] for _ in targets],
         "hovertemplate": "target %{x:.3g} \u00b0C: %{y:.4g} ms<extra></extra>"}]


def temperature_figure(rows: list[dict], group: str, name: str, unit: str) -> dict:
    """One quantity (a rate, or t_c or t_half) against temperature: one series per species
    (colour) and fibre type (symbol), with the 90 % posterior intervals as error bars, and, for
    t_c and t_half, each temperature fit's predictive curve (:func:`temperature_curve`)."""
    species = sorted({_species(row) for row in rows})
    fibres = sorted({row["fibre"] for row in rows})
    traces = []
    if group == "times":
        for number, row in enumerate(row for row in rows if row.get("temperature_curve")):
            traces += _curve_traces(row, name, COLOURS[(number + 3) % len(COLOURS)])
    for row_species in species:
        for fibre in fibres:
            chosen = [row for row in rows if _species(row) == row_species
                      and row["fibre"] == fibre and is_number(row["temperature_c"])
                      and name in row[group] and row[group][name]["median"] is not None]
            if not chosen:
                continue
            stats = [row[group][name] for row in chosen]
            medians = [entry["median"] for entry in stats]
            traces.append({
                "type": "scatter", "mode": "markers", "meta": "fits",
                "name": f"{row_species}, {fibre}",
                "x": [row["temperature_c"] for row in chosen], "y": medians,
                "customdata": [[row["name"], row["link"]] for row in chosen],
                "text": [_hover(row) for row in chosen],
                "hovertemplate": "%{text}<br>%{x:.3g} \u00b0C: %{y:.4g}<extra></extra>",
                "marker": {"size": 10, "color": COLOURS[species.index(row_species) % 10],
                           "symbol": SYMBOLS[fibres.index(fibre) % len(SYMBOLS)]},
                "error_y": {"type": "data", "symmetric": False,
                            "array": [(entry["q95"] - entry["median"]) if entry["q95"] is not None
                                      else 0.0 for entry in stats],
                            "arrayminus": [(entry["median"] - entry["q05"])
                                           if entry["q05"] is not None else 0.0
                                           for entry in stats],
                            "thickness": 1}})
    layout = base_layout(title={"text": name, "font": {"size": 12}},
                         xaxis=axis("temperature (\u00b0C)"),
                         yaxis=axis(f"{name} ({unit})", log=True),
                         legend={"orientation": "h", "y": -0.25, "font": {"size": 10}},
                         margin={"l": 60, "r": 10, "t": 40, "b": 45})
    return {"data": traces, "layout": layout}


def section_temperature(rows: list[dict]) -> str:
    """Rates and twitch times against temperature, one figure per quantity."""
    with_temperature = [row for row in rows
                        if is_number(row["temperature_c"]) or row.get("temperature_curve")]
    parts = ['<section id="across-temperature" class="interactive">',
             "<h2>Rates and twitch times against temperature</h2>"]
    if not with_temperature:
        parts.append('<p class="note">No fit states a temperature '
                     "(<code>temperature_c</code> in its spec).</p></section>")
        return "".join(parts)
    rate_names = []
    for row in with_temperature:
        rate_names += [name for name in row["rates"] if name not in rate_names]
    parts.append('<p class="lead">Posterior medians with 90 % intervals (least-squares values '
                 "without a posterior), one colour per species and one symbol per fibre type "
                 "(from the literature row's fibre fractions: fast or slow where at least 75 % "
                 "are, else mixed; unspecified without a row). Rates are each model's varied "
                 "parameters in 1/ms. A fit with a temperature model adds its predictive curve "
                 "of t_c and t_half (median and 90 % band, from the posterior moved to each "
                 "temperature) with its targets as hollow circles. Click a point to open its "
                 "report.</p>"
                 '<div class="marginals">')
    for group, name, unit in ([("times", "t_c", "ms"), ("times", "t_half", "ms")]
                              + [("rates", name, RATE_UNIT) for name in rate_names]):
        parts.append(figure_block(f"temperature-{name}",
                                  temperature_figure(with_temperature, group, name, unit),
                                  f"{escape_html(name)} against temperature.", height=400))
    parts.append("</div></section>")
    return "".join(parts)


def section_comparison(rows: list[dict]) -> str:
    """The fits of the same data (:func:`data_key`) side by side: model, status, predicted and
    target times, least-squares AIC, and a figure of the predicted times per fit."""
    groups: dict[str, list[dict]] = {}
    for row in rows:
        groups.setdefault(row["data"], []).append(row)
    shared = {key: members for key, members in groups.items() if len(members) > 1}
    parts = ['<section id="model-comparison" class="interactive">',
             "<h2>Fits of the same data</h2>"]
    if not shared:
        parts.append('<p class="note">No two fits share their data (the same trace files, '
                     "literature rows or typed twitch times).</p></section>")
        return "".join(parts)
    parts.append('<p class="lead">Fits grouped by their data (same traces, literature rows or '
                 "typed twitch times), whatever their model, priors or noise model: predicted "
                 "times (posterior median and 90 % interval) beside the targets. "
                 "<code>twitchfit compare</code> ranks models by LOO; this shows what the "
                 "summaries hold.</p>")
    for key, members in sorted(shared.items()):
        header = "".join(f"<th>{text}</th>" for text in (
            "fit", "model", "status", "t_c (ms)", "t_1/2 (ms)", "target t_c, t_1/2 (ms)",
            "warnings"))
        body = []
        for row in members:
            times = [row["times"][name] for name in ("t_c", "t_half")]
            link = f'<a href="{escape_html(row["link"])}">{escape_html(row["name"])}</a>'
            cells = [f"<td>{link}</td>",
                     f"<td>{escape_html(row['model'])}</td>",
                     f"<td>{escape_html(row['status'])}</td>"]
            for entry in times:
                interval = ("" if entry["q05"] is None else
                            f" ({format_number(entry['q05'])}\u2013{format_number(entry['q95'])})")
                cells.append(f'<td class="num" data-sort="{entry["median"]}">'
                             f"{format_number(entry['median'])}{interval}</td>")
            cells.append(f'<td class="num">{format_number(row["t_c_target"])}, '
                         f"{format_number(row['t_half_target'])}</td>")
            cells.append(f'<td class="num">{row["warnings"]}</td>')
            body.append(f'<tr data-fit="{escape_html(row["name"])}">{"".join(cells)}</tr>')
        parts.append(f"<h3>Data <code>{escape_html(key)}</code>: {len(members)} fits</h3>"
                     f'<table class="sortable comparison"><thead><tr>{header}</tr></thead>'
                     f'<tbody>{"".join(body)}</tbody></table>')
        parts.append(figure_block(f"comparison-{key}", comparison_figure(members),
                                  "Predicted t_c and t_1/2 per fit (posterior median, 90 % "
                                  "interval), with the target where the fit has one (dashed).",
                                  height=320))
    parts.append("</section>")
    return "".join(parts)


def comparison_figure(members: list[dict]) -> dict:
    """Predicted t_c and t_1/2 of the fits of one data set, side by side."""
    labels = [f"{row['name']} ({row['model']})" for row in members]
    traces = []
    shapes = []
    for number, name in enumerate(("t_c", "t_half")):
        stats = [row["times"][name] for row in members]
        traces.append({
            "type": "scatter", "mode": "markers", "name": f"{name} predicted", "x": labels,
            "y": [entry["median"] for entry in stats], "meta": "fits",
            "customdata": [[row["name"], row["link"]] for row in members],
            "marker": {"size": 11, "color": COLOURS[number], "symbol": SYMBOLS[number]},
            "error_y": {"type": "data", "symmetric": False, "thickness": 1,
                        "array": [(entry["q95"] or entry["median"] or 0) - (entry["median"] or 0)
                                  for entry in stats],
                        "arrayminus": [(entry["median"] or 0) - (entry["q05"] or entry["median"]
                                                                 or 0) for entry in stats]}})
        target = members[0][f"{name}_target"]
        if target is not None:
            shapes.append({"type": "line", "xref": "paper", "x0": 0, "x1": 1, "y0": target,
                           "y1": target, "line": {"color": COLOURS[number], "dash": "dash",
                                                  "width": 1}})
    layout = base_layout(xaxis=axis("fit (model)"), yaxis=axis("time (ms)"), shapes=shapes)
    return {"data": traces, "layout": layout}


def report_link(name: str, target_file: str) -> str:
    """The link from the index to a fit's file (folder name quoted)."""
    return f"{quote(name)}/{target_file}"
