"""Self-contained HTML reports of fit results, one per result folder, and an index of a results folder.

A report is built from a result folder ``DIR/<name>/`` alone: ``summary.json`` is its single source of
numbers and words, ``posterior.nc`` supplies the posterior draws for the prior-versus-posterior figure, and
the figures ``fit.png``, ``corner.png`` and ``chains.png`` written with the fit are embedded. The HTML file
needs nothing else: images are ``data:image/png;base64`` URIs, the CSS is inline, there is no script and
no external link, so it opens offline and prints to PDF (``@media print`` rules keep figures and tables
whole).

Sections, each with a stable ``id``, in this order: ``warnings`` (status badge and every warning, first),
``fitted`` (the spec, the data and their provenance, the priors), ``least-squares``, ``posterior``,
``figures``, ``diagnostics`` (convergence and identifiability) and ``provenance``.

Traceability. Numbers are shown to 4 significant digits. Every number that is also in ``summary.json`` is
written in an element carrying ``data-key`` (its dotted path in the summary, list positions as integers,
e.g. ``posterior.parameters.k3.median`` or ``targets.0.t_c``) and ``data-value`` (the full-precision value
as Python's shortest round-trip ``repr``), so that ``float(data-value)`` equals the summary's number
exactly.

Functions: :func:`render_report` / :func:`write_report` for one folder, :func:`render_index` /
:func:`write_index` for a folder of result folders, :func:`write_reports_and_index` for both (returning a
:class:`ReportsWritten`); :func:`marginals_figure` and :func:`read_posterior_draws` are the pieces of the
prior-versus-posterior figure. Files are written atomically (temporary file, then ``os.replace``). Nothing
here prints.
"""
from __future__ import annotations

import base64
import html
import io
import math
import warnings
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import quote

import numpy as np

from ..errors import DataError, TwitchfitError
from .folder import POSTERIOR_FILE, SUMMARY_FILE, find_result_dirs, read_summary, write_text_atomic

#: File name of a fit's report inside its result folder.
REPORT_FILE = "report.html"
#: File name of the index of a results folder.
INDEX_FILE = "index.html"
#: The statuses a fit can have, with the words the report shows beside the badge.
STATUS_TEXT = {
    "ok": "The fit ran to completion: least squares, then a posterior sample that met the convergence "
          "rule.",
    "infeasible": "The targets lie outside what the model can produce. The least-squares result below is "
                  "the closest twitch the model can make; no posterior was sampled.",
    "infeasible_with_posterior": "The targets lie outside what the model can produce, but within the "
                                 "tolerance of their stated spreads. The least-squares result and the "
                                 "posterior below describe the closest twitches the model can make, not "
                                 "the reported values.",
    "not_converged": "The sampler stopped at its step limit before its convergence rule was met. The "
                     "posterior numbers below are shown but are not reliable.",
}
#: The statuses a fit can end with.
STATUSES = ("ok", "infeasible", "not_converged")
#: Top-level keys a summary must have for a report.
REQUIRED_KEYS = ("name", "status", "warnings", "targets", "parameters", "least_squares")
#: Significant digits of displayed numbers.
DIGITS = 4

#: What each parameter means, in words (model of Neidhard-Doll et al. 2004).
PARAMETER_MEANING = {
    "k1": "decay rate of the SR calcium permeability P (how fast release stops)",
    "k1_star": "calcium release per unit SR permeability",
    "k2": "calcium removal rate (re-uptake and binding of free calcium C)",
    "k2_star": "force generation per unit free calcium",
    "k3": "force relaxation rate",
    "p0": "SR permeability at the stimulus",
    "amplitude": "overall force scale (stands for p0 k1* k2*)",
    "onset": "delay of the twitch after the stimulus",
    "baseline": "signal offset",
    "scale": "signal units per model force unit",
    "noise_sd": "standard deviation of the measurement noise",
}
#: Derived quantities in words.
DERIVED_MEANING = {
    "t_c": "contraction time t_c (stimulus to peak force)",
    "t_half": "half-relaxation time t_1/2 (peak to half peak)",
    "f_peak": "peak force",
    "impulse": "impulse (area under the force curve)",
    "tau3": "relaxation time constant tau3 = 1/k3",
    "tau2_star": "time constant tau2* = (dF/dC)/k2*",
    "c1": "active dashpot c1",
    "c12": "series combination c12 of the dashpots",
    "c2": "passive dashpot c2",
}
_TARGET_QUANTITIES = ("t_c", "t_half", "f_peak")
_SPREAD_ORIGIN = {"spec": "spread written in the spec", "literature": "spread from the literature table"}

_CSS = """
:root { --ok: #1b7f3b; --bad: #b3261e; --warn: #b26a00; --line: #d0d4da; --soft: #f4f6f8; }
* { box-sizing: border-box; }
body { font-family: -apple-system, "Segoe UI", Helvetica, Arial, sans-serif; font-size: 15px;
       line-height: 1.45; color: #1d2126; max-width: 1100px; margin: 0 auto; padding: 1.2em 1.6em; }
h1 { font-size: 1.55em; margin: 0.2em 0 0.3em; }
h2 { font-size: 1.25em; border-bottom: 2px solid var(--line); padding-bottom: 0.15em; margin-top: 1.8em; }
h3 { font-size: 1.05em; margin: 1.2em 0 0.4em; }
p.lead { color: #444; margin-top: 0; }
p.note, .note { color: #555; font-size: 0.92em; }
code, .mono { font-family: "DejaVu Sans Mono", Menlo, Consolas, monospace; font-size: 0.9em;
              word-break: break-all; }
table { border-collapse: collapse; margin: 0.5em 0 1em; font-size: 0.93em; }
th, td { border: 1px solid var(--line); padding: 0.25em 0.55em; vertical-align: top; text-align: left; }
th { background: var(--soft); font-weight: 600; }
td.num { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
td.missing { color: #888; }
.badge { display: inline-block; padding: 0.1em 0.6em; border-radius: 0.8em; color: #fff; font-weight: 700;
         letter-spacing: 0.03em; font-size: 0.95em; }
.badge-ok { background: var(--ok); }
.badge-infeasible { background: var(--bad); }
.badge-not_converged { background: var(--warn); }
.badge-unreadable { background: #666; }
#warnings { border: 2px solid var(--line); border-radius: 6px; padding: 0.6em 1.1em 0.8em;
            background: #fff; }
#warnings.status-ok { border-color: var(--ok); }
#warnings.status-infeasible { border-color: var(--bad); background: #fdf1f0; }
#warnings.status-not_converged { border-color: var(--warn); background: #fff7e8; }
#warnings ul.warnings li { margin: 0.25em 0; }
#warnings ul.warnings { padding-left: 1.3em; }
.verdict { font-weight: 700; padding: 0.3em 0.7em; border-radius: 4px; display: inline-block; }
.pass { background: #e3f3e7; color: var(--ok); border: 1px solid var(--ok); }
.fail { background: #fbe6e4; color: var(--bad); border: 1px solid var(--bad); }
figure { margin: 1em 0 1.6em; }
figure img { max-width: 100%; height: auto; border: 1px solid var(--line); }
figcaption { font-size: 0.9em; color: #444; margin-top: 0.3em; }
dl.facts { display: grid; grid-template-columns: max-content 1fr; gap: 0.15em 1em; margin: 0.4em 0 1em; }
dl.facts dt { font-weight: 600; }
dl.facts dd { margin: 0; }
ol.steps li, ul.targets li { margin: 0.2em 0; }
@media print {
  body { font-size: 10pt; max-width: none; padding: 0; }
  h2 { page-break-after: avoid; break-after: avoid; }
  h3 { page-break-after: avoid; break-after: avoid; }
  table, figure, dl.facts, #warnings, .verdict, .block { page-break-inside: avoid;
    break-inside: avoid; }
  figure img { max-height: 24cm; width: auto; }
  * { -webkit-print-color-adjust: exact; print-color-adjust: exact; }
  a { color: inherit; text-decoration: none; }
}
"""


