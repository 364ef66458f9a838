"""The plain-text table of a model comparison (``twitchfit compare`` without ``--json``)."""
from __future__ import annotations

from .ranking import PARETO_K_THRESHOLD, ModelComparison

#: Columns of the table: heading, row field, format.
COLUMNS = (
    ("rank", "rank", "{}"), ("fit", "name", "{}"), ("model", "model", "{}"),
    ("noise", "noise", "{}"), ("elpd_loo", "elpd_loo", "{:.1f}"), ("se", "elpd_loo_se", "{:.1f}"),
    ("elpd_diff", "elpd_diff", "{:.1f}"), ("diff_se", "elpd_diff_se", "{:.1f}"),
    ("p_loo", "p_loo", "{:.1f}"), ("weight", "weight", "{:.2f}"),
    (f"k>{PARETO_K_THRESHOLD:g}", "n_pareto_k_high", "{}"), ("k", "n_parameters", "{}"),
    ("AIC", "aic", "{:.1f}"), ("BIC", "bic", "{:.1f}"),
)


def _cell(row, field: str, pattern: str) -> str:
    value = getattr(row, field)
    if value is None:
        return "-"
    if field == "noise":
        return ",".join(value) or "-"
    return pattern.format(value)


def table_cells(comparison: ModelComparison) -> tuple[list, list]:
    """Headings and the text of every cell (None shown as ``-``), best first."""
    return ([heading for heading, _, _ in COLUMNS],
            [[_cell(row, field, pattern) for _, field, pattern in COLUMNS]
             for row in comparison.rows])


def format_comparison(comparison: ModelComparison) -> str:
    """The comparison as an aligned text table with a heading and notes."""
    headings, cells = table_cells(comparison)
    widths = [max(len(text) for text in column) for column in zip(headings, *cells)]
    lines = [f"{len(comparison.rows)} fits of the same data ({comparison.n_data} data points"
             + (f", data sha256 {comparison.data_sha256[:12]}" if comparison.data_sha256 else "")
             + "), ranked by PSIS-LOO (best first)"]
    for line in [headings, *cells]:
        lines.append("  ".join(text.ljust(width) if index in (1, 2, 3) else text.rjust(width)
                               for index, (text, width) in enumerate(zip(line, widths))))
    lines.append("elpd_loo: expected log pointwise predictive density (higher is better), se its "
                 "standard error; elpd_diff: best minus this fit, diff_se its paired standard "
                 "error.")
    lines.append(f"k>{PARETO_K_THRESHOLD:g}: data points whose Pareto k makes the PSIS estimate "
                 "unreliable; k: varied parameters; AIC, BIC: least-squares stage, from its full "
                 "log-likelihood (lower is better).")
    for row in comparison.rows:
        lines.append(f"{row.name}: {row.result}")
    return "\n".join(lines)


def markdown_comparison(comparison: ModelComparison) -> str:
    """The comparison as a Markdown table (README, validation)."""
    headings, cells = table_cells(comparison)
    lines = ["| " + " | ".join(headings) + " |", "|" + "---|" * len(headings)]
    lines += ["| " + " | ".join(line) + " |" for line in cells]
    return "\n".join(lines)
