"""The first sections of a fit's report: ``warnings`` (status and every warning) and ``fitted`` (the
spec, the data and their preprocessing, the reachability check, the parameters and their priors)."""
from __future__ import annotations

from ..summary import TARGET_QUANTITIES, Summary
from .html import (
    _badge,
    _cell,
    _escape,
    _is_number,
    _paragraphs,
    _table,
    _text_cell,
    _value,
    format_number,
)
from .words import (
    SPREAD_ORIGIN,
    STATUS_TEXT,
    derived_meaning,
    model_description,
    model_of,
    parameter_meaning,
)

# -- section: warnings -----------------------------------------------------------------------------

def _why_infeasible(summary: Summary) -> list[str]:
    reasons = []
    for entry in summary.feasibility or []:
        if isinstance(entry, dict) and not entry.get("within_tolerance",
                                                     entry.get("feasible", True)):
            reasons.append(f"{entry.get('target', 'target')}: {entry.get('description', '')}")
    return reasons


def _status_text(summary: Summary) -> str:
    """The sentence explaining the status (an infeasible fit may or may not carry a posterior)."""
    status = summary.status
    if status == "infeasible" and summary.posterior is not None:
        return STATUS_TEXT["infeasible_with_posterior"]
    return STATUS_TEXT[status]


def _section_warnings(summary: Summary) -> str:
    status = summary.status
    title = summary.title or summary.name
    parts = [f'<section id="warnings" class="status-{_escape(status)}">',
             f"<h1>{_escape(title)}</h1>",
             (f'<p class="status">Fit <code>{_escape(summary.name)}</code> &mdash; status '
             f'<span id="status-badge">{_badge(status)}</span>. '
             f'{_escape(_status_text(summary))}</p>')]
    if status == "infeasible":
        reasons = _why_infeasible(summary)
        if reasons:
            parts.append("<p><strong>Why infeasible:</strong></p><ul>"
                         + "".join(f"<li>{_escape(reason)}</li>" for reason in reasons) + "</ul>")
    items = summary.warnings
    parts.append(f"<h2>Warnings ({len(items)})</h2>")
    if items:
        parts.append('<ul class="warnings">'
                     + "".join(f"<li>{_escape(item)}</li>" for item in items) + "</ul>")
    else:
        parts.append("<p>No warnings.</p>")
    parts.append("</section>")
    return "".join(parts)


# -- section: what was fitted ----------------------------------------------------------------------

def _features_target_html(summary: Summary, index: int, target: dict) -> str:
    base = f"targets.{index}"
    pieces = []
    for quantity in TARGET_QUANTITIES:
        if target.get(quantity) is None:
            continue
        unit = summary.unit(quantity, "derived") if quantity != "f_peak" else "model force units"
        text = (f"{_escape(derived_meaning(summary, quantity))} "
                f"{_value(summary, f'{base}.{quantity}')}")
        if target.get(f"{quantity}_sd") is not None:
            text += f" &plusmn; {_value(summary, f'{base}.{quantity}_sd')}"
        text += f" {_escape(unit)}"
        origin = target.get(f"{quantity}_sd_origin")
        if origin:
            words = SPREAD_ORIGIN.get(origin, f"spread from the {origin}")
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
        html_text += (" <span class=\"note\">(numbers written in the spec; no literature row "
                      "given)</span>")
    return html_text


def _step_html(summary: Summary, key: str, step: dict) -> str:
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
            return (f"Baseline subtracted: the mean of the {value('n_samples')} samples before the "
                    f"stimulus ({_value(summary, f'{key}.segment_ms.0')} to "
                    f"{_value(summary, f'{key}.segment_ms.1', unit='ms')}), "
                    f"{value('value')} (their standard deviation {value('sd')} is the noise "
                    "estimate).")
        return "No baseline subtracted."
    if kind == "window":
        return (f"Kept the samples from {value('start_ms')} to {value('end_ms', 'ms')} after the "
                f"stimulus ({value('n_samples')} samples).")
    if kind == "downsample":
        text = (f"Averaged blocks of {value('factor')} consecutive samples "
                f"({_escape(step.get('method', ''))}), leaving {value('n_samples')} samples")
        if step.get("dropped_samples"):
            text += f"; {value('dropped_samples')} left-over samples at the end were dropped"
        return text + "."
    if kind == "fit_samples":
        return (f"Fitted the {value('n_samples')} samples at or after the stimulus "
                f"({_escape(step.get('rule', ''))}).")
    described = ", ".join(f"{_escape(name)} = {_escape(step[name])}" for name in step
                          if name != "step")
    return f"{_escape(kind)}: {described}."