# -- small helpers -------------------------------------------------------------------------------------

def _escape(text) -> str:
    return html.escape("" if text is None else str(text), quote=True)


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def format_number(value, digits: int = DIGITS) -> str:
    """A number as shown in reports: integers in full, floats to ``digits`` significant digits.

    ``None`` (a non-finite or missing value in the summary) is shown as an em dash.
    """
    if value is None:
        return "\u2014"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            return "\u2014"
        return f"{value:.{digits}g}"
    return str(value)


_MISSING = object()


def _lookup(summary: dict, key: str, default=None):
    """The value at dotted path ``key`` (list positions as integers), or ``default`` when absent."""
    node = summary
    for part in key.split("."):
        if isinstance(node, dict):
            if part not in node:
                return default
            node = node[part]
        elif isinstance(node, list):
            try:
                node = node[int(part)]
            except (ValueError, IndexError):
                return default
        else:
            return default
    return node


def _value(summary: dict, key: str, tag: str = "span", unit: str | None = None, classes: str = "") -> str:
    """An element showing the number at ``key`` with its ``data-key`` and full-precision ``data-value``.

    A key absent from the summary is shown as a dash without ``data-key``; a ``None`` value (JSON null)
    as a dash with ``data-key`` but no ``data-value``.
    """
    value = _lookup(summary, key, _MISSING)
    attributes = "" if value is _MISSING else f' data-key="{_escape(key)}"'
    value = None if value is _MISSING else value
    if _is_number(value) and math.isfinite(float(value)):
        attributes += f' data-value="{_escape(repr(value))}"'
    names = classes
    if tag == "td":
        names = ("num " + names).strip()
        if value is None:
            names += " missing"
    if names:
        attributes = f' class="{names}"' + attributes
    text = _escape(format_number(value))
    if unit and value is not None:
        text += f" {_escape(unit)}"
    return f"<{tag}{attributes}>{text}</{tag}>"


def _cell(summary: dict, key: str) -> str:
    return _value(summary, key, tag="td")


def _text_cell(text, classes: str = "") -> str:
    return f'<td class="{classes}">{_escape(text)}</td>' if classes else f"<td>{_escape(text)}</td>"


def _table(header: list[str], rows: list[str], caption: str | None = None, table_id: str = "") -> str:
    head = "".join(f"<th>{_escape(name)}</th>" for name in header)
    body = "".join(f"<tr>{row}</tr>" for row in rows)
    identifier = f' id="{_escape(table_id)}"' if table_id else ""
    cap = f"<caption class=\"note\">{_escape(caption)}</caption>" if caption else ""
    return f"<table{identifier}>{cap}<thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _badge(status: str) -> str:
    return f'<span class="badge badge-{_escape(status)}">{_escape(status)}</span>'


def _png_data_uri(data: bytes) -> str:
    return "data:image/png;base64," + base64.b64encode(data).decode("ascii")


def figure_png(figure) -> bytes:
    """Render a :class:`matplotlib.figure.Figure` to PNG bytes in memory."""
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=100, bbox_inches="tight")
    return buffer.getvalue()


def _figure_html(data: bytes, alt: str, caption: str, figure_id: str) -> str:
    return (f'<figure id="{_escape(figure_id)}"><img src="{_png_data_uri(data)}" alt="{_escape(alt)}">'
            f"<figcaption>{caption}</figcaption></figure>")


def _paragraphs(text: str) -> str:
    blocks = [" ".join(block.split()) for block in str(text).split("\n\n")]
    return "".join(f"<p>{_escape(block)}</p>" for block in blocks if block)


def _unit(summary: dict, name: str, group: str = "parameters") -> str:
    units = _lookup(summary, f"units.{group}") or {}
    if name in units:
        return units[name] or ""
    if group == "parameters":
        return _lookup(summary, f"parameters.{name}.unit") or ""
    return ""


def _weights_text(weights: dict, minimum: float = 0.1) -> str:
    terms = [f"{weight:+.2f} log {name}" for name, weight in weights.items()
             if _is_number(weight) and abs(weight) >= minimum]
    return " ".join(terms) if terms else "(no weight above 0.1)"


# -- reading a result folder ---------------------------------------------------------------------------

def _load_summary(result_dir: Path) -> dict:
    summary = read_summary(result_dir)
    summary_path = result_dir / SUMMARY_FILE
    if not isinstance(summary, dict):
        raise DataError("summary.json must hold a JSON object", file=str(summary_path),
                        field=SUMMARY_FILE, value=type(summary).__name__)
    for key in REQUIRED_KEYS:
        if key not in summary:
            raise DataError(f"summary.json has no {key!r}", file=str(summary_path), field=key, value=None)
    status = summary["status"]
    if status not in STATUSES:
        raise DataError(f"unknown status {status!r}; one of {', '.join(STATUSES)}", file=str(summary_path),
                        field="status", value=status)
    if not isinstance(summary["warnings"], list):
        raise DataError("warnings must be a list of strings", file=str(summary_path), field="warnings",
                        value=summary["warnings"])
    return summary


