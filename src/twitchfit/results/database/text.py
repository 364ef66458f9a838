"""The parameter database as text for the command line (``twitchfit export`` and
``twitchfit db``)."""
from __future__ import annotations

import pandas as pd

from .export import ExportReport
from .flat import is_missing


def _number(value, digits: int = 4) -> str:
    if is_missing(value):
        return "-"
    return f"{float(value):.{digits}g}"


def _text(value) -> str:
    return "-" if is_missing(value) else str(value)


def _table_text(header, rows, indent: str = "") -> list:
    widths = [max(len(str(cell)) for cell in column) for column in zip(header, *rows)]
    lines = []
    for row in (header, *rows):
        cells = [str(cell).ljust(width) for cell, width in zip(row, widths)]
        lines.append((indent + "  ".join(cells)).rstrip())
    return lines


def format_export_report(report: ExportReport) -> str:
    """One line per outcome of :func:`export_results` (inserted, replaced, unchanged)."""
    head = (f"{report.database}: {len(report.inserted)} inserted, {len(report.replaced)} replaced "
            f"(refit), {len(report.unchanged)} unchanged")
    lines = [head]
    for label, names in (("inserted", report.inserted), ("replaced", report.replaced),
                         ("unchanged", report.unchanged)):
        if names:
            lines.append(f"  {label}: {', '.join(names)}")
    return "\n".join(lines)


def format_fit_list(frame: pd.DataFrame) -> str:
    """The fits of :func:`list_fits` as a text table (name, species, muscle, °C, status,
    exported)."""
    if frame.empty:
        return "no fits"
    rows = []
    for fit in frame.itertuples(index=False):
        temperature = "-" if is_missing(fit.temperature_c) else f"{fit.temperature_c:g}"
        rows.append([fit.name, _text(fit.species), _text(fit.muscle), temperature, fit.status,
                     _text(fit.created_at)])
    lines = _table_text(["name", "species", "muscle", "°C", "status", "exported (UTC)"], rows)
    lines.append(f"{len(rows)} fit{'s' if len(rows) != 1 else ''}")
    return "\n".join(lines)


def format_fit(details: dict) -> str:
    """One fit from :func:`get_fit` as text: condition, provenance, parameters, derived, targets."""
    fit = details["fit"].iloc[0]
    temperature = "-" if is_missing(fit["temperature_c"]) else f"{fit['temperature_c']:g} °C"
    feasible = "feasible" if bool(fit["feasible"]) else "infeasible targets"
    lines = [f"{fit['name']}: {_text(fit['title'])}",
             f"  condition: species {_text(fit['species'])}, muscle {_text(fit['muscle'])}, "
             f"{temperature}" + ("" if is_missing(fit["literature"])
                                 else f", literature {fit['literature']}"),
             (f"  status {fit['status']} ({feasible}), model {fit['model']}, "
              f"seed {_text(fit['seed'])}, posterior draws {_text(fit['n_draws'])}"),
             f"  spec {_text(fit['spec_path'])} (sha256 {_text(fit['spec_sha256'])})",
             f"  data {_text(fit['data_sha256'])}",
             (f"  twitchfit {_text(fit['twitchfit_version'])}, exported {fit['created_at']}, "
              f"result sha256 {fit['result_hash']}"), ""]
    header = ["parameter", "unit", "least sq.", "stderr", "post. median", "90 % interval", "prior"]
    rows = []
    for row in details["parameters"].itertuples(index=False):
        interval = "-" if is_missing(row.q05) else f"[{_number(row.q05)}, {_number(row.q95)}]"
        fixed = "" if bool(row.vary) else " (fixed)"
        rows.append([row.parameter, _text(row.unit), _number(row.ls_value) + fixed,
                     _number(row.ls_stderr), _number(row.median), interval, _text(row.prior)])
    lines += _table_text(header, rows, "  ")
    if not details["derived"].empty:
        lines.append("")
        rows = []
        for row in details["derived"].itertuples(index=False):
            interval = "-" if is_missing(row.q05) else f"[{_number(row.q05)}, {_number(row.q95)}]"
            rows.append([row.quantity, _text(row.unit), _number(row.ls_value), _number(row.median),
                         interval])
        lines += _table_text(["derived", "unit", "least sq.", "post. median", "90 % interval"],
                             rows, "  ")
    noise_models = {row.target_index: row
                    for row in details.get("trace_noise", pd.DataFrame()).itertuples(index=False)}
    if not details["targets"].empty:
        lines += ["", "  targets:"]
        for row in details["targets"].itertuples(index=False):
            if row.kind == "trace":
                noise = ("noise sd fitted" if is_missing(row.sd)
                         else f"noise sd {_number(row.sd)} {_text(row.unit)}")
                lines.append(f"    [{row.target_index}] trace ({_text(row.signal)}) {row.path} "
                             f"(sha256 {row.sha256}), {noise}")
                noise_model = noise_models.get(row.target_index)
                if noise_model is not None:
                    lines.append(f"        noise model {_noise_text(noise_model)}")
            else:
                origin = "" if is_missing(row.sd_origin) else f" (sd from {row.sd_origin})"
                source = "" if is_missing(row.literature) else f", literature {row.literature}"
                lines.append(f"    [{row.target_index}] {row.quantity} = {_number(row.value)} +- "
                             f"{_number(row.sd)} {_text(row.unit)}{origin}{source}")
    return "\n".join(lines)


def _noise_text(row) -> str:
    """A ``trace_noise`` row in words: the model, the fitted AR(1) coefficient, the reason."""
    fitted = ("" if is_missing(row.ar1_median) else
              f", noise_ar1 median {_number(row.ar1_median)} [{_number(row.ar1_q05)}, "
              f"{_number(row.ar1_q95)}]")
    return f"{row.model}{fitted} ({_text(row.reason)})"
