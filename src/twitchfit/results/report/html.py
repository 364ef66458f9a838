"""The HTML pieces every report is made of: numbers with their summary keys, tables, figures, the
page.

Numbers are shown to :data:`DIGITS` significant digits; :func:`value_html` writes an element
carrying ``data-key`` (the dotted path in ``summary.json``) and ``data-value`` (the
full-precision value), so that every number shown can be traced to the summary. The page's CSS is
inline (:data:`_CSS`), with ``@media print`` rules that keep figures and tables whole.
"""
from __future__ import annotations

import base64
import html
import io
import math

from ..summary import lookup

#: Significant digits of displayed numbers.
DIGITS = 4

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
.badge-check { background: #8a4baf; }
.badge-unreadable { background: #666; }
#warnings { border: 2px solid var(--line); border-radius: 6px; padding: 0.6em 1.1em 0.8em;
            background: #fff; }
#warnings.status-ok { border-color: var(--ok); }
#warnings.status-infeasible { border-color: var(--bad); background: #fdf1f0; }
#warnings.status-not_converged { border-color: var(--warn); background: #fff7e8; }
#warnings.status-check { border-color: #8a4baf; background: #f6effa; }
#warnings ul.checks li.failed { color: var(--bad); font-weight: 600; }
tr.status-check td { background: #f6effa; }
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
figure.interactive { border: 1px solid var(--line); padding: 0.3em; }
.marginals { display: grid; grid-template-columns: repeat(auto-fill, minmax(320px, 1fr)); gap: 0.6em; }
.marginals figure { margin: 0; }
th.sort-key { cursor: pointer; }
th[aria-sort="ascending"]::after { content: " \25B2"; }
th[aria-sort="descending"]::after { content: " \25BC"; }
tr.highlighted td { background: #fff3b0 !important; }
.controls { margin: 0.4em 0; display: flex; gap: 1em; align-items: center; flex-wrap: wrap; }
.controls input, .controls select { font: inherit; padding: 0.15em 0.4em; }
@media print {
  .interactive, .controls { display: none !important; }
  body { font-size: 10pt; max-width: none; padding: 0; }
  h2 { page-break-after: avoid; break-after: avoid; }
  h3 { page-break-after: avoid; break-after: avoid; }
  table, figure, dl.facts, #warnings, .verdict, .block { page-break-inside: avoid;
    break-inside: avoid; }
  figure img { max-height: 24cm; width: auto; }
  * { -webkit-print-color-adjust: exact; print-color-adjust: exact; }
  a { color: inherit; text-decoration: none; }
}
"""  # noqa: E501 (CSS rules kept one per line)




def escape_html(text) -> str:
    return html.escape("" if text is None else str(text), quote=True)


def is_number(value) -> bool:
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


def get_field(summary, key: str, default=None):
    """The value at dotted path ``key`` of a :class:`~twitchfit.results.summary.Summary` or of plain
    JSON (a calibration study's summary), or ``default``."""
    if isinstance(summary, dict):
        return lookup(summary, key, default)
    return summary.lookup(key, default)


def value_html(summary, key: str, tag: str = "span", unit: str | None = None,
               classes: str = "") -> str:
    """An element showing the number at ``key`` with its ``data-key`` and full-precision
    ``data-value``.

    A key absent from the summary is shown as a dash without ``data-key``; a ``None`` value (JSON
    null) as a dash with ``data-key`` but no ``data-value``.
    """
    value = get_field(summary, key, _MISSING)
    attributes = "" if value is _MISSING else f' data-key="{escape_html(key)}"'
    value = None if value is _MISSING else value
    if is_number(value) and math.isfinite(float(value)):
        attributes += f' data-value="{escape_html(repr(value))}"'
    names = classes
    if tag == "td":
        names = ("num " + names).strip()
        if value is None:
            names += " missing"
    if names:
        attributes = f' class="{names}"' + attributes
    text = escape_html(format_number(value))
    if unit and value is not None:
        text += f" {escape_html(unit)}"
    return f"<{tag}{attributes}>{text}</{tag}>"


def cell_html(summary, key: str) -> str:
    return value_html(summary, key, tag="td")


def text_cell(text, classes: str = "") -> str:
    if classes:
        return f'<td class="{classes}">{escape_html(text)}</td>'
    return f"<td>{escape_html(text)}</td>"


def table_html(header: list[str], rows: list[str], caption: str | None = None,
           table_id: str = "") -> str:
    head = "".join(f"<th>{escape_html(name)}</th>" for name in header)
    body = "".join(f"<tr>{row}</tr>" for row in rows)
    identifier = f' id="{escape_html(table_id)}"' if table_id else ""
    cap = f"<caption class=\"note\">{escape_html(caption)}</caption>" if caption else ""
    return (f"<table class=\"sortable\"{identifier}>{cap}<thead><tr>{head}</tr></thead>"
            f"<tbody>{body}</tbody></table>")


def badge_html(status: str) -> str:
    return f'<span class="badge badge-{escape_html(status)}">{escape_html(status)}</span>'


def _png_data_uri(data: bytes) -> str:
    return "data:image/png;base64," + base64.b64encode(data).decode("ascii")


def figure_png(figure) -> bytes:
    """Render a :class:`matplotlib.figure.Figure` to PNG bytes in memory."""
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=100, bbox_inches="tight")
    return buffer.getvalue()


def figure_html(data: bytes, alt: str, caption: str, figure_id: str) -> str:
    return (f'<figure id="{escape_html(figure_id)}"><img src="{_png_data_uri(data)}" '
            f'alt="{escape_html(alt)}">'
            f"<figcaption>{caption}</figcaption></figure>")


def _paragraphs(text: str) -> str:
    blocks = [" ".join(block.split()) for block in str(text).split("\n\n")]
    return "".join(f"<p>{escape_html(block)}</p>" for block in blocks if block)


def _weights_text(weights: dict, minimum: float = 0.1, log_scale=None) -> str:
    """``+0.33 log k1 +1.00 onset``: the terms of a direction; ``log`` only for the parameters
    ``log_scale`` marks (default: all)."""
    log_scale = log_scale or {}
    terms = [f"{weight:+.2f} {'log ' if log_scale.get(name, True) else ''}{name}"
             for name, weight in weights.items() if is_number(weight) and abs(weight) >= minimum]
    return " ".join(terms) if terms else "(no weight above 0.1)"


def document_html(title: str, body: str, scripts=None) -> str:
    """The page: ``body`` (HTML) with the inline CSS and, with ``scripts`` (a
    :class:`.javascript.Scripts`), plotly.js and the page's own script at the end of the body."""
    tail = "" if scripts is None else scripts.html() + "\n"
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
            f"<title>{escape_html(title)}</title><style>{_CSS}</style></head>\n<body>\n{body}\n"
            f"{tail}</body></html>\n")