def _check_folder(result_dir) -> Path:
    folder = Path(result_dir)
    if not (folder / SUMMARY_FILE).is_file():
        raise DataError("not a twitchfit result folder (no summary.json)", file=str(folder),
                        field=SUMMARY_FILE, value=None)
    return folder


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
        If ``posterior.nc`` is missing or cannot be read.
    """
    path = Path(result_dir) / POSTERIOR_FILE
    if not path.is_file():
        raise DataError("no posterior draws (posterior.nc missing)", file=str(Path(result_dir)),
                        field=POSTERIOR_FILE, value=None)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        import arviz as az

        try:
            data = az.from_netcdf(str(path))
            posterior = data.posterior
            return {name: np.asarray(posterior[name].values, dtype=float).ravel()
                    for name in names if name in posterior.data_vars}
        except (OSError, ValueError, KeyError) as error:
            raise DataError(f"cannot read the posterior draws: {error}", file=str(path),
                            field=POSTERIOR_FILE, value=None) from None


# -- section: warnings ---------------------------------------------------------------------------------

def _why_infeasible(summary: dict) -> list[str]:
    reasons = []
    for entry in summary.get("feasibility") or []:
        if isinstance(entry, dict) and not entry.get("within_tolerance", entry.get("feasible", True)):
            reasons.append(f"{entry.get('target', 'target')}: {entry.get('description', '')}")
    return reasons


def _status_text(summary: dict) -> str:
    """The sentence explaining the status (an infeasible fit may or may not carry a posterior)."""
    status = summary["status"]
    if status == "infeasible" and summary.get("posterior") is not None:
        return STATUS_TEXT["infeasible_with_posterior"]
    return STATUS_TEXT[status]


def _section_warnings(summary: dict) -> str:
    status = summary["status"]
    title = summary.get("title") or summary["name"]
    parts = [f'<section id="warnings" class="status-{_escape(status)}">',
             f"<h1>{_escape(title)}</h1>",
             (f'<p class="status">Fit <code>{_escape(summary["name"])}</code> &mdash; status '
             f'<span id="status-badge">{_badge(status)}</span>. {_escape(_status_text(summary))}</p>')]
    if status == "infeasible":
        reasons = _why_infeasible(summary)
        if reasons:
            parts.append("<p><strong>Why infeasible:</strong></p><ul>"
                         + "".join(f"<li>{_escape(reason)}</li>" for reason in reasons) + "</ul>")
    items = summary["warnings"]
    parts.append(f"<h2>Warnings ({len(items)})</h2>")
    if items:
        parts.append('<ul class="warnings">' + "".join(f"<li>{_escape(item)}</li>" for item in items)
                     + "</ul>")
    else:
        parts.append("<p>No warnings.</p>")
    parts.append("</section>")
    return "".join(parts)


# -- section: what was fitted --------------------------------------------------------------------------

def _features_target_html(summary: dict, index: int, target: dict) -> str:
    base = f"targets.{index}"
    pieces = []
    for quantity in _TARGET_QUANTITIES:
        if target.get(quantity) is None:
            continue
        unit = _unit(summary, quantity, "derived") if quantity != "f_peak" else "model force units"
        text = f"{_escape(DERIVED_MEANING[quantity])} {_value(summary, f'{base}.{quantity}')}"
        if target.get(f"{quantity}_sd") is not None:
            text += f" &plusmn; {_value(summary, f'{base}.{quantity}_sd')}"
        text += f" {_escape(unit)}"
        origin = target.get(f"{quantity}_sd_origin")
        if origin:
            words = _SPREAD_ORIGIN.get(origin, f"spread from the {origin}")
            text += f" <span class=\"note\">({_escape(words)})</span>"
        pieces.append(text)
    html_text = f"<strong>Twitch features</strong> (target {index}): " + "; ".join(pieces) + "."
    if target.get("literature"):
        html_text += ("<br>Taken from Table 1 of Neidhard-Doll et al. (2004) (the literature table "
                      f"shipped with twitchfit), row <code>{_escape(target['literature'])}</code>")
        if target.get("source"):
            html_text += f": {_escape(str(target['source']).rstrip('.'))}"
        html_text += "."
    elif target.get("source"):
        html_text += f"<br>Source: {_escape(str(target['source']).rstrip('.'))}."
    else:
        html_text += " <span class=\"note\">(numbers written in the spec; no literature row given)</span>"
    return html_text


def _step_html(summary: dict, key: str, step: dict) -> str:
    """One preprocessing step of a trace in words, numbers traceable."""
    kind = step.get("step")

    def value(name, unit=None):
        return _value(summary, f"{key}.{name}", unit=unit)

    if kind == "stimulus":
        origin = step.get("from")
        text = f"Time zero set at the stimulus, at {value('time_ms', 'ms')} on the record's clock"
        if origin:
            text += f" (taken from the {_escape(origin)})"
        if step.get("file_time_ms") is not None:
            text += f"; the file itself marks the stimulus at {value('file_time_ms', 'ms')}"
        return text + "."
    if kind == "baseline":
        if step.get("method") == "pre-stimulus mean":
            return (f"Baseline subtracted: the mean of the {value('n_samples')} samples before the stimulus "
                    f"({_value(summary, f'{key}.segment_ms.0')} to "
                    f"{_value(summary, f'{key}.segment_ms.1', unit='ms')}), "
                    f"{value('value')} (their standard deviation {value('sd')} is the noise estimate).")
        return "No baseline subtracted."
    if kind == "window":
        return (f"Kept the samples from {value('start_ms')} to {value('end_ms', 'ms')} after the stimulus "
                f"({value('n_samples')} samples).")
    if kind == "downsample":
        text = (f"Averaged blocks of {value('factor')} consecutive samples ({_escape(step.get('method', ''))}"
                f"), leaving {value('n_samples')} samples")
        if step.get("dropped_samples"):
            text += f"; {value('dropped_samples')} left-over samples at the end were dropped"
        return text + "."
    if kind == "fit_samples":
        return (f"Fitted the {value('n_samples')} samples at or after the stimulus "
                f"({_escape(step.get('rule', ''))}).")
    described = ", ".join(f"{_escape(name)} = {_escape(step[name])}" for name in step if name != "step")
    return f"{_escape(kind)}: {described}."


def _trace_target_html(summary: dict, index: int, target: dict) -> str:
    base = f"targets.{index}"
    data = target.get("data") or {}
    signal = target.get("signal", "signal")
    text = (f"<strong>Recorded {_escape(signal)} trace</strong> (target {index}): file "
            f"<code>{_escape(data.get('source') or target.get('path'))}</code> "
            f"({_escape(target.get('format', ''))}")
    if target.get("format") == "csv":
        text += (f"; time column <code>{_escape(target.get('time_column'))}</code> in "
                 f"{_escape(target.get('time_unit'))}, signal column "
                 f"<code>{_escape(target.get('signal_column'))}</code>")
    elif target.get("channel"):
        text += f"; channel <code>{_escape(target.get('channel'))}</code>"
    text += (f"), unit {_escape(data.get('unit', 'unspecified'))}.<br>SHA-256 "
             f"<code>{_escape(data.get('sha256'))}</code>.")
    if target.get("noise_sd") is not None:
        text += f" Noise standard deviation stated in the spec: {_value(summary, f'{base}.noise_sd')}."
    else:
        text += " Noise standard deviation: fitted (parameter noise_sd)."
    steps = data.get("steps") or []
    if steps:
        items = "".join(f"<li>{_step_html(summary, f'{base}.data.steps.{j}', step)}</li>"
                        for j, step in enumerate(steps))
        text += f"<br>Preprocessing, in order:<ol class=\"steps\">{items}</ol>"
        text += f"Samples fitted: {_value(summary, f'{base}.data.n_samples')}."
    return text


def _section_fitted(summary: dict) -> str:
    spec = _lookup(summary, "provenance.spec") or {}
    condition = summary.get("condition") or {}
    parts = ['<section id="fitted">', "<h2>What was fitted</h2>"]
    if spec.get("description"):
        parts.append(_paragraphs(spec["description"]))
    facts = [("Title", _escape(summary.get("title") or "")),
             ("Muscle", _escape(condition.get("muscle") or "not given")),
             ("Species", _escape(condition.get("species") or "not given"))]
    temperature = condition.get("temperature_c")
    facts.append(("Temperature", _value(summary, "condition.temperature_c", unit="\u00b0C")
                  if temperature is not None else "not given"))
    if condition.get("literature"):
        facts.append(("Literature row", f"<code>{_escape(condition['literature'])}</code>"))
    model = summary.get("model", "")
    model_text = _escape(model)
    if model == "biomimetic":
        model_text += (" &mdash; the biomimetic twitch model of Neidhard-Doll et al. (2004): SR calcium "
                       "permeability P, free calcium C and force F in a linear cascade, "
                       "P&prime; = &minus;k1 P, C&prime; = k1* P &minus; k2 C, F&prime; = k2* C &minus; "
                       "k3 F, time in ms")
    facts.append(("Model", model_text))
    order = _lookup(summary, "constraints.order") or []
    if order:
        facts.append(("Constraint", _escape(" \u2265 ".join(order)) + " (rates in this order)"))
    parts.append('<dl class="facts">' + "".join(f"<dt>{name}</dt><dd>{value}</dd>" for name, value in facts)
                 + "</dl>")

    parts.append("<h3>Targets: the data</h3><ul class=\"targets\">")
    for index, target in enumerate(summary["targets"]):
        if not isinstance(target, dict):
            continue
        if target.get("kind") == "trace":
            parts.append(f"<li>{_trace_target_html(summary, index, target)}</li>")
        else:
            parts.append(f"<li>{_features_target_html(summary, index, target)}</li>")
    parts.append("</ul>")

    checks = [entry for entry in summary.get("feasibility") or [] if isinstance(entry, dict)]
    if checks:
        parts.append("<h3>Can the model reach the targets?</h3><p class=\"note\">The linear cascade "
                     "can only make twitches whose half-relaxation time is at least about 1.078 times the "
                     "contraction time (reached when k1 = k2 = k3).</p><ul>")
        for index, entry in enumerate(checks):
            verdict = "reachable" if entry.get("feasible") else "not reachable"
            text = (f"<li>{_escape(entry.get('target', ''))}: <strong>{verdict}</strong>: ratio "
                    f"t_1/2 / t_c = {_value(summary, f'feasibility.{index}.ratio')}, minimum "
                    f"{_value(summary, f'feasibility.{index}.minimum_ratio')}.")
            if not entry.get("feasible"):
                text += f" {_escape(entry.get('description', ''))}."
                if entry.get("within_tolerance"):
                    text += (" The shortfall is within the tolerance of the stated spreads, so the "
                             "posterior was still sampled.")
            parts.append(text + "</li>")
        parts.append("</ul>")

    rows = []
    for name, parameter in summary["parameters"].items():
        base = f"parameters.{name}"
        prior = parameter.get("prior") if isinstance(parameter, dict) else None
        unit = _unit(summary, name)
        if prior:
            described = prior.get("describe") or prior.get("description") or prior.get("dist", "")
            if prior.get("defaulted"):
                described += " (default: none written in the spec)"
            interval = (f'<td class="num">{_value(summary, f"{base}.prior.q05")} &ndash; '
                        f'{_value(summary, f"{base}.prior.q95")}</td>')
        else:
            described, interval = "none", '<td class="num missing">\u2014</td>'
        bounds = (f'<td class="num">{_value(summary, f"{base}.min")} &ndash; '
                  f'{_value(summary, f"{base}.max")}</td>')
        varied = "varied" if parameter.get("vary") else "fixed"
        rows.append(f"<th>{_escape(name)}</th>{_text_cell(PARAMETER_MEANING.get(name, ''))}"
                    f"{_text_cell(unit)}{_text_cell(described)}{interval}{bounds}"
                    f"{_cell(summary, f'{base}.value')}{_text_cell(varied)}")
    parts.append("<div class=\"block\"><h3>Parameters and priors</h3><p class=\"note\">The prior "
                 "says what was assumed about a parameter before seeing the data; the 90 % prior "
                 "interval runs from its 5th to its 95th percentile. The fit never leaves the bounds. The start value is where least squares "
                 "starts (for a fixed parameter: the value used).</p>")
    parts.append(_table(["parameter", "meaning", "unit", "prior", "90 % prior interval", "bounds",
                         "start / fixed value", "varied?"], rows, table_id="priors") + "</div>")
    parts.append("</section>")
    return "".join(parts)


def _data_value(value) -> str:
    if _is_number(value) and math.isfinite(float(value)):
        return f' data-value="{_escape(repr(value))}"'
    return ""


# -- section: least squares ----------------------------------------------------------------------------

def _section_least_squares(summary: dict) -> str:
    least = summary["least_squares"]
    parts = ['<section id="least-squares">', "<h2>Least-squares fit</h2>",
             ("<p class=\"lead\">The parameter values that bring the model closest to the targets (residuals "
             "weighted by the stated spreads), from several seeded starts. Standard errors come from the "
             "curvature of the fit at its optimum; a dash means the fit could not estimate them (for "
             "example when there are no more data than varied parameters).</p>")]
    rows = []
    for name in (least.get("parameters") or {}):
        base = f"least_squares.parameters.{name}"
        rows.append(f"<th>{_escape(name)}</th>{_cell(summary, f'{base}.value')}"
                    f"{_cell(summary, f'{base}.stderr')}{_text_cell(_unit(summary, name))}")
    parts.append(_table(["parameter", "value", "standard error", "unit"], rows,
                        table_id="least-squares-table"))
    statistics = [
        ("chisqr", "chi-square", "sum of squared residuals, each in units of its spread"),
        ("redchi", "reduced chi-square", ("chi-square per degree of freedom (data minus varied parameters); "
                                         "about 1 when the model matches the data to within their spread; "
                                         "undefined with no degrees of freedom")),
        ("aic", "AIC", ("Akaike information criterion, for comparing models on the same data (lower is "
                       "better)")),
        ("bic", "BIC", "Bayesian information criterion, likewise"),
        ("n_data", "data points", "number of residuals"),
        ("n_varied", "varied parameters", ""),
        ("n_starts", "starts", "seeded start points of the optimiser"),
    ]
    rows = [f"<th>{_escape(label)}</th>{_cell(summary, f'least_squares.{key}')}{_text_cell(meaning)}"
            for key, label, meaning in statistics if key in least]
    parts.append(_table(["statistic", "value", "meaning"], rows, table_id="least-squares-statistics"))
    success = least.get("success")
    parts.append(f"<p>Optimiser: {_escape(least.get('method', ''))}; "
                 f"{'succeeded' if success else 'did not report success'}: "
                 f"&ldquo;{_escape(least.get('message', ''))}&rdquo;.</p>")
    parts.append("</section>")
    return "".join(parts)


# -- section: posterior --------------------------------------------------------------------------------

def _target_cell(summary: dict, quantity: str) -> str:
    pieces = []
    for index, target in enumerate(summary["targets"]):
        if not isinstance(target, dict) or target.get("kind") == "trace" or target.get(quantity) is None:
            continue
        text = _value(summary, f"targets.{index}.{quantity}")
        if target.get(f"{quantity}_sd") is not None:
            text += f" &plusmn; {_value(summary, f'targets.{index}.{quantity}_sd')}"
        pieces.append(text)
    if not pieces:
        return '<td class="num missing">\u2014</td>'
    return '<td class="num">' + "<br>".join(pieces) + "</td>"


def _section_posterior(summary: dict) -> str:
    posterior = summary.get("posterior")
    parts = ['<section id="posterior">', "<h2>Posterior</h2>"]
    if posterior is None:
        reason = "the targets are infeasible" if summary["status"] == "infeasible" else "it was not sampled"
        parts.append(f"<p><strong>No posterior was sampled</strong> because {reason}.</p>")
        reasons = _why_infeasible(summary)
        if reasons:
            parts.append("<ul>" + "".join(f"<li>{_escape(reason)}</li>" for reason in reasons) + "</ul>")
        parts.append("<p>The table below compares the targets with the least-squares prediction only.</p>")
    else:
        parts.append("<p class=\"lead\">The posterior combines the data with the priors. Its median and "
                     "90 % interval (5th to 95th percentile of the draws) say what each parameter can be, "
                     "given both. Mean and standard deviation are shown for completeness; for skewed "
                     "distributions the median and interval are the better summary.</p>")
        if summary["status"] == "not_converged":
            parts.append("<p><strong>The chain did not converge: treat these numbers as provisional."
                         "</strong></p>")
        rows = []
        for name in posterior.get("parameters") or {}:
            base = f"posterior.parameters.{name}"
            rows.append(f"<th>{_escape(name)}</th>{_cell(summary, f'{base}.median')}"
                        f"{_cell(summary, f'{base}.q05')}{_cell(summary, f'{base}.q95')}"
                        f"{_cell(summary, f'{base}.mean')}{_cell(summary, f'{base}.sd')}"
                        f"{_text_cell(_unit(summary, name))}{_cell(summary, f'{base}.n')}")
        parts.append(_table(["parameter", "median", "q05", "q95", "mean", "sd", "unit", "draws"], rows,
                            table_id="posterior-parameters"))
    derived_names = list((posterior or {}).get("derived") or {})
    for name in summary.get("least_squares_derived") or {}:
        if name not in derived_names:
            derived_names.append(name)
    rows = []
    for name in derived_names:
        base = f"posterior.derived.{name}"
        if posterior is not None and name in posterior.get("derived", {}):
            posterior_cells = (f"{_cell(summary, f'{base}.median')}{_cell(summary, f'{base}.q05')}"
                               f"{_cell(summary, f'{base}.q95')}")
        else:
            posterior_cells = '<td class="missing" colspan="3">not sampled</td>'
        rows.append(f"<th>{_escape(DERIVED_MEANING.get(name, name))}</th>"
                    f"{_text_cell(_unit(summary, name, 'derived'))}{_target_cell(summary, name)}"
                    f"{_cell(summary, f'least_squares_derived.{name}')}{posterior_cells}")
    if rows:
        parts.append("<div class=\"block\"><h3>Twitch features and derived quantities against the "
                     "targets</h3>" + _table(["quantity", "unit", "target \u00b1 spread", "least squares",
                                              "posterior median", "q05", "q95"], rows, table_id="derived")
                     + "</div>")
    parts.append("</section>")
    return "".join(parts)


# -- section: figures ----------------------------------------------------------------------------------

def _prior_from_summary(entry: dict, where: str, file: str):
    """The :class:`twitchfit.inputs.priors.Prior` described by a summary's prior entry."""
    from ..inputs.priors import PRIOR_TYPES, make_prior

    dist = entry.get("dist")
    if dist not in PRIOR_TYPES:
        raise DataError(f"unknown prior distribution in the summary; one of {', '.join(PRIOR_TYPES)}",
                        file=file, field=f"{where}.dist", value=dist)
    table = {"dist": dist}
    table.update({name: entry[name] for name in PRIOR_TYPES[dist].arguments if name in entry})
    try:
        return make_prior(table, where, file=file)
    except TwitchfitError as error:
        raise DataError(error.message, file=file, field=error.field, value=error.value) from None


