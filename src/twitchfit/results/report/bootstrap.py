"""The HTML report of a block bootstrap (:mod:`twitchfit.fit.bootstrap`), from its plain-JSON
summary: the posterior's and the bootstrap's 90 % intervals side by side."""
from __future__ import annotations

from .html import cell_html, document_html, escape_html, figure_html, table_html, text_cell


def _blocks_html(summary: dict) -> str:
    items = []
    for block in summary["block_length"]["targets"]:
        items.append(f"<li>{escape_html(block['target'])}: {block['samples']} samples = "
                     f"{block['ms']:.4g} ms ({escape_html(block['chosen_by'])}; the automatic "
                     f"rule gives {block['automatic']['samples']} samples), of "
                     f"{block['n_samples']} samples fitted</li>")
    return "<ul>" + "".join(items) + "</ul>"


def render_bootstrap_report(summary: dict, figure_png: bytes) -> str:
    """The HTML report of a block bootstrap, as text."""
    header = ["quantity", "unit", "least squares", "posterior median", "posterior q05",
              "posterior q95", "bootstrap median", "bootstrap q05", "bootstrap q95",
              "posterior 90 % width", "bootstrap 90 % width", "ratio"]
    rows = []
    for name in summary["quantities"]:
        key = f"quantities.{name}"
        unit = summary["quantities"][name].get("unit") or ""
        fields = ("least_squares", "posterior.median", "posterior.q05", "posterior.q95",
                  "bootstrap.median", "bootstrap.q05", "bootstrap.q95", "posterior_width_90",
                  "bootstrap_width_90", "width_ratio")
        rows.append(text_cell(name) + text_cell(unit)
                    + "".join(cell_html(summary, f"{key}.{field}") for field in fields))
    notes = "".join(f"<p><strong>warning:</strong> {escape_html(text)}</p>"
                    for text in summary["warnings"])
    notes += "".join(f"<p class=\"note\">{escape_html(text)}</p>" for text in summary["notes"])
    noise = ", ".join(f"{entry['target']} {entry['model']}" for entry in summary["fit"]["noise"])
    parts = [f"<h1>Block bootstrap: {escape_html(summary['name'])}</h1>", notes,
             f"<p>Spec <code>{escape_html(summary['spec'])}</code>; the fit's status "
             f"{escape_html(summary['fit']['status'])}, noise model {escape_html(noise)}.</p>",
             f"<p>{escape_html(summary['method'])}. Seed {summary['seed']}, {summary['n']} "
             f"replicates, {summary['n_failed']} failed refits.</p>",
             "<h2>Block length</h2>", _blocks_html(summary),
             f"<p class=\"note\">{escape_html(summary['block_length']['rule'])}</p>",
             table_html(header, rows, caption="90 % intervals: 5 % and 95 % quantiles of the "
                        "posterior draws and of the bootstrap refits; ratio = bootstrap width / "
                        "posterior width", table_id="bootstrap"),
             figure_html(figure_png, "bootstrap", "Posterior (blue) and bootstrap (orange) 90 % "
                         "intervals; dotted: least-squares value", "bootstrap-figure")]
    return document_html(f"twitchfit block bootstrap: {summary['name']}", "\n".join(parts))
