"""The estimate sections of a fit's report: ``least-squares`` (values, standard errors, goodness of
fit) and ``posterior`` (medians and 90 % intervals, the twitch features against the targets)."""
from __future__ import annotations

from ..summary import Summary
from .fitted import why_infeasible
from .html import cell_html, escape_html, table_html, text_cell, value_html
from .words import derived_meaning

# -- section: least squares ------------------------------------------------------------------------

def section_least_squares(summary: Summary) -> str:
    least = summary.least_squares
    parts = ['<section id="least-squares">', "<h2>Least-squares fit</h2>",
             ("<p class=\"lead\">The parameter values that bring the model closest to the targets "
             "(residuals weighted by the stated spreads), from several seeded starts. Standard "
             "errors come from the curvature of the fit at its optimum; a dash means the fit could "
             "not estimate them (for example when there are no more data than varied "
             "parameters).</p>")]
    rows = []
    for name in (least.get("parameters") or {}):
        base = f"least_squares.parameters.{name}"
        rows.append(f"<th>{escape_html(name)}</th>{cell_html(summary, f'{base}.value')}"
                    f"{cell_html(summary, f'{base}.stderr')}{text_cell(summary.data_unit(name))}")
    parts.append(table_html(["parameter", "value", "standard error", "unit"], rows,
                        table_id="least-squares-table"))
    statistics = [
        ("chisqr", "chi-square", "sum of squared residuals, each in units of its spread"),
        ("redchi", "reduced chi-square", ("chi-square per degree of freedom (data minus varied "
                                         "parameters); about 1 when the model matches the data to "
                                         "within their spread; undefined with no degrees of "
                                         "freedom")),
        ("aic", "AIC", ("Akaike information criterion, for comparing models on the same data "
                       "(lower is better)")),
        ("bic", "BIC", "Bayesian information criterion, likewise"),
        ("n_data", "data points", "number of residuals"),
        ("n_varied", "varied parameters", ""),
        ("n_starts", "starts", "seeded start points of the optimiser"),
    ]
    rows = [f"<th>{escape_html(label)}</th>{cell_html(summary, f'least_squares.{key}')}"
            f"{text_cell(meaning)}" for key, label, meaning in statistics if key in least]
    parts.append(table_html(["statistic", "value", "meaning"], rows,
                        table_id="least-squares-statistics"))
    success = least.get("success")
    parts.append(f"<p>Optimiser: {escape_html(least.get('method', ''))}; "
                 f"{'succeeded' if success else 'did not report success'}: "
                 f"&ldquo;{escape_html(least.get('message', ''))}&rdquo;.</p>")
    parts.append("</section>")
    return "".join(parts)


# -- section: posterior ----------------------------------------------------------------------------

def _target_cell(summary: Summary, quantity: str) -> str:
    pieces = []
    for index, target in enumerate(summary.targets):
        if (not isinstance(target, dict) or target.get("kind") == "trace"
                or target.get(quantity) is None):
            continue
        text = value_html(summary, f"targets.{index}.{quantity}")
        if target.get(f"{quantity}_sd") is not None:
            text += f" &plusmn; {value_html(summary, f'targets.{index}.{quantity}_sd')}"
        pieces.append(text)
    if not pieces:
        return '<td class="num missing">\u2014</td>'
    return '<td class="num">' + "<br>".join(pieces) + "</td>"


def section_posterior(summary: Summary) -> str:
    posterior = summary.posterior
    parts = ['<section id="posterior">', "<h2>Posterior</h2>"]
    if posterior is None:
        reason = ("the targets are infeasible" if summary.status == "infeasible"
                  else "it was not sampled")
        parts.append(f"<p><strong>No posterior was sampled</strong> because {reason}.</p>")
        reasons = why_infeasible(summary)
        if reasons:
            parts.append("<ul>" + "".join(f"<li>{escape_html(reason)}</li>" for reason in reasons)
                         + "</ul>")
        parts.append("<p>The table below compares the targets with the least-squares prediction "
                     "only.</p>")
    else:
        parts.append("<p class=\"lead\">The posterior combines the data with the priors. Its "
                     "median and 90 % interval (5th to 95th percentile of the draws) say what each "
                     "parameter can be, given both. Mean and standard deviation are shown for "
                     "completeness; for skewed distributions the median and interval are the "
                     "better summary.</p>")
        if summary.status == "not_converged":
            parts.append("<p><strong>The chain did not converge: treat these numbers as "
                         "provisional.</strong></p>")
        rows = []
        for name in posterior.get("parameters") or {}:
            base = f"posterior.parameters.{name}"
            rows.append(f"<th>{escape_html(name)}</th>{cell_html(summary, f'{base}.median')}"
                        f"{cell_html(summary, f'{base}.q05')}{cell_html(summary, f'{base}.q95')}"
                        f"{cell_html(summary, f'{base}.mean')}{cell_html(summary, f'{base}.sd')}"
                        f"{text_cell(summary.data_unit(name))}{cell_html(summary, f'{base}.n')}")
        parts.append(table_html(["parameter", "median", "q05", "q95", "mean", "sd", "unit",
                                 "draws"], rows, table_id="posterior-parameters"))
    derived_names = list((posterior or {}).get("derived") or {})
    for name in summary.least_squares_derived or {}:
        if name not in derived_names:
            derived_names.append(name)
    rows = []
    for name in derived_names:
        base = f"posterior.derived.{name}"
        if posterior is not None and name in posterior.get("derived", {}):
            posterior_cells = (f"{cell_html(summary, f'{base}.median')}"
                               f"{cell_html(summary, f'{base}.q05')}"
                               f"{cell_html(summary, f'{base}.q95')}")
        else:
            posterior_cells = '<td class="missing" colspan="3">not sampled</td>'
        rows.append(f"<th>{escape_html(derived_meaning(summary, name))}</th>"
                    f"{text_cell(summary.unit(name, 'derived'))}{_target_cell(summary, name)}"
                    f"{cell_html(summary, f'least_squares_derived.{name}')}{posterior_cells}")
    if rows:
        parts.append("<div class=\"block\"><h3>Twitch features and derived quantities against the "
                     "targets</h3>" + table_html(["quantity", "unit", "target \u00b1 spread",
                                              "least squares", "posterior median", "q05", "q95"],
                                             rows, table_id="derived")
                     + "</div>")
    parts.append("</section>")
    return "".join(parts)