def _log_ticks(ax, decades: float) -> None:
    """Readable ticks on a logarithmic x axis: decades when wide, 1-2-5 steps when narrow."""
    from matplotlib import ticker

    subs = (1.0,) if decades > 2.5 else (1.0, 2.0, 5.0)
    ax.xaxis.set_major_locator(ticker.LogLocator(base=10.0, subs=subs))
    ax.xaxis.set_major_formatter(ticker.FuncFormatter(lambda x, _: f"{x:.3g}"))
    ax.xaxis.set_minor_formatter(ticker.NullFormatter())


def marginals_figure(summary: dict, draws: dict, file: str = "summary.json"):
    """Prior density and posterior histogram of every varied parameter, one panel each.

    Positive parameters are drawn on a logarithmic axis, with both densities per unit of ``ln x`` (the
    prior density times ``x``), so the areas compare; others on a linear axis.

    Parameters
    ----------
    summary : dict
        The fit's summary (priors, bounds, least-squares values, prior-versus-posterior widths).
    draws : dict of str to ndarray
        Posterior draws per parameter (natural units).
    file : str
        For error messages.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.figure import Figure

    names = [name for name in draws if name in summary["parameters"]]
    columns = min(3, max(1, len(names)))
    rows = max(1, math.ceil(len(names) / columns))
    figure = Figure(figsize=(4.3 * columns, 3.3 * rows))
    axes = figure.subplots(rows, columns, squeeze=False).ravel()
    for ax in axes[len(names):]:
        ax.set_visible(False)
    for ax, name in zip(axes, names):
        values = draws[name][np.isfinite(draws[name])]
        parameter = summary["parameters"][name]
        entry = parameter.get("prior")
        prior = _prior_from_summary(entry, f"parameters.{name}.prior", file) if entry else None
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
        if values.size:
            edges = np.linspace(low, high, 41) if high > low else np.linspace(low - 0.5, low + 0.5, 41)
            density, edges = np.histogram(transform(values), bins=edges, density=True)
            ax.stairs(density, inverse(edges), fill=True, color="tab:red", alpha=0.35,
                      label="posterior draws")
        if prior is not None:
            grid_u = np.linspace(span_low, span_high, 600)
            grid = inverse(grid_u)
            prior_density = np.exp(prior.log_pdf(grid))
            if positive:
                prior_density = prior_density * grid
            ax.plot(grid, prior_density, color="tab:green", lw=2.0, label="prior")
        if positive:
            ax.set_xscale("log")
            _log_ticks(ax, (span_high - span_low) / math.log(10.0))
        ax.set_xlim(inverse(span_low), inverse(span_high))
        least = _lookup(summary, f"least_squares.parameters.{name}.value")
        if _is_number(least):
            ax.axvline(least, color="tab:blue", ls="--", lw=1.0, label="least squares")
        median = _lookup(summary, f"posterior.parameters.{name}.median")
        if _is_number(median):
            ax.axvline(median, color="tab:red", lw=1.0, label="posterior median")
        ratio = _lookup(summary, f"prior_vs_posterior.{name}.width_ratio")
        unit = _unit(summary, name)
        title = f"{name} ({unit})" if unit else name
        if _is_number(ratio):
            title += f"\n90 % width posterior/prior = {ratio:.3g}"
        ax.set_title(title, fontsize=9)
        ax.set_ylabel("density per unit ln x" if positive else "density", fontsize=8)
        ax.set_ylim(bottom=0.0)
        ax.tick_params(labelsize=7)
    if names:
        axes[0].legend(fontsize=7, frameon=False)
    figure.tight_layout()
    return figure


def _prediction(summary: dict, quantity: str):
    """Posterior median of a derived quantity, or the least-squares value without a posterior."""
    median = _lookup(summary, f"posterior.derived.{quantity}.median")
    if _is_number(median):
        return float(median), "posterior median"
    value = _lookup(summary, f"least_squares_derived.{quantity}")
    if _is_number(value):
        return float(value), "least squares"
    return None, ""


def _feature_targets(summary: dict) -> list[tuple[int, dict]]:
    return [(index, target) for index, target in enumerate(summary.get("targets") or [])
            if isinstance(target, dict) and target.get("kind") != "trace"
            and _is_number(target.get("t_c")) and _is_number(target.get("t_half"))]


def _feasibility_png(points: list[dict]) -> bytes:
    from ..inputs.literature import load_literature
    from ..plots import feasibility_figure

    return figure_png(feasibility_figure(table=load_literature(), points=points))


def _section_figures(summary: dict, folder: Path) -> str:
    parts = ['<section id="figures">', "<h2>Figures</h2>"]
    captions = {
        "fit": "The twitch: the posterior predictive band (5&ndash;95 % of the model twitches drawn from the "
               "posterior, red) and its median, the least-squares twitch (dashed blue), and the targets "
               "(feature times with their spreads) or the data points.",
        "corner": "Corner plot: the posterior of each varied parameter (diagonal, with its 5 %, 50 % and "
                  "95 % quantiles) and of each pair (off-diagonal); the least-squares optimum is marked in "
                  "red. Narrow ridges show combinations the data fix while the single parameters vary.",
        "chains": "Chains: every walker of the sampler over the steps, per parameter; the shaded start is "
                  "discarded as burn-in. Well-mixed chains look like stationary noise.",
    }
    listed = _lookup(summary, "files.figures") or {}
    for key in ("fit", "corner", "chains"):
        name = listed.get(key) or (f"{key}.png" if key == "fit" else None)
        if name is None:
            continue
        path = folder / name
        if not path.is_file():
            parts.append(f"<p class=\"note\">Figure <code>{_escape(name)}</code> is missing from the result "
                         "folder.</p>")
            continue
        caption = captions[key]
        if key == "fit" and summary.get("posterior") is None:
            caption = ("The twitch of the least-squares fit (dashed blue) with the targets (feature times "
                       "with their spreads) or the data points. No posterior was sampled, so there is no "
                       "posterior band.")
        parts.append(_figure_html(path.read_bytes(), f"{key} figure", caption, f"figure-{key}"))

    posterior = summary.get("posterior")
    varied = [name for name in (posterior or {}).get("parameters") or {}]
    if posterior is not None and varied:
        try:
            draws = read_posterior_draws(folder, varied)
        except DataError as error:
            parts.append(f"<p class=\"note\">Prior-versus-posterior figure not drawn: "
                         f"{_escape(error.one_line())}</p>")
        else:
            png = figure_png(marginals_figure(summary, draws, file=str(folder / SUMMARY_FILE)))
            parts.append(_figure_html(
                png, "prior versus posterior marginals",
                "Prior versus posterior, per varied parameter: the prior density (green) and a histogram "
                "of the posterior draws (red), with the least-squares value (dashed blue) and the posterior "
                "median (red line). A posterior much narrower than its prior was determined by the data; "
                "one that follows its prior was not. Positive parameters on a log axis, both densities per "
                "unit of ln x.", "figure-marginals"))

    points = []
    t_c, source = _prediction(summary, "t_c")
    t_half, _ = _prediction(summary, "t_half")
    if t_c is not None and t_half is not None and t_c > 0 and t_half > 0:
        points.append({"t_c": t_c, "t_half": t_half, "label": f"this fit's prediction ({source})",
                       "marker": "o", "color": "tab:orange"})
    for index, target in _feature_targets(summary):  # drawn last: on top of a coinciding prediction
        points.append({"t_c": float(target["t_c"]), "t_half": float(target["t_half"]),
                       "label": f"target {index} of this fit", "marker": "*", "color": "black"})
    if points:
        parts.append(_figure_html(
            _feasibility_png(points), "feasibility map",
            "Where this fit lies on the map of what the linear cascade can reach (green), next to the rows "
            "of the paper's Table 1 (blue reachable, red not). Black star: the fit's target; orange disc: "
            "the fit's predicted t_c and t_1/2.", "figure-feasibility"))
    parts.append("</section>")
    return "".join(parts)


# -- section: diagnostics ------------------------------------------------------------------------------

def _verdict(parameter: str, identifiability: dict, comparison: dict | None) -> str:
    local = (identifiability.get("parameters") or {}).get(parameter) or {}
    determined = local.get("determined_by_data")
    from_prior = None if comparison is None else comparison.get("from_prior")
    if determined is True and from_prior is False:
        return "determined by the data"
    if determined is False and from_prior in (True, None):
        return "comes from the prior"
    if determined is None and from_prior is None:
        return "not assessed"
    if determined is None:
        return "comes from the prior" if from_prior else "determined by the data"
    if from_prior is None:
        return "determined by the data" if determined else "comes from the prior"
    if determined:
        return ("partly determined: the data constrain it, but its posterior is still more than half as "
                "wide as its prior")
    return ("partly determined: it lies in a direction the data leave open, but its posterior is much "
            "narrower than its prior (the prior and the constraints do the rest)")


def _section_diagnostics(summary: dict) -> str:
    diagnostics = summary.get("diagnostics")
    parts = ['<section id="diagnostics">', "<h2>Diagnostics</h2>", "<h3>Convergence of the sampler</h3>"]
    if diagnostics is None:
        parts.append("<p>No posterior was sampled, so there is nothing to check.</p>")
    else:
        mcmc = _lookup(summary, "provenance.spec.mcmc") or {}
        converged = bool(diagnostics.get("converged"))
        rule = ""
        if mcmc.get("min_tau_multiple") is not None:
            multiple = _value(summary, "provenance.spec.mcmc.min_tau_multiple")
            rule = (f" The rule: the chain is at least {multiple} times the longest autocorrelation "
                    "time, and that estimate changed by less than "
                    f"{_value(summary, 'provenance.spec.mcmc.tau_rtol')} (relative) since the last check.")
        verdict = ("PASS: the sampler met its convergence rule." if converged else
                   "FAIL: the sampler did not meet its convergence rule; the posterior is not reliable.")
        parts.append(f'<p><span id="convergence-verdict" class="verdict {"pass" if converged else "fail"}">'
                     f"{_escape(verdict)}</span></p><p class=\"note\">The chain is "
                     f"{_value(summary, 'diagnostics.chain_length_in_tau')} autocorrelation times long."
                     f"{rule} The autocorrelation time tau is the number of steps after which a walker has "
                     "forgotten where it was; the effective sample size (ESS) is the number of independent "
                     "draws the chain is worth.</p>")
        rows = []
        for name in diagnostics.get("tau") or {}:
            rows.append(f"<th>{_escape(name)}</th>{_cell(summary, f'diagnostics.tau.{name}')}"
                        f"{_cell(summary, f'diagnostics.ess.{name}')}")
        parts.append(_table(["parameter", "autocorrelation time tau (steps)", "effective sample size"],
                            rows, table_id="convergence-parameters"))
        settings = [
            ("n_steps", "steps per walker"), ("nwalkers", "walkers"),
            ("chain_length_in_tau", "chain length / longest tau"),
            ("burn", "burn-in discarded (steps)"), ("thin", "thinning (keep every n-th step)"),
            ("n_draws", "draws kept"), ("acceptance_fraction", "mean acceptance fraction"),
            ("acceptance_fraction_min", "lowest walker acceptance fraction"),
            ("acceptance_fraction_max", "highest walker acceptance fraction"),
            ("seed", "sampler seed"),
        ]
        rows = [f"<th>{_escape(label)}</th>{_cell(summary, f'diagnostics.{key}')}"
                for key, label in settings if key in diagnostics]
        rows.append(f"<th>converged</th><td>{'yes' if converged else 'no'}</td>")
        parts.append(_table(["quantity", "value"], rows, table_id="convergence-run"))

    identifiability = summary.get("identifiability") or {}
    comparisons = summary.get("prior_vs_posterior") or {}
    parts.append("<h3>What the data determined, and what came from the prior</h3>")
    parts.append("<p class=\"note\">Two checks. (1) Local: at the least-squares optimum, the data fix some "
                 "combinations (directions) of the log parameters tightly and others not at all; a "
                 "direction counts as determined when the data fix it to better than "
                 f"{_escape(format_number(identifiability.get('threshold_sd_log')))} in log units "
                 "(a factor e). (2) Global: the posterior 90 % interval compared with the prior's; a "
                 "posterior wider than half its prior means the answer came mostly from the prior.</p>")
    directions = identifiability.get("directions") or []
    undetermined = identifiability.get("undetermined") or []
    if directions:
        items = []
        for index, direction in enumerate(directions):
            weights = _weights_text(direction.get("weights") or {})
            sd_log = direction.get("sd_log")
            threshold = identifiability.get("threshold_sd_log")
            free = direction in undetermined or sd_log is None or (
                _is_number(threshold) and sd_log > threshold)
            singular = _value(summary, f"identifiability.directions.{index}.singular_value")
            if sd_log is None:
                how = (f"<strong>not determined by the data at all</strong> (singular value {singular}): "
                       "here the answer comes from the prior")
            else:
                factor = f", a factor {math.exp(sd_log):.4g}" if sd_log < 20 else ""
                spread = (f"&plusmn;{_value(summary, f'identifiability.directions.{index}.sd_log')} in log "
                          f"units{factor}; singular value {singular}")
                how = (f"<strong>barely determined by the data</strong> (only to {spread}): here the answer "
                       "comes from the prior" if free else f"determined by the data, to {spread}")
            items.append(f"<li>Direction <code>{_escape(weights)}</code>: {how}.</li>")
        parts.append("<ul>" + "".join(items) + "</ul>")
    rows = []
    names = list((identifiability.get("parameters") or {}).keys())
    names += [name for name in comparisons if name not in names]
    for name in names:
        local = (identifiability.get("parameters") or {}).get(name) or {}
        comparison = comparisons.get(name)
        determined = local.get("determined_by_data")
        rows.append(
            f"<th>{_escape(name)}</th>"
            f"{_text_cell('—' if determined is None else ('yes' if determined else 'no'))}"
            f"{_cell(summary, f'identifiability.parameters.{name}.undetermined_weight')}"
            f"{_cell(summary, f'prior_vs_posterior.{name}.width_ratio')}"
            f"{_text_cell('—' if comparison is None else ('yes' if comparison.get('from_prior') else 'no'))}"
            f"<td><strong>{_escape(_verdict(name, identifiability, comparison))}</strong></td>")
    if rows:
        parts.append(_table(["parameter", "determined locally by the data?",
                             "weight in undetermined directions", "posterior / prior 90 % width",
                             "answer mostly from the prior?", "verdict"], rows, table_id="identifiability"))
    if identifiability.get("explanation"):
        explanation = str(identifiability["explanation"])
        parts.append(f"<p class=\"note\">Note: {_escape(explanation.rstrip('.'))}.</p>")
    parts.append("</section>")
    return "".join(parts)


# -- section: provenance -------------------------------------------------------------------------------

def _section_provenance(summary: dict) -> str:
    provenance = summary.get("provenance") or {}
    spec = provenance.get("spec") or {}
    parts = ['<section id="provenance">', "<h2>Provenance</h2>",
             ("<p class=\"lead\">What is needed to reproduce this fit. The report itself is made from "
             "<code>summary.json</code> (and the figures and draws) in the result folder.</p>")]
    facts = [("twitchfit version", _escape(provenance.get("twitchfit_version", "unknown"))),
             ("Spec file", f"<code>{_escape(provenance.get('spec_path', ''))}</code>"),
             ("Spec SHA-256", f"<code>{_escape(provenance.get('spec_sha256', ''))}</code>"),
             ("Least-squares seed", _value(summary, "provenance.least_squares_seed")),
             ("Sampler seed", _value(summary, "provenance.mcmc_seed"))]
    least = spec.get("least_squares") or {}
    if least:
        facts.append(("Least-squares settings",
                      (f"method {_escape(least.get('method', ''))}, "
                      f"{_value(summary, 'provenance.spec.least_squares.n_starts')} starts")))
    mcmc = spec.get("mcmc") or {}
    if mcmc:
        facts.append(("Sampler settings",
                      (f"emcee, {_value(summary, 'provenance.spec.mcmc.nwalkers')} walkers, at most "
                      f"{_value(summary, 'provenance.spec.mcmc.max_steps')} steps, convergence checked every "
                      f"{_value(summary, 'provenance.spec.mcmc.check_every')} steps")))
    parts.append('<dl class="facts">' + "".join(f"<dt>{name}</dt><dd>{value}</dd>" for name, value in facts)
                 + "</dl>")
    files = provenance.get("data_files") or []
    if files:
        rows = [f"<td><code>{_escape(entry.get('path'))}</code></td>"
                f"<td><code>{_escape(entry.get('sha256'))}</code></td>" for entry in files]
        parts.append("<h3>Data files</h3>" + _table(["file", "SHA-256"], rows, table_id="data-files"))
        preprocessing = provenance.get("preprocessing") or []
        for index, entry in enumerate(preprocessing):
            steps = entry.get("steps") or []
            items = "".join(f"<li>{_step_html(summary, f'provenance.preprocessing.{index}.steps.{j}', step)}"
                            "</li>" for j, step in enumerate(steps))
            parts.append(f"<p>Preprocessing of <code>{_escape(entry.get('target'))}</code>:</p>"
                         f"<ol class=\"steps\">{items}</ol>")
    else:
        parts.append("<p>No data files: the targets are numbers written in the spec or taken from the "
                     "literature table shipped with twitchfit.</p>")
    parts.append("</section>")
    return "".join(parts)


# -- whole documents -----------------------------------------------------------------------------------

def _document(title: str, body: str) -> str:
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
            f"<title>{_escape(title)}</title><style>{_CSS}</style></head>\n<body>\n{body}\n</body></html>\n")


def render_report(result_dir) -> str:
    """The HTML report of one result folder, as text.

    Parameters
    ----------
    result_dir : path
        A folder written by :func:`twitchfit.results.folder.write_result` (``summary.json``, figures, and
        ``posterior.nc`` where a posterior was sampled).

    Returns
    -------
    str
        A complete, self-contained HTML document.

    Raises
    ------
    DataError
        If the folder has no ``summary.json`` (``field="summary.json"``), or it is not valid JSON, lacks a
        required key, has an unknown status, or states a prior that cannot be rebuilt.
    """
    folder = _check_folder(result_dir)
    summary = _load_summary(folder)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        sections = [_section_warnings(summary), _section_fitted(summary), _section_least_squares(summary),
                    _section_posterior(summary), _section_figures(summary, folder),
                    _section_diagnostics(summary), _section_provenance(summary)]
    title = f"twitchfit report: {summary.get('title') or summary['name']} [{summary['status']}]"
    return _document(title, "\n".join(sections))


def write_report(result_dir, out_file=None) -> Path:
    """Write the report of one result folder and return its path.

    Parameters
    ----------
    result_dir : path
        The result folder.
    out_file : path, optional
        Where to write; default ``result_dir/report.html``. Written to a temporary file in the same folder
        and renamed into place, so a report that exists is always whole.

    Raises
    ------
    DataError
        As :func:`render_report`.
    """
    text = render_report(result_dir)
    path = Path(result_dir) / REPORT_FILE if out_file is None else Path(out_file)
    return write_text_atomic(path, text)


# -- index ---------------------------------------------------------------------------------------------

def _index_entry(folder: Path) -> dict:
    """One row of the index: the summary's key facts, or why the folder is unreadable."""
    entry = {"name": folder.name, "folder": folder, "summary": None, "error": None}
    try:
        entry["summary"] = _load_summary(folder)
    except TwitchfitError as error:
        entry["error"] = error.one_line()
    return entry


