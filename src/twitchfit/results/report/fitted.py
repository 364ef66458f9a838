"""The first sections of a fit's report: ``warnings`` (status and every warning) and ``fitted`` (the
spec, the data and their preprocessing, the reachability check, the parameters and their priors)."""
from __future__ import annotations

from ..summary import TARGET_QUANTITIES, Summary
from .html import (
    _paragraphs,
    badge_html,
    cell_html,
    escape_html,
    format_number,
    is_number,
    table_html,
    text_cell,
    value_html,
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

def why_infeasible(summary: Summary) -> list[str]:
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


def checks_html(summary: Summary) -> str:
    """The checks of a fit, failed ones first, each with its sentence, value and threshold (traced
    to the summary by ``data-key``); an empty string for a summary without checks."""
    if not summary.checks:
        return ""
    failed = [(index, entry) for index, entry in enumerate(summary.checks) if not entry.passed]
    passed = [(index, entry) for index, entry in enumerate(summary.checks) if entry.passed]
    items = []
    for index, entry in failed + passed:
        state = "failed" if not entry.passed else "passed"
        items.append(f'<li class="{state}" id="check-{index}" '
                     f'data-check="{escape_html(entry.name)}">'
                     f'<strong>{state}</strong> <code>{escape_html(entry.name)}</code> '
                     f'{escape_html(entry.sentence)} <span class="note">(value '
                     f'{value_html(summary, f"checks.{index}.value")}, threshold '
                     f'{value_html(summary, f"checks.{index}.threshold")})</span></li>')
    heading = (f"<h2>Checks: {len(failed)} failed of {len(summary.checks)}</h2>")
    return f'{heading}<ul class="checks" id="checks">{"".join(items)}</ul>'


def section_warnings(summary: Summary) -> str:
    status = summary.status
    title = summary.title or summary.name
    parts = [f'<section id="warnings" class="status-{escape_html(status)}">',
             f"<h1>{escape_html(title)}</h1>",
             (f'<p class="status">Fit <code>{escape_html(summary.name)}</code> &mdash; status '
             f'<span id="status-badge">{badge_html(status)}</span>. '
             f'{escape_html(_status_text(summary))}</p>')]
    if status == "infeasible":
        reasons = why_infeasible(summary)
        if reasons:
            parts.append("<p><strong>Why infeasible:</strong></p><ul>"
                         + "".join(f"<li>{escape_html(reason)}</li>" for reason in reasons)
                         + "</ul>")
    parts.append(checks_html(summary))
    items = summary.warnings
    parts.append(f"<h2>Warnings ({len(items)})</h2>")
    if items:
        parts.append('<ul class="warnings">'
                     + "".join(f"<li>{escape_html(item)}</li>" for item in items) + "</ul>")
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
        text = (f"{escape_html(derived_meaning(summary, quantity))} "
                f"{value_html(summary, f'{base}.{quantity}')}")
        if target.get(f"{quantity}_sd") is not None:
            text += f" &plusmn; {value_html(summary, f'{base}.{quantity}_sd')}"
        text += f" {escape_html(unit)}"
        origin = target.get(f"{quantity}_sd_origin")
        if origin:
            words = SPREAD_ORIGIN.get(origin, f"spread from the {origin}")
            text += f" <span class=\"note\">({escape_html(words)})</span>"
        pieces.append(text)
    html_text = f"<strong>Twitch features</strong> (target {index}): " + "; ".join(pieces) + "."
    if target.get("literature"):
        html_text += ("<br>Taken from Table 1 of Neidhard-Doll et al. (2004) (the literature table "
                      "shipped with twitchfit), row "
                      f"<code>{escape_html(target['literature'])}</code>")
        if target.get("source"):
            html_text += f": {escape_html(str(target['source']).rstrip('.'))}"
        html_text += "."
    elif target.get("source"):
        html_text += f"<br>Source: {escape_html(str(target['source']).rstrip('.'))}."
    else:
        html_text += (" <span class=\"note\">(numbers written in the spec; no literature row "
                      "given)</span>")
    return html_text


def step_html(summary: Summary, key: str, step: dict) -> str:
    """One preprocessing step of a trace in words, numbers traceable."""
    kind = step.get("step")

    def value(name, unit=None):
        return value_html(summary, f"{key}.{name}", unit=unit)

    if kind == "stimulus":
        origin = step.get("from")
        text = f"Time zero set at the stimulus, at {value('time_ms', 'ms')} on the record's clock"
        if origin:
            text += f" (taken from the {escape_html(origin)})"
        if step.get("file_time_ms") is not None:
            text += f"; the file itself marks the stimulus at {value('file_time_ms', 'ms')}"
        return text + "."
    if kind == "baseline":
        if step.get("method") == "pre-stimulus mean":
            return (f"Baseline subtracted: the mean of the {value('n_samples')} samples before the "
                    f"stimulus ({value_html(summary, f'{key}.segment_ms.0')} to "
                    f"{value_html(summary, f'{key}.segment_ms.1', unit='ms')}), "
                    f"{value('value')} (their standard deviation {value('sd')} is the noise "
                    "estimate).")
        return "No baseline subtracted."
    if kind == "window":
        text = (f"Kept the samples from {value('start_ms')} to {value('end_ms', 'ms')} after the "
                f"stimulus ({value('n_samples')} samples)")
        if step.get("requested_ms"):
            text += (f"; the spec asked for {value_html(summary, f'{key}.requested_ms.0')} to "
                     f"{value_html(summary, f'{key}.requested_ms.1', unit='ms')}, which reaches "
                     "past the record, so the window was clipped to it")
        return text + "."
    if kind == "artifacts":
        parts = []
        if step.get("trailing_zero_rows"):
            parts.append(f"{value('trailing_zero_rows')} final row(s) exactly zero in every "
                         "column (an export artifact)")
        if step.get("spikes_ms"):
            times = ", ".join(value_html(summary, f"{key}.spikes_ms.{i}")
                              for i in range(len(step["spikes_ms"])))
            parts.append(f"{len(step['spikes_ms'])} single-sample spike(s) at {times} ms "
                         f"(robust pre-stimulus noise sd {value('noise_sd')}; rule: "
                         f"{escape_html(step.get('rule', ''))})")
        return f"Dropped {' and '.join(parts)}."
    if kind == "downsample":
        text = (f"Averaged blocks of {value('factor')} consecutive samples "
                f"({escape_html(step.get('method', ''))}), leaving {value('n_samples')} samples")
        if step.get("dropped_samples"):
            text += f"; {value('dropped_samples')} left-over samples at the end were dropped"
        return text + "."
    if kind == "fit_samples":
        return (f"Fitted the {value('n_samples')} samples at or after the stimulus "
                f"({escape_html(step.get('rule', ''))}).")
    described = ", ".join(f"{escape_html(name)} = {escape_html(step[name])}" for name in step
                          if name != "step")
    return f"{escape_html(kind)}: {described}."


_NOISE_NAMES = {"white": "white (independent Gaussian)",
                "ar1": "AR(1) (noise_sd is the innovation sd, noise_ar1 the lag-1 coefficient)",
                "ar": "AR(p) (noise_sd is the innovation sd; the coefficients, per fitted sample, "
                      "are estimated from the pre-stimulus segment and held fixed)"}


def _noise_html(summary: Summary, index: int, target: dict) -> str:
    """The trace's noise model, why it was chosen, and the residual check of the fit."""
    noise = target.get("noise")
    if not isinstance(noise, dict):
        return ""
    model = noise.get("model", "")
    text = (f"<br>Noise model: {escape_html(_NOISE_NAMES.get(model, model))}; "
            f"{escape_html(noise.get('reason', ''))}.")
    if model == "ar" and isinstance(noise.get("coefficients"), list):
        listed = ", ".join(f"{float(value):.4g}" for value in noise["coefficients"])
        text += (f" AR({int(noise.get('order', len(noise['coefficients'])))}) coefficients "
                 f"a_1..a_p: {escape_html(listed)}.")
    checks = summary.lookup("least_squares.residual_diagnostics") or []
    for check in checks:
        if not isinstance(check, dict) or check.get("target") != f"targets[{index}]":
            continue
        test = check.get("ljung_box") or {}
        lags = test.get("autocorrelation") or []
        if test.get("statistic") is None or test.get("p_value") is None or not lags:
            continue
        verdict = ("no correlation left" if check.get("passed")
                   else "correlation the noise model does not describe: intervals too narrow")
        residuals = escape_html(check.get("residuals"))
        text += (f" Residual check at the least-squares optimum ({residuals}"
                 f", {int(check.get('n', 0))} samples): lag-1 autocorrelation {lags[0]:.3f}, "
                 f"Ljung-Box Q {test['statistic']:.1f} on {int(test.get('dof', 0))} dof up to lag "
                 f"{int(test.get('max_lag', 0))}, p {test['p_value']:.3g}: "
                 f"{escape_html(verdict)}.")
    return text


def _trace_target_html(summary: Summary, index: int, target: dict) -> str:
    base = f"targets.{index}"
    data = target.get("data") or {}
    signal = target.get("signal", "signal")
    text = (f"<strong>Recorded {escape_html(signal)} trace</strong> (target {index}): file "
            f"<code>{escape_html(data.get('source') or target.get('path'))}</code> "
            f"({escape_html(target.get('format', ''))}")
    if target.get("format") == "csv":
        text += (f"; time column <code>{escape_html(target.get('time_column'))}</code> in "
                 f"{escape_html(target.get('time_unit'))}, signal column "
                 f"<code>{escape_html(target.get('signal_column'))}</code>")
    elif target.get("channel"):
        text += f"; channel <code>{escape_html(target.get('channel'))}</code>"
    text += (f"), unit {escape_html(data.get('unit', 'unspecified'))}.<br>SHA-256 "
             f"<code>{escape_html(data.get('sha256'))}</code>.")
    if target.get("noise_sd") is not None:
        text += (" Noise standard deviation stated in the spec: "
                 f"{value_html(summary, f'{base}.noise_sd')}.")
    else:
        text += " Noise standard deviation: fitted (parameter noise_sd)."
    text += _noise_html(summary, index, target)
    steps = data.get("steps") or []
    if steps:
        items = "".join(f"<li>{step_html(summary, f'{base}.data.steps.{j}', step)}</li>"
                        for j, step in enumerate(steps))
        text += f"<br>Preprocessing, in order:<ol class=\"steps\">{items}</ol>"
        # without a window the fit uses the samples at or after the stimulus (its last step),
        # fewer than the preprocessed record's data.n_samples, which include the pre-stimulus
        # segment: one number, the one the likelihood sees
        fitted = [j for j, step in enumerate(steps) if step.get("step") == "fit_samples"]
        if fitted:
            count = value_html(summary, f"{base}.data.steps.{fitted[-1]}.n_samples")
            before = data.get("n_samples", 0) - steps[fitted[-1]].get("n_samples", 0)
            text += (f"Samples fitted: {count} (at or after the stimulus"
                     + (f"; the {before} before it served only for the baseline and the noise "
                        "estimate" if before > 0 else "") + ").")
        else:
            text += (f"Samples fitted: {value_html(summary, f'{base}.data.n_samples')} (the "
                     "window after preprocessing).")
    return text


def _temperature_model_text(temperature: dict) -> str:
    """One line on a multi-condition fit's temperature model (its spec's ``[temperature]``)."""
    rates = ", ".join(str(rate) for rate in temperature.get("rates") or [])
    form = ("k(T) = k(T_ref) Q10^((T - T_ref)/10)" if temperature.get("form") == "q10"
            else "k(T) = k(T_ref) exp(-E_a/R (1/T - 1/T_ref))")
    each = "one coefficient shared by" if temperature.get("shared") else "a coefficient for each of"
    return (f"{form}, {each} {rates}; the fitted rates are those at T_ref = "
            f"{temperature.get('reference_c')} \u00b0C; twitchfit predict gives them at any "
            "temperature")


def _target_condition_html(spec: dict, index: int) -> str:
    """`` At T °C. Recording R. Own parameters: ...`` for a target of a multi-condition fit (its
    temperature, recording and per-condition copies), else nothing."""
    def entry(key: str) -> dict:
        return spec.get(key) if isinstance(spec.get(key), dict) else {}

    text = ""
    values = entry("temperature").get("target_temperatures_c") or []
    if index < len(values) and is_number(values[index]):
        text += f" At {values[index]:g} \u00b0C."
    recordings = entry("pooling").get("target_recordings") or []
    if index < len(recordings) and isinstance(recordings[index], str):
        text += f" Recording <code>{escape_html(recordings[index])}</code>."
    own = [copies["target_copies"][index] for copies in entry("per_condition").values()
           if isinstance(copies, dict) and index < len(copies.get("target_copies") or [])]
    if own:
        text += " Own parameters: " + ", ".join(f"<code>{escape_html(str(name))}</code>"
                                                for name in own) + "."
    return text


def _per_condition_text(per_condition: dict) -> str:
    """One line on a fit's per-condition parameters (its spec's ``per``)."""
    return "; ".join(f"{name}: one per {entry.get('per')} ({', '.join(entry.get('copies') or [])})"
                     for name, entry in per_condition.items() if isinstance(entry, dict))


def section_fitted(summary: Summary) -> str:
    spec = summary.lookup("provenance.spec") or {}
    condition = summary.condition
    parts = ['<section id="fitted">', "<h2>What was fitted</h2>"]
    if spec.get("description"):
        parts.append(_paragraphs(spec["description"]))
    facts = [("Title", escape_html(summary.title or "")),
             ("Muscle", escape_html(condition.muscle or "not given")),
             ("Species", escape_html(condition.species or "not given"))]
    temperature = condition.temperature_c
    facts.append(("Temperature", value_html(summary, "condition.temperature_c", unit="\u00b0C")
                  if temperature is not None else "not given"))
    if condition.literature:
        facts.append(("Literature row", f"<code>{escape_html(condition.literature)}</code>"))
    temperature_model = spec.get("temperature") if isinstance(spec.get("temperature"), dict) else {}
    if temperature_model:
        facts.append(("Temperature model", escape_html(_temperature_model_text(temperature_model))))
    if isinstance(spec.get("per_condition"), dict):
        facts.append(("Per condition", escape_html(_per_condition_text(spec["per_condition"]))))
    model_text = escape_html(model_description(summary))
    facts.append(("Model", model_text))
    order = summary.lookup("constraints.order") or []
    if order:
        facts.append(("Constraint", escape_html(" \u2265 ".join(order)) + " (rates in this order)"))
    parts.append('<dl class="facts">'
                 + "".join(f"<dt>{name}</dt><dd>{value}</dd>" for name, value in facts)
                 + "</dl>")

    parts.append("<h3>Targets: the data</h3><ul class=\"targets\">")
    for index, target in enumerate(summary.targets):
        if not isinstance(target, dict):
            continue
        described = (_trace_target_html(summary, index, target) if target.get("kind") == "trace"
                     else _features_target_html(summary, index, target))
        parts.append(f"<li>{described}{_target_condition_html(spec, index)}</li>")
    parts.append("</ul>")

    checks = [entry for entry in summary.feasibility or [] if isinstance(entry, dict)]
    if checks:
        minimum = next((entry["minimum_ratio"] for entry in checks
                        if is_number(entry.get("minimum_ratio"))), None)
        model = model_of(summary)
        where = f" (reached when {model.boundary_description})" if (
            model is not None and model.boundary_description) else ""
        name = f"The {model.short_title}" if model is not None else "The model"
        limit = ("" if minimum is None else f"{name} can only make twitches whose "
                 f"half-relaxation time is at least about {format_number(minimum)} times the "
                 f"contraction time{where}.")
        parts.append("<h3>Can the model reach the targets?</h3>"
                     f"<p class=\"note\">{escape_html(limit)}</p><ul>")
        for index, entry in enumerate(checks):
            verdict = "reachable" if entry.get("feasible") else "not reachable"
            text = (f"<li>{escape_html(entry.get('target', ''))}: <strong>{verdict}</strong>: "
                    f"ratio t_1/2 / t_c = {value_html(summary, f'feasibility.{index}.ratio')}, "
                    f"minimum {value_html(summary, f'feasibility.{index}.minimum_ratio')}.")
            if not entry.get("feasible"):
                text += f" {escape_html(entry.get('description', ''))}."
                if entry.get("within_tolerance"):
                    text += (" The shortfall is within the tolerance of the stated spreads, so the "
                             "posterior was still sampled.")
            parts.append(text + "</li>")
        parts.append("</ul>")

    rows = []
    for name, parameter in summary.parameters.items():
        base = f"parameters.{name}"
        prior = parameter.prior
        unit = summary.data_unit(name)
        if prior:
            described = prior.description or prior.dist or ""
            if prior.defaulted:
                described += " (default: none written in the spec)"
            interval = (f'<td class="num">{value_html(summary, f"{base}.prior.q05")} &ndash; '
                        f'{value_html(summary, f"{base}.prior.q95")}</td>')
        else:
            described, interval = "none", '<td class="num missing">\u2014</td>'
        bounds = (f'<td class="num">{value_html(summary, f"{base}.min")} &ndash; '
                  f'{value_html(summary, f"{base}.max")}</td>')
        varied = "varied" if parameter.vary else "fixed"
        rows.append(f"<th>{escape_html(name)}</th>{text_cell(parameter_meaning(summary, name))}"
                    f"{text_cell(unit)}{text_cell(described)}{interval}{bounds}"
                    f"{cell_html(summary, f'{base}.value')}{text_cell(varied)}")
    parts.append("<div class=\"block\"><h3>Parameters and priors</h3><p class=\"note\">The prior "
                 "says what was assumed about a parameter before seeing the data; the 90 % prior "
                 "interval runs from its 5th to its 95th percentile. The fit never leaves the "
                 "bounds. The start value is where least squares starts (for a fixed parameter: "
                 "the value used).</p>")
    parts.append(table_html(["parameter", "meaning", "unit", "prior", "90 % prior interval",
                             "bounds", "start / fixed value", "varied?"], rows, table_id="priors")
                 + "</div>")
    parts.append("</section>")
    return "".join(parts)
