"""The index of a results folder (one row per fit, and the feasibility map of them all), and writing
every fit's report together with the index."""
from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import quote

from ...errors import DataError, TwitchfitError
from ...files import write_text_atomic
from ..folder import find_result_dirs
from ..summary import Summary, read_summary
from ..summary.file import SUMMARY_FILE
from .document import REPORT_FILE, report_is_current, write_report_if_stale
from .figures import feasibility_png, feature_targets, fit_map_points, predicted_quantity
from .html import badge_html, document_html, escape_html, figure_html, text_cell, value_html

#: File name of the index of a results folder.
INDEX_FILE = "index.html"


def _index_entry(folder: Path) -> dict:
    """One row of the index: the summary's key facts, or why the folder is unreadable."""
    entry = {"name": folder.name, "folder": folder, "summary": None, "error": None}
    try:
        entry["summary"] = read_summary(folder)
    except TwitchfitError as error:
        entry["error"] = error.one_line()
    return entry


def _times_cell(summary: Summary, quantity: str) -> str:
    predicted, source = predicted_quantity(summary, quantity)
    key = (f"posterior.derived.{quantity}.median" if source == "posterior median"
           else f"least_squares_derived.{quantity}")
    text = value_html(summary, key) if predicted is not None else "\u2014"
    if source == "least squares":
        text += " <span class=\"note\">(LS)</span>"
    targets = [f"{value_html(summary, f'targets.{index}.{quantity}')}"
               for index, _ in feature_targets(summary)]
    text += " vs " + (", ".join(targets) if targets else "\u2014")
    return f'<td class="num">{text}</td>'


def render_index(results_dir) -> str:
    """An HTML index of every fit in the sub-folders of ``results_dir``, as text.

    One row per sub-folder holding a ``summary.json``, sorted by folder name: the name (linking to
    the fit's ``report.html``, or to its ``summary.json`` where no report has been written yet),
    muscle, species, temperature, status (with the failed checks of a ``check``), warnings
    count and t_c, t_half predicted (posterior median, or the least-squares value without a
    posterior) versus target. A summary that cannot be read gets a row marked ``unreadable`` with
    the reason. Below the table, the feasibility map with every fit's targets.

    Raises
    ------
    DataError
        If ``results_dir`` is not a folder.
    """
    root = Path(results_dir)
    entries = [_index_entry(folder) for folder in find_result_dirs(root, field="results_dir")]
    rows = []
    points = []
    titles = [entry["summary"].title for entry in entries if entry["summary"] is not None]
    for entry in entries:
        name = entry["name"]
        summary = entry["summary"]
        if summary is None:
            link = f'<a href="{escape_html(quote(name))}/{SUMMARY_FILE}">{escape_html(name)}</a>'
            rows.append(f'<tr data-fit="{escape_html(name)}" class="unreadable"><td>{link}</td>'
                        f'<td colspan="4">{escape_html(entry["error"])}</td>'
                        f'<td>{badge_html("unreadable")}</td><td colspan="3"></td></tr>')
            continue
        target_file = REPORT_FILE if (entry["folder"] / REPORT_FILE).is_file() else SUMMARY_FILE
        link = f'<a href="{escape_html(quote(name))}/{target_file}">{escape_html(name)}</a>'
        if target_file != REPORT_FILE:
            link += ' <span class="note">(no report yet)</span>'
        condition = summary.condition
        temperature = value_html(summary, "condition.temperature_c", tag="td")
        failed = summary.failed_checks
        failed_note = ("" if not failed else '<br><span class="note failed-checks">failed: '
                       + escape_html(", ".join(f"{entry.name} {entry.subject}"
                                               for entry in failed)) + "</span>")
        rows.append(f'<tr data-fit="{escape_html(name)}" '
                    f'class="status-{escape_html(summary.status)}"><td>{link}<br>'
                    f'<span class="note">{escape_html(summary.title or "")}</span></td>'
                    f'{text_cell(condition.muscle or "")}{text_cell(condition.species or "")}'
                    f'{temperature}<td class="num">{len(summary.warnings)}</td>'
                    f'<td>{badge_html(summary.status)}{failed_note}</td>'
                    f'{_times_cell(summary, "t_c")}{_times_cell(summary, "t_half")}</tr>')
        # the legend names the muscle (the fit's title, e.g. "Soleus, Cat, 37 °C (Table 1)"), not
        # its folder name, which is added only where two fits share a title
        label = summary.title or name
        if titles.count(summary.title) > 1:
            label = f"{label} [{name}]"
        points += fit_map_points(summary, label)
    header = "".join(f"<th>{escape_html(text)}</th>" for text in (
        "fit", "muscle", "species", "temperature (\u00b0C)", "warnings", "status",
        "t_c (ms): predicted vs target", "t_1/2 (ms): predicted vs target"))
    # the folder once ("twitchfit results: results" named the default --out folder twice)
    where = escape_html(f"{root.name}/")
    parts = ['<section id="fits">', f"<h1>{len(entries)} fit{'s' if len(entries) != 1 else ''} "
             f"in <code>{where}</code></h1>",
             ("<p class=\"lead\">Predicted times are posterior medians, or the least-squares "
              "values (LS) where no posterior was sampled.</p>"),
             f'<table id="fits-table"><thead><tr>{header}</tr></thead>'
             f'<tbody>{"".join(rows)}</tbody></table>',
             "</section>"]
    if points:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FutureWarning)
            png = feasibility_png(points)
        parts.append('<section id="feasibility-map"><h2>The fits on the feasibility map</h2>'
                     + figure_html(png, "feasibility map of all fits",
                                    "Every fit's target t_c and t_1/2 (filled; for fits to traces "
                                    "its prediction) and where the fit landed (hollow, joined by "
                                    "a dotted line) on the map of what the linear cascade can "
                                    "reach (green), with the rows of the paper's Table 1 (hollow: "
                                    "not reachable).",
                                    "figure-feasibility")
                     + "</section>")
    return document_html(f"twitchfit: the fits in {root.name}/", "\n".join(parts))