def _times_cell(summary: dict, quantity: str) -> str:
    predicted, source = _prediction(summary, quantity)
    key = (f"posterior.derived.{quantity}.median" if source == "posterior median"
           else f"least_squares_derived.{quantity}")
    text = _value(summary, key) if predicted is not None else "\u2014"
    if source == "least squares":
        text += " <span class=\"note\">(LS)</span>"
    targets = [f"{_value(summary, f'targets.{index}.{quantity}')}" for index, _ in _feature_targets(summary)]
    text += " vs " + (", ".join(targets) if targets else "\u2014")
    return f'<td class="num">{text}</td>'


def render_index(results_dir) -> str:
    """An HTML index of every fit in the sub-folders of ``results_dir``, as text.

    One row per sub-folder holding a ``summary.json``, sorted by folder name: the name (linking to the
    fit's ``report.html``, or to its ``summary.json`` where no report has been written yet), muscle,
    species, temperature, status, warnings count and t_c, t_half predicted (posterior median, or the
    least-squares value without a posterior) versus target. A summary that cannot be read gets a row marked
    ``unreadable`` with the reason. Below the table, the feasibility map with every fit's targets.

    Raises
    ------
    DataError
        If ``results_dir`` is not a folder.
    """
    root = Path(results_dir)
    entries = [_index_entry(folder) for folder in find_result_dirs(root, field="results_dir")]
    rows = []
    points = []
    markers = ("*", "P", "X", "D", "o", "s", "^", "v", "h", "p")
    colours = ("black", "tab:orange", "tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan",
               "tab:gray", "tab:blue", "tab:red")
    for number, entry in enumerate(entries):
        name = entry["name"]
        summary = entry["summary"]
        if summary is None:
            link = f'<a href="{_escape(quote(name))}/{SUMMARY_FILE}">{_escape(name)}</a>'
            rows.append(f'<tr data-fit="{_escape(name)}" class="unreadable"><td>{link}</td>'
                        f'<td colspan="4">{_escape(entry["error"])}</td>'
                        f'<td>{_badge("unreadable")}</td><td colspan="3"></td></tr>')
            continue
        target_file = REPORT_FILE if (entry["folder"] / REPORT_FILE).is_file() else SUMMARY_FILE
        link = f'<a href="{_escape(quote(name))}/{target_file}">{_escape(name)}</a>'
        if target_file != REPORT_FILE:
            link += ' <span class="note">(no report yet)</span>'
        condition = summary.get("condition") or {}
        temperature = _value(summary, "condition.temperature_c", tag="td")
        rows.append(f'<tr data-fit="{_escape(name)}"><td>{link}<br><span class="note">'
                    f'{_escape(summary.get("title") or "")}</span></td>'
                    f'{_text_cell(condition.get("muscle") or "")}{_text_cell(condition.get("species") or "")}'
                    f'{temperature}<td class="num">{len(summary["warnings"])}</td>'
                    f'<td>{_badge(summary["status"])}</td>'
                    f'{_times_cell(summary, "t_c")}{_times_cell(summary, "t_half")}</tr>')
        style = {"marker": markers[number % len(markers)], "color": colours[number % len(colours)]}
        targets = _feature_targets(summary)
        for index, target in targets:
            points.append({"t_c": float(target["t_c"]), "t_half": float(target["t_half"]),
                           "label": name if len(targets) == 1 else f"{name} (target {index})", **style})
        if not targets:
            t_c, _ = _prediction(summary, "t_c")
            t_half, _ = _prediction(summary, "t_half")
            if t_c and t_half and t_c > 0 and t_half > 0:
                points.append({"t_c": t_c, "t_half": t_half, "label": f"{name} (predicted)", **style})
    header = "".join(f"<th>{_escape(text)}</th>" for text in (
        "fit", "muscle", "species", "temperature (\u00b0C)", "warnings", "status",
        "t_c (ms): predicted vs target", "t_1/2 (ms): predicted vs target"))
    parts = ['<section id="fits">', f"<h1>twitchfit results: {_escape(root.name)}</h1>",
             (f"<p class=\"lead\">{len(entries)} fit(s). Predicted times are posterior medians, or the "
             "least-squares values (LS) where no posterior was sampled.</p>"),
             f'<table id="fits-table"><thead><tr>{header}</tr></thead><tbody>{"".join(rows)}</tbody></table>',
             "</section>"]
    if points:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FutureWarning)
            png = _feasibility_png(points)
        parts.append('<section id="feasibility-map"><h2>The fits on the feasibility map</h2>'
                     + _figure_html(png, "feasibility map of all fits",
                                    "Every fit's target t_c and t_1/2 (or its prediction, for fits to "
                                    "traces) on the map of what the linear cascade can reach (green), with "
                                    "the rows of the paper's Table 1.", "figure-feasibility")
                     + "</section>")
    return _document(f"twitchfit results: {root.name}", "\n".join(parts))


