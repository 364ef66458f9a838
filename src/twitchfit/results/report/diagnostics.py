"""The closing sections of a fit's report: ``diagnostics`` (convergence of the sampler; what the
data determined and what came from the prior) and ``provenance`` (what is needed to reproduce the
fit)."""
from __future__ import annotations

import math

from ..summary import Summary
from .fitted import step_html
from .html import (
    _weights_text,
    cell_html,
    escape_html,
    format_number,
    is_number,
    table_html,
    text_cell,
    value_html,
)

# -- section: diagnostics --------------------------------------------------------------------------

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
        return ("partly determined: the data constrain it, but its posterior is still more than "
                "half as wide as its prior")
    return ("partly determined: it lies in a direction the data leave open, but its posterior is "
            "much narrower than its prior (the prior and the constraints do the rest)")


def fitted_log_scale(summary: Summary) -> dict:
    """Whether each parameter of the fit was fitted in its logarithm (from the model's
    vocabulary and the parameter's lower bound, as the spec reader decides it)."""
    from ...inputs.spec_types import default_log_scale, parameter_vocabulary
    from ...model.registry import get_model

    try:
        vocabulary = parameter_vocabulary(get_model(summary.model))
    except KeyError:  # a model this version does not know: every name as log
        return {}
    out = {}
    for name, parameter in (summary.parameters or {}).items():
        low = getattr(parameter, "min", None)
        if name in vocabulary:
            out[name] = default_log_scale(vocabulary[name], low if is_number(low) else 0.0)
    return out


