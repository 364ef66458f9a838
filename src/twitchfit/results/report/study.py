"""The HTML report of a calibration study (:mod:`twitchfit.fit.calibration`): simulation-based
calibration or parameter recovery, from the study's plain-JSON summary."""
from __future__ import annotations

from pathlib import Path

from .html import (
    cell_html,
    document_html,
    escape_html,
    figure_html,
    table_html,
    text_cell,
    value_html,
)

#: Below this Bonferroni-corrected p-value an SBC study is reported as failing its uniformity test.
STUDY_ALARM_P = 0.01


def _study_verdict(summary: dict) -> str:
    if summary["study"] == "sbc":
        p_value = summary["uniformity"]["bonferroni_p_value"]
        if p_value is None:
            return "<p><strong>No replicate produced a posterior: nothing to judge.</strong></p>"
        ok = p_value >= STUDY_ALARM_P
        text = ("the ranks are consistent with uniform: the posterior is calibrated on this spec's "
                "prior"
                if ok else "the ranks are not uniform: the intervals do not mean what they say")
        badge = '<span class="badge badge-ok">pass</span>' if ok else \
            '<span class="badge badge-infeasible">FAIL</span>'
        return (f"<p>{badge} {text} "
                f"(smallest chi-square p-value x {len(summary['parameters'])} parameters = "
                f"{value_html(summary, 'uniformity.bonferroni_p_value')}; alarm below "
                f"{STUDY_ALARM_P:g}).</p>")
    return ("<p class=\"note\">Recovery at one fixed truth: with an informative prior the coverage "
            "need not be nominal (the prior pulls the answer); simulation-based calibration is the "
            "exact check.</p>")


def _study_rows(summary: dict) -> tuple[list[str], list[str]]:
    rows = []
    if summary["study"] == "sbc":
        header = ["parameter", "chi-square", "dof", "p-value", "50 % coverage", "p",
                  "90 % coverage", "p"]
        for name in summary["parameters"]:
            key = f"parameters.{name}"
            rows.append(text_cell(name) + cell_html(summary, f"{key}.histogram.chi_square")
                        + cell_html(summary, f"{key}.histogram.dof")
                        + cell_html(summary, f"{key}.histogram.p_value")
                        + cell_html(summary, f"{key}.coverage.50.observed")
                        + cell_html(summary, f"{key}.coverage.50.p_value")
                        + cell_html(summary, f"{key}.coverage.90.observed")
                        + cell_html(summary, f"{key}.coverage.90.p_value"))
        return header, rows
    header = ["parameter", "truth", "mean median", "bias", "bias s.e.", "relative bias", "rmse",
              "mean posterior sd", "50 % coverage", "90 % coverage", "p"]
    for name in summary["parameters"]:
        key = f"parameters.{name}"
        rows.append(text_cell(name) + "".join(cell_html(summary, f"{key}.{field}") for field in (
            "truth", "mean_median", "bias", "bias_se", "relative_bias", "rmse", "mean_posterior_sd",
            "coverage.50.observed", "coverage.90.observed", "coverage.90.p_value")))
    return header, rows


def render_study_report(summary: dict, figure_png: bytes) -> str:
    """The HTML report of a calibration study (:mod:`twitchfit.fit.calibration`), as text."""
    study = "Simulation-based calibration" if summary["study"] == "sbc" else "Parameter recovery"
    statuses = ", ".join(f"{count} {status}"
                         for status, count in sorted(summary["statuses"].items()))
    header, rows = _study_rows(summary)
    failed = [r for r in summary["replicates"] if r["status"] == "failed"]
    sbc = summary["study"] == "sbc"
    caption = ("p-values: chi-square test of a uniform rank histogram; binomial test of the "
               "coverage against its nominal value") if sbc else (
        "bias = mean of (posterior median - truth); coverage: fraction of replicates whose "
        "interval holds the truth")
    figure_caption = ("Rank histograms (grey: 99 % band of a uniform histogram)" if sbc
                      else "Posterior medians and 90 % intervals, sorted")
    counts = (f"<p>Spec <code>{escape_html(summary['spec'])}</code>, study seed "
              f"{value_html(summary, 'seed')}, {value_html(summary, 'n')} replicates "
              f"({escape_html(statuses)}); {value_html(summary, 'n_with_posterior')} with a "
              "posterior.</p>")
    checks = summary.get("checks")
    if checks and summary["n"]:
        failing = ", ".join(f"{name} in {count}"
                            for name, count in checks["replicates_failing"].items())
        counts += (f'<p id="study-checks">{value_html(summary, "checks.n_with_failed_check")} '
                   f"replicate(s) failed at least one check of the fit (status check in "
                   f"{value_html(summary, 'checks.fraction_check')} of the replicates)"
                   + (f": {escape_html(failing)}" if failing else "") + ".</p>")
    notes = "".join(f"<p><strong>warning:</strong> {escape_html(text)}</p>"
                    for text in summary.get("warnings", []))
    parts = [f"<h1>{escape_html(study)}: {escape_html(Path(summary['spec']).name)}</h1>", notes,
             _study_verdict(summary),
             counts, table_html(header, rows, caption=caption, table_id="study"),
             figure_html(figure_png, study, figure_caption, "study-figure")]
    if failed:
        parts.append("<h2>Failed replicates</h2><ul>" + "".join(
            f"<li>replicate {r['index']}: {escape_html(r['error'])}</li>" for r in failed)
            + "</ul>")
    title = f"twitchfit {study.lower()}: {Path(summary['spec']).name}"
    return document_html(title, "\n".join(parts))