def write_index(results_dir, out_file=None) -> Path:
    """Write the index of ``results_dir`` (default ``results_dir/index.html``) atomically; return its path."""
    text = render_index(results_dir)
    path = Path(results_dir) / INDEX_FILE if out_file is None else Path(out_file)
    return write_text_atomic(path, text)


@dataclass(frozen=True)
class ReportsWritten:
    """What :func:`write_reports_and_index` wrote.

    Attributes
    ----------
    reports : tuple of Path
        The reports written, sorted by folder name.
    index : Path
        The index.
    failures : tuple of (Path, str)
        Result folders whose report could not be made, with the one-line reason (the index marks folders
        with an unreadable summary).
    """

    reports: tuple
    index: Path
    failures: tuple

    def summary(self) -> dict:
        """Plain-JSON summary (paths as strings)."""
        return {"reports": [str(path) for path in self.reports], "index": str(self.index),
                "failures": [{"folder": str(folder), "error": error} for folder, error in self.failures]}


def write_reports_and_index(results_dir) -> ReportsWritten:
    """Write ``report.html`` in every result folder of ``results_dir``, then the index.

    A folder whose report cannot be made (unreadable summary, broken prior) is listed in ``failures``
    and skipped; the others are still written.

    Raises
    ------
    DataError
        If ``results_dir`` is not a folder.
    """
    root = Path(results_dir)
    reports = []
    failures = []
    for folder in find_result_dirs(root, field="results_dir"):
        try:
            reports.append(write_report(folder))
        except DataError as error:
            failures.append((folder, error.one_line()))
    return ReportsWritten(tuple(reports), write_index(root), tuple(failures))