def write_index(results_dir, out_file=None) -> Path:
    """Write the index of ``results_dir`` (default ``results_dir/index.html``) atomically; return
    its path."""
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
        Result folders whose report could not be made, with the one-line reason (the index marks
        folders with an unreadable summary).
    unchanged : tuple of Path
        Reports already current (:func:`.document.write_report_if_stale`), left as they were.
    """

    reports: tuple
    index: Path
    failures: tuple
    unchanged: tuple = ()

    def summary(self) -> dict:
        """Plain-JSON summary (paths as strings)."""
        return {"reports": [str(path) for path in self.reports], "index": str(self.index),
                "failures": [{"folder": str(folder), "error": error}
                             for folder, error in self.failures],
                "unchanged": [str(path) for path in self.unchanged]}


def _report_of(folder: Path) -> tuple:
    """``write_report_if_stale(folder)`` as ``(path, written, None)``, or ``(None, False, why)``
    (one line) when the report cannot be made; module-level, so worker processes can run it."""
    try:
        path, written = write_report_if_stale(folder)
    except DataError as error:
        return None, False, error.one_line()
    return path, written, None


def _report_lost(arguments, why: str) -> tuple:
    return None, False, f"the worker process drawing it died twice ({why})"


def write_reports_and_index(results_dir, jobs: int = 1) -> ReportsWritten:
    """Write ``report.html`` in every result folder of ``results_dir``, then the index.

    A report that is already current (it carries the digest of its folder, twitchfit's code and
    the plotting libraries as they are now) is left as it is and listed in ``unchanged``. A
    folder whose report cannot be made (unreadable summary, broken prior) is listed in
    ``failures`` and skipped; the others are still written.

    Parameters
    ----------
    results_dir : path
    jobs : int
        Worker processes drawing the reports that are not current
        (:class:`twitchfit.fit.workers.WorkerPool`); 1 draws them in this process. The reports are
        the same either way.

    Raises
    ------
    DataError
        If ``results_dir`` is not a folder.
    """
    root = Path(results_dir)
    folders = find_result_dirs(root, field="results_dir")
    outcomes = [None] * len(folders)
    stale = []
    for position, folder in enumerate(folders):
        if jobs <= 1:
            outcomes[position] = _report_of(folder)
        elif report_is_current(folder):
            outcomes[position] = (folder / REPORT_FILE, False, None)
        else:
            stale.append(position)
    if len(stale) == 1:
        outcomes[stale[0]] = _report_of(folders[stale[0]])
    elif stale:
        from ...fit.workers import WorkerPool

        with WorkerPool(min(jobs, len(stale))) as pool:
            for index, outcome in pool.completed(_report_of, [(folders[i],) for i in stale],
                                                 on_lost=_report_lost):
                outcomes[stale[index]] = outcome
    reports, failures, unchanged = [], [], []
    for folder, (path, written, why) in zip(folders, outcomes):
        if why is not None:
            failures.append((folder, why))
        else:
            (reports if written else unchanged).append(path)
    return ReportsWritten(tuple(reports), write_index(root), tuple(failures), tuple(unchanged))