def section_diagnostics(summary: Summary) -> str:
    diagnostics = summary.diagnostics
    parts = ['<section id="diagnostics">', "<h2>Diagnostics</h2>",
             "<h3>Convergence of the sampler</h3>"]
    if diagnostics is None:
        parts.append("<p>No posterior was sampled, so there is nothing to check.</p>")
    else:
        mcmc = summary.lookup("provenance.spec.mcmc") or {}
        converged = bool(diagnostics.get("converged"))
        rule = ""
        if mcmc.get("min_tau_multiple") is not None:
            multiple = value_html(summary, "provenance.spec.mcmc.min_tau_multiple")
            rule = (f" The rule: the chain is at least {multiple} times the longest "
                    "autocorrelation time, and that estimate changed by less than "
                    f"{value_html(summary, 'provenance.spec.mcmc.tau_rtol')} (relative) since the "
                    "last check.")
        verdict = ("PASS: the sampler met its convergence rule." if converged else
                   "FAIL: the sampler did not meet its convergence rule; the posterior is not "
                   "reliable.")
        parts.append('<p><span id="convergence-verdict" class="verdict '
                     f'{"pass" if converged else "fail"}">'
                     f"{escape_html(verdict)}</span></p><p class=\"note\">The chain is "
                     f"{value_html(summary, 'diagnostics.chain_length_in_tau')} autocorrelation "
                     f"times long.{rule} The autocorrelation time tau is the number of steps "
                     "after which a walker has forgotten where it was; the effective sample size "
                     "(ESS) is the number of independent draws the chain is worth.</p>")
        rows = []
        for name in diagnostics.get("tau") or {}:
            rows.append(f"<th>{escape_html(name)}</th>"
                        f"{cell_html(summary, f'diagnostics.tau.{name}')}"
                        f"{cell_html(summary, f'diagnostics.ess.{name}')}")
        parts.append(table_html(["parameter", "autocorrelation time tau (steps)",
                             "effective sample size"],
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
        rows = [f"<th>{escape_html(label)}</th>{cell_html(summary, f'diagnostics.{key}')}"
                for key, label in settings if key in diagnostics]
        rows.append(f"<th>converged</th><td>{'yes' if converged else 'no'}</td>")
        parts.append(table_html(["quantity", "value"], rows, table_id="convergence-run"))

    identifiability = summary.identifiability
    comparisons = summary.prior_vs_posterior
    parts.append("<h3>What the data determined, and what came from the prior</h3>")
    parts.append("<p class=\"note\">Two checks. (1) Local: at the least-squares optimum, the data "
                 "fix some combinations (directions) of the log parameters tightly and others not "
                 "at all; a direction counts as determined when the data fix it to better than "
                 f"{escape_html(format_number(identifiability.get('threshold_sd_log')))} in log "
                 "units (a factor e). (2) Global: the posterior 90 % interval compared with the "
                 "prior's; a posterior wider than half its prior means the answer came mostly from "
                 "the prior.</p>")
    directions = identifiability.get("directions") or []
    undetermined = identifiability.get("undetermined") or []
    log_scale = fitted_log_scale(summary)
    if directions:
        items = []
        for index, direction in enumerate(directions):
            weights = _weights_text(direction.get("weights") or {}, log_scale=log_scale)
            sd_log = direction.get("sd_log")
            threshold = identifiability.get("threshold_sd_log")
            free = direction in undetermined or sd_log is None or (
                is_number(threshold) and sd_log > threshold)
            singular = value_html(summary, f"identifiability.directions.{index}.singular_value")
            if sd_log is None:
                how = ("<strong>not determined by the data at all</strong> (singular value "
                       f"{singular}): here the answer comes from the prior")
            else:
                factor = f", a factor {math.exp(sd_log):.4g}" if sd_log < 20 else ""
                key = f"identifiability.directions.{index}.sd_log"
                spread = (f"&plusmn;{value_html(summary, key)}"
                          f" in log units{factor}; singular value {singular}")
                how = (f"<strong>barely determined by the data</strong> (only to {spread}): here "
                       "the answer comes from the prior"
                       if free else f"determined by the data, to {spread}")
            items.append(f"<li>Direction <code>{escape_html(weights)}</code>: {how}.</li>")
        parts.append("<ul>" + "".join(items) + "</ul>")
    rows = []
    names = list((identifiability.get("parameters") or {}).keys())
    names += [name for name in comparisons if name not in names]
    for name in names:
        local = (identifiability.get("parameters") or {}).get(name) or {}
        comparison = comparisons.get(name)
        determined = local.get("determined_by_data")
        from_prior = ("—" if comparison is None
                      else ("yes" if comparison.get("from_prior") else "no"))
        rows.append(
            f"<th>{escape_html(name)}</th>"
            f"{text_cell('—' if determined is None else ('yes' if determined else 'no'))}"
            f"{cell_html(summary, f'identifiability.parameters.{name}.undetermined_weight')}"
            f"{cell_html(summary, f'prior_vs_posterior.{name}.width_ratio')}"
            f"{text_cell(from_prior)}"
            f"<td><strong>{escape_html(_verdict(name, identifiability, comparison))}</strong></td>")
    if rows:
        parts.append(table_html(["parameter", "determined locally by the data?",
                             "weight in undetermined directions", "posterior / prior 90 % width",
                             "answer mostly from the prior?", "verdict"], rows,
                            table_id="identifiability"))
    if directions:
        # the parameters actually fitted as they are, not "onset and baseline" in every fit
        linear = [name for name in (identifiability.get("parameters") or {})
                  if not log_scale.get(name, True)]
        measure = (f" ({' and '.join(linear)} in units of "
                   f"{'its' if len(linear) == 1 else 'their'} prior sd)" if linear else "")
        parts.append("<p class=\"note\">Note: directions in log-parameter space"
                     f"{escape_html(measure)} that the data determine to within sd_log = 1/s; "
                     "sd_log &gt; 1 (a factor e" + (", or one prior sd" if linear else "")
                     + ") means the data leave that direction to the prior.</p>")
    parts.append("</section>")
    return "".join(parts)


# -- section: provenance ---------------------------------------------------------------------------

def section_provenance(summary: Summary) -> str:
    provenance = summary.provenance
    spec = provenance.spec or {}
    parts = ['<section id="provenance">', "<h2>Provenance</h2>",
             ("<p class=\"lead\">What is needed to reproduce this fit. The report itself is made "
             "from <code>summary.json</code> (and the figures and draws) in the result "
             "folder.</p>")]
    facts = [("twitchfit version", escape_html(provenance.twitchfit_version or "unknown")),
             ("Spec file", f"<code>{escape_html(provenance.spec_path or '')}</code>"),
             ("Spec SHA-256", f"<code>{escape_html(provenance.spec_sha256 or '')}</code>"),
             ("Least-squares seed", value_html(summary, "provenance.least_squares_seed")),
             ("Sampler seed", value_html(summary, "provenance.mcmc_seed"))]
    least = spec.get("least_squares") or {}
    if least:
        facts.append(("Least-squares settings",
                      (f"method {escape_html(least.get('method', ''))}, "
                      f"{value_html(summary, 'provenance.spec.least_squares.n_starts')} starts")))
    mcmc = spec.get("mcmc") or {}
    if mcmc:
        facts.append(("Sampler settings",
                      (f"emcee, {value_html(summary, 'provenance.spec.mcmc.nwalkers')} walkers, at "
                      f"most {value_html(summary, 'provenance.spec.mcmc.max_steps')} steps, "
                      "convergence checked every "
                      f"{value_html(summary, 'provenance.spec.mcmc.check_every')} steps")))
    parts.append('<dl class="facts">'
                 + "".join(f"<dt>{name}</dt><dd>{value}</dd>" for name, value in facts)
                 + "</dl>")
    files = provenance.data_files
    if files:
        rows = [f"<td><code>{escape_html(entry.get('path'))}</code></td>"
                f"<td><code>{escape_html(entry.get('sha256'))}</code></td>" for entry in files]
        parts.append("<h3>Data files</h3>" + table_html(["file", "SHA-256"], rows,
                                                    table_id="data-files"))
        preprocessing = provenance.preprocessing
        for index, entry in enumerate(preprocessing):
            steps = entry.get("steps") or []
            items = "".join(
                f"<li>{step_html(summary, f'provenance.preprocessing.{index}.steps.{j}', step)}"
                "</li>" for j, step in enumerate(steps))
            parts.append(f"<p>Preprocessing of <code>{escape_html(entry.get('target'))}</code>:</p>"
                         f"<ol class=\"steps\">{items}</ol>")
    else:
        parts.append("<p>No data files: the targets are numbers written in the spec or taken from "
                     "the literature table shipped with twitchfit.</p>")
    parts.append("</section>")
    return "".join(parts)