# -- calibration studies -------------------------------------------------------------------------------

#: Below this Bonferroni-corrected p-value an SBC study is reported as failing its uniformity test.
STUDY_ALARM_P = 0.01


def _study_verdict(summary: dict) -> str:
    if summary["study"] == "sbc":
        p_value = summary["uniformity"]["bonferroni_p_value"]
        if p_value is None:
            return "<p><strong>No replicate produced a posterior: nothing to judge.</strong></p>"
        ok = p_value >= STUDY_ALARM_P
        text = ("the ranks are consistent with uniform: the posterior is calibrated on this spec's prior"
                if ok else "the ranks are not uniform: the intervals do not mean what they say")
        badge = '<span class="badge badge-ok">pass</span>' if ok else \
            '<span class="badge badge-infeasible">FAIL</span>'
        return (f"<p>{badge} {text} "
                f"(smallest chi-square p-value x {len(summary['parameters'])} parameters = "
                f"{_value(summary, 'uniformity.bonferroni_p_value')}; alarm below {STUDY_ALARM_P:g}).</p>")
    return ("<p class=\"note\">Recovery at one fixed truth: with an informative prior the coverage need not be "
            "nominal (the prior pulls the answer); simulation-based calibration is the exact check.</p>")


def _study_rows(summary: dict) -> tuple[list[str], list[str]]:
    rows = []
    if summary["study"] == "sbc":
        header = ["parameter", "chi-square", "dof", "p-value", "50 % coverage", "p", "90 % coverage", "p"]
        for name in summary["parameters"]:
            key = f"parameters.{name}"
            rows.append(_text_cell(name) + _cell(summary, f"{key}.histogram.chi_square")
                        + _cell(summary, f"{key}.histogram.dof") + _cell(summary, f"{key}.histogram.p_value")
                        + _cell(summary, f"{key}.coverage.50.observed") + _cell(summary, f"{key}.coverage.50.p_value")
                        + _cell(summary, f"{key}.coverage.90.observed") + _cell(summary, f"{key}.coverage.90.p_value"))
        return header, rows
    header = ["parameter", "truth", "mean median", "bias", "bias s.e.", "relative bias", "rmse",
              "mean posterior sd", "50 % coverage", "90 % coverage", "p"]
    for name in summary["parameters"]:
        key = f"parameters.{name}"
        rows.append(_text_cell(name) + "".join(_cell(summary, f"{key}.{field}") for field in (
            "truth", "mean_median", "bias", "bias_se", "relative_bias", "rmse", "mean_posterior_sd",
            "coverage.50.observed", "coverage.90.observed", "coverage.90.p_value")))
    return header, rows