def _trace_target_html(summary: Summary, index: int, target: dict) -> str:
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
        text += (" Noise standard deviation stated in the spec: "
                 f"{_value(summary, f'{base}.noise_sd')}.")
    else:
        text += " Noise standard deviation: fitted (parameter noise_sd)."
    steps = data.get("steps") or []
    if steps:
        items = "".join(f"<li>{_step_html(summary, f'{base}.data.steps.{j}', step)}</li>"
                        for j, step in enumerate(steps))
        text += f"<br>Preprocessing, in order:<ol class=\"steps\">{items}</ol>"
        text += f"Samples fitted: {_value(summary, f'{base}.data.n_samples')}."
    return text


def _section_fitted(summary: Summary) -> str:
    spec = summary.lookup("provenance.spec") or {}
    condition = summary.condition
    parts = ['<section id="fitted">', "<h2>What was fitted</h2>"]
    if spec.get("description"):
        parts.append(_paragraphs(spec["description"]))
    facts = [("Title", _escape(summary.title or "")),
             ("Muscle", _escape(condition.muscle or "not given")),
             ("Species", _escape(condition.species or "not given"))]
    temperature = condition.temperature_c
    facts.append(("Temperature", _value(summary, "condition.temperature_c", unit="\u00b0C")
                  if temperature is not None else "not given"))
    if condition.literature:
        facts.append(("Literature row", f"<code>{_escape(condition.literature)}</code>"))
    model_text = _escape(model_description(summary))
    facts.append(("Model", model_text))
    order = summary.lookup("constraints.order") or []
    if order:
        facts.append(("Constraint", _escape(" \u2265 ".join(order)) + " (rates in this order)"))
    parts.append('<dl class="facts">'
                 + "".join(f"<dt>{name}</dt><dd>{value}</dd>" for name, value in facts)
                 + "</dl>")

    parts.append("<h3>Targets: the data</h3><ul class=\"targets\">")
    for index, target in enumerate(summary.targets):
        if not isinstance(target, dict):
            continue
        if target.get("kind") == "trace":
            parts.append(f"<li>{_trace_target_html(summary, index, target)}</li>")
        else:
            parts.append(f"<li>{_features_target_html(summary, index, target)}</li>")
    parts.append("</ul>")

    checks = [entry for entry in summary.feasibility or [] if isinstance(entry, dict)]
    if checks:
        minimum = next((entry["minimum_ratio"] for entry in checks
                        if _is_number(entry.get("minimum_ratio"))), None)
        model = model_of(summary)
        where = f" (reached when {model.boundary_description})" if (
            model is not None and model.boundary_description) else ""
        name = f"The {model.short_title}" if model is not None else "The model"
        limit = ("" if minimum is None else f"{name} can only make twitches whose "
                 f"half-relaxation time is at least about {format_number(minimum)} times the "
                 f"contraction time{where}.")
        parts.append("<h3>Can the model reach the targets?</h3>"
                     f"<p class=\"note\">{_escape(limit)}</p><ul>")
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
    for name, parameter in summary.parameters.items():
        base = f"parameters.{name}"
        prior = parameter.prior
        unit = summary.unit(name)
        if prior:
            described = prior.description or prior.dist or ""
            if prior.defaulted:
                described += " (default: none written in the spec)"
            interval = (f'<td class="num">{_value(summary, f"{base}.prior.q05")} &ndash; '
                        f'{_value(summary, f"{base}.prior.q95")}</td>')
        else:
            described, interval = "none", '<td class="num missing">\u2014</td>'
        bounds = (f'<td class="num">{_value(summary, f"{base}.min")} &ndash; '
                  f'{_value(summary, f"{base}.max")}</td>')
        varied = "varied" if parameter.vary else "fixed"
        rows.append(f"<th>{_escape(name)}</th>{_text_cell(parameter_meaning(summary, name))}"
                    f"{_text_cell(unit)}{_text_cell(described)}{interval}{bounds}"
                    f"{_cell(summary, f'{base}.value')}{_text_cell(varied)}")
    parts.append("<div class=\"block\"><h3>Parameters and priors</h3><p class=\"note\">The prior "
                 "says what was assumed about a parameter before seeing the data; the 90 % prior "
                 "interval runs from its 5th to its 95th percentile. The fit never leaves the "
                 "bounds. The start value is where least squares starts (for a fixed parameter: "
                 "the value used).</p>")
    parts.append(_table(["parameter", "meaning", "unit", "prior", "90 % prior interval", "bounds",
                         "start / fixed value", "varied?"], rows, table_id="priors") + "</div>")
    parts.append("</section>")
    return "".join(parts)