def render_study_report(summary: dict, figure_png: bytes) -> str:
    """The HTML report of a calibration study (:mod:`twitchfit.fit.calibration`), as text."""
    study = "Simulation-based calibration" if summary["study"] == "sbc" else "Parameter recovery"
    statuses = ", ".join(f"{count} {status}" for status, count in sorted(summary["statuses"].items()))
    header, rows = _study_rows(summary)
    failed = [r for r in summary["replicates"] if r["status"] == "failed"]
    sbc = summary["study"] == "sbc"
    caption = ("p-values: chi-square test of a uniform rank histogram; binomial test of the coverage "
               "against its nominal value") if sbc else (
        "bias = mean of (posterior median - truth); coverage: fraction of replicates whose interval "
        "holds the truth")
    figure_caption = ("Rank histograms (grey: 99 % band of a uniform histogram)" if sbc
                      else "Posterior medians and 90 % intervals, sorted")
    counts = (f"<p>Spec <code>{_escape(summary['spec'])}</code>, study seed {_value(summary, 'seed')}, "
              f"{_value(summary, 'n')} replicates ({_escape(statuses)}); "
              f"{_value(summary, 'n_with_posterior')} with a posterior.</p>")
    notes = "".join(f"<p><strong>warning:</strong> {_escape(text)}</p>" for text in summary.get("warnings", []))
    parts = [f"<h1>{_escape(study)}: {_escape(Path(summary['spec']).name)}</h1>", notes, _study_verdict(summary),
             counts, _table(header, rows, caption=caption, table_id="study"),
             _figure_html(figure_png, study, figure_caption, "study-figure")]
    if failed:
        parts.append("<h2>Failed replicates</h2><ul>" + "".join(
            f"<li>replicate {r['index']}: {_escape(r['error'])}</li>" for r in failed) + "</ul>")
    return _document(f"twitchfit {study.lower()}: {Path(summary['spec']).name}", "\n".join(parts))
