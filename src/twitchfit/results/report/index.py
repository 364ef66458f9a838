"""The index of a results folder (one row per fit, and the feasibility map of them all), and writing
every fit's report together with the index."""
from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import quote

from ...errors import DataError, TwitchfitError
from ...files import atomic_path, write_text_atomic
from ..folder import find_result_dirs
from ..summary import Summary, read_summary
from ..summary.file import SUMMARY_FILE
from .across import (
    FITS_CSV,
    fit_row,
    fits_frame,
    map_figure,
    report_link,
    section_comparison,
    section_temperature,
    temperature_curve,
)
from .comparison import section_index_comparisons
from .document import REPORT_FILE, report_is_current, write_report_if_stale
from .figures import (
    _shipped_literature,
    feasibility_png,
    feature_targets,
    fit_map_points,
    predicted_quantity,
)
from .html import badge_html, document_html, escape_html, figure_html, text_cell, value_html
from .javascript import INLINE, SHARED, Scripts, shared, write_plotly_asset
from .plotly_figures import figure_block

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



def _conditions_note(summary) -> str:
    """What a multi-condition fit's targets differ in: its recordings and its parameters per
    condition (`` (2 recordings; per target: amplitude)``), else ""."""
    spec = summary.lookup("provenance.spec") or {}
    parts = []
    pooling = spec.get("pooling") if isinstance(spec.get("pooling"), dict) else {}
    if isinstance(pooling.get("recordings"), list):
        parts.append(f"{len(pooling['recordings'])} recordings, pooling {pooling.get('mode')}")
    per_condition = spec.get("per_condition") if isinstance(spec.get("per_condition"), dict) else {}
    for per in dict.fromkeys(entry.get("per") for entry in per_condition.values()
                             if isinstance(entry, dict)):
        names = [name for name, entry in per_condition.items()
                 if isinstance(entry, dict) and entry.get("per") == per]
        parts.append(f"per {per}: {', '.join(names)}")
    return f" ({'; '.join(parts)})" if parts else ""

def _index_entries(root: Path) -> list[dict]:
    """Every result folder under ``root`` with its summary read (:func:`_index_entry`)."""
    return [_index_entry(folder) for folder in find_result_dirs(root, field="results_dir")]


def _map_label(entry: dict, titles: list) -> str:
    """The legend label of a fit on the index's map: its title (e.g. "Soleus, Cat, 37 °C (Table
    1)"), not its folder name, which is added only where two fits share a title."""
    summary = entry["summary"]
    label = summary.title or entry["name"]
    if titles.count(summary.title) > 1:
        label = f"{label} [{entry['name']}]"
    return label


def _map_points(entries: list[dict]) -> list[dict]:
    """The points of every readable fit on the index's feasibility map."""
    titles = [entry["summary"].title for entry in entries if entry["summary"] is not None]
    return [point for entry in entries if entry["summary"] is not None
            for point in fit_map_points(entry["summary"], _map_label(entry, titles))]


def _map_png(points: list[dict]) -> bytes:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        return feasibility_png(points)


def index_map_png(results_dir) -> bytes | None:
    """The PNG of the index's feasibility map of ``results_dir`` (None without a point on it), as
    :func:`render_index` draws it; module-level, so that a worker process can draw it while
    others draw the reports."""
    points = _map_points(_index_entries(Path(results_dir)))
    return _map_png(points) if points else None


def render_index(results_dir, scripts=None, map_png: bytes | None = None,
                 entries: list | None = None) -> str:
    """An HTML index of every fit in the sub-folders of ``results_dir``, as text.

    With ``scripts`` (a :class:`.javascript.Scripts`) the index is interactive: the table sorts
    (click a header) and filters (words, status), links both ways with an interactive
    feasibility map (hover names the fit, click opens its report; clicking a row highlights its
    points), and is followed by the plots across fits (:mod:`.across`: rates and times against
    temperature, the fits of the same data side by side) and a link to ``fits.csv``. Without it
    the index is static, with no script.

    One row per sub-folder holding a ``summary.json``, sorted by folder name: the name (linking to
    the fit's ``report.html``, or to its ``summary.json`` where no report has been written yet),
    muscle, species, temperature, status (with the failed checks of a ``check``), warnings
    count and t_c, t_half predicted (posterior median, or the least-squares value without a
    posterior) versus target. A summary that cannot be read gets a row marked ``unreadable`` with
    the reason. Below the table, the feasibility map with every fit's targets (``map_png``: that
    map already drawn, :func:`index_map_png`; ``entries``: the folders' summaries already read).

    Raises
    ------
    DataError
        If ``results_dir`` is not a folder.
    """
    root = Path(results_dir)
    entries = _index_entries(root) if entries is None else entries
    rows = []
    across = []
    literature = _shipped_literature() if scripts is not None else None
    for entry in entries:
        name = entry["name"]
        summary = entry["summary"]
        if summary is None:
            link = f'<a href="{escape_html(quote(name))}/{SUMMARY_FILE}">{escape_html(name)}</a>'
            rows.append(f'<tr data-fit="{escape_html(name)}" class="unreadable" '
                        f'data-status="unreadable"><td>{link}</td>'
                        f'<td colspan="4">{escape_html(entry["error"])}</td>'
                        f'<td></td><td>{badge_html("unreadable")}</td><td colspan="2"></td></tr>')
            continue
        target_file = REPORT_FILE if (entry["folder"] / REPORT_FILE).is_file() else SUMMARY_FILE
        link = f'<a href="{escape_html(quote(name))}/{target_file}">{escape_html(name)}</a>'
        if target_file != REPORT_FILE:
            link += ' <span class="note">(no report yet)</span>'
        condition = summary.condition
        temperature = value_html(summary, "condition.temperature_c", tag="td")
        several = summary.lookup("provenance.spec.temperature.target_temperatures_c")
        if condition.temperature_c is None and several:  # a multi-condition fit: its range
            temperature = text_cell(f"{min(several):g}-{max(several):g} (per target)")
        failed = summary.failed_checks
        failed_note = ("" if not failed else '<br><span class="note failed-checks">failed: '
                       + escape_html(", ".join(f"{entry.name} {entry.subject}"
                                               for entry in failed)) + "</span>")
        rows.append(f'<tr data-fit="{escape_html(name)}" '
                    f'class="status-{escape_html(summary.status)}" '
                    f'data-status="{escape_html(summary.status)}"><td>{link}<br>'
                    f'<span class="note">{escape_html(summary.title or "")}'
                    f'{escape_html(_conditions_note(summary))}</span></td>'
                    f'{text_cell(condition.muscle or "")}{text_cell(condition.species or "")}'
                    f'{temperature}{text_cell(summary.model)}'
                    f'<td class="num">{len(summary.warnings)}</td>'
                    f'<td>{badge_html(summary.status)}{failed_note}</td>'
                    f'{_times_cell(summary, "t_c")}{_times_cell(summary, "t_half")}</tr>')
        if scripts is not None:
            row = fit_row(summary, report_link(name, target_file), literature)
            # only a fit with a temperature model has a curve (temperature_curve is None for the
            # others, after reading their summary once more)
            spec = summary.lookup("provenance.spec") or {}
            row["temperature_curve"] = (temperature_curve(entry["folder"])
                                        if isinstance(spec.get("temperature"), dict) else None)
            across.append(row)
    header = "".join(f"<th>{escape_html(text)}</th>" for text in (
        "fit", "muscle", "species", "temperature (\u00b0C)", "model", "warnings", "status",
        "t_c (ms): predicted vs target", "t_1/2 (ms): predicted vs target"))
    # the folder once ("twitchfit results: results" named the default --out folder twice)
    where = escape_html(f"{root.name}/")
    sortable = ' class="sortable"' if scripts is not None else ""
    parts = ['<section id="fits">', f"<h1>{len(entries)} fit{'s' if len(entries) != 1 else ''} "
             f"in <code>{where}</code></h1>",
             ("<p class=\"lead\">Predicted times are posterior medians, or the least-squares "
              "values (LS) where no posterior was sampled.</p>"),
             (_controls(entries) if scripts is not None else ""),
             f'<table id="fits-table"{sortable}>'
             f'<thead><tr>{header}</tr></thead><tbody>{"".join(rows)}</tbody></table>',
             "</section>"]
    comparisons = section_index_comparisons(entries)  # "" without two fits of the same data
    if comparisons:
        parts.append(comparisons)
    if scripts is not None:
        parts.append(_interactive_sections(across, literature))
    points = _map_points(entries) if map_png is None else ()
    if map_png is not None or points:
        png = map_png if map_png is not None else _map_png(points)
        parts.append('<section id="feasibility-map"><h2>The fits on the feasibility map</h2>'
                     + figure_html(png, "feasibility map of all fits",
                                    "Every fit's target t_c and t_1/2 (filled; for fits to traces "
                                    "its prediction) and where the fit landed (hollow, joined by "
                                    "a dotted line) on the map of what the linear cascade can "
                                    "reach (green), with the rows of the paper's Table 1 (hollow: "
                                    "not reachable).",
                                    "figure-feasibility")
                     + "</section>")
    return document_html(f"twitchfit: the fits in {root.name}/", "\n".join(parts), scripts)


def _controls(entries) -> str:
    """The filter above the index table: words in any cell, and the status."""
    statuses = sorted({entry["summary"].status if entry["summary"] is not None else "unreadable"
                       for entry in entries})
    options = "".join(f'<option value="{escape_html(status)}">{escape_html(status)}</option>'
                      for status in statuses)
    return ('<div class="controls"><label>filter <input type="search" id="fits-filter" '
            'placeholder="words in any column"></label><label>status <select id="status-filter">'
            f'<option value="">any</option>{options}</select></label>'
            '<span id="fits-shown" class="note"></span>'
            f'<a href="{FITS_CSV}" download>fit table as CSV (<code>{FITS_CSV}</code>)</a>'
            "</div>")


def _interactive_sections(rows: list[dict], literature) -> str:
    """The interactive map and the sections across fits."""
    from ...model.registry import get_model

    boundaries = {}
    for model_name in sorted({row["model"] for row in rows} or {"biomimetic"}):
        try:
            model = get_model(model_name)
        except KeyError:  # a model this twitchfit does not know: no region to draw
            continue
        minimum_ratio = model.reachable_boundary()[0]
        if minimum_ratio is not None:
            boundaries[model.short_title] = minimum_ratio
    map_block = figure_block(
        "fits-map", map_figure(rows, literature, boundaries),
        "Every fit's target (filled star) and prediction (hollow star, joined by a dotted line) "
        "on the region its model can reach (green, one per model with a bounded region), with "
        "the rows of Table 1 (grey; hollow: not reachable by the paper's cascade). Hover names "
        "the fit, a click opens its report, a click on a table row highlights its points.",
        height=560)
    return ('<section id="fits-map-section" class="interactive"><h2>The fits on the '
            f"feasibility map</h2>{map_block}</section>"
            + section_temperature(rows) + section_comparison(rows))


def write_index(results_dir, out_file=None, javascript: str | None = SHARED,
                map_png: bytes | None = None) -> Path:
    """Write the index of ``results_dir`` (default ``results_dir/index.html``) atomically; return
    its path.

    ``javascript`` as for :func:`.document.write_report`: ``shared`` (default) writes
    ``assets/plotly.min.js`` beside the index, ``inline`` puts plotly.js inside it, None writes
    the static index. An interactive index also writes the fit table, ``fits.csv``, beside
    itself. ``map_png``: the index's feasibility map already drawn (:func:`index_map_png`).
    """
    path = Path(results_dir) / INDEX_FILE if out_file is None else Path(out_file)
    scripts = None
    if javascript == INLINE:
        scripts = Scripts(inline=True)
    elif javascript is not None:
        scripts = shared(0)
    entries = _index_entries(Path(results_dir))  # each summary read once, for both files
    text = render_index(results_dir, scripts, map_png=map_png, entries=entries)
    if javascript not in (None, INLINE):
        write_plotly_asset(path.parent)
    if scripts is not None:
        write_fits_csv(results_dir, path.parent / FITS_CSV, entries)
    return write_text_atomic(path, text)


def write_fits_csv(results_dir, path, entries: list | None = None) -> Path:
    """Write the fit table of ``results_dir`` (:func:`.across.fits_frame`, readable summaries
    only) to ``path`` atomically (``entries``: the folders' summaries already read)."""
    rows = []
    for entry in _index_entries(Path(results_dir)) if entries is None else entries:
        if entry["summary"] is not None:
            rows.append(fit_row(entry["summary"], report_link(entry["name"], REPORT_FILE),
                                _shipped_literature()))
    with atomic_path(path) as temporary:
        fits_frame(rows).to_csv(temporary, index=False)
    return Path(path)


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


def _report_of(folder: Path, javascript: str | None = SHARED) -> tuple:
    """``write_report_if_stale(folder)`` as ``(path, written, None)``, or ``(None, False, why)``
    (one line) when the report cannot be made; module-level, so worker processes can run it."""
    try:
        path, written = write_report_if_stale(folder, javascript)
    except DataError as error:
        return None, False, error.one_line()
    return path, written, None


def import_for_reports() -> None:
    """Import, in this process, what drawing a report needs (matplotlib's Agg canvas, xarray and
    h5netcdf for ``posterior.nc``, pandas, the figures, the models), so that worker processes
    forked from it inherit the modules instead of each importing them again (about 1.5 s a worker
    on an idle 2-core machine, several seconds under load); the index, drawn here afterwards,
    needs most of them anyway. Nothing where workers are not forked (they would import afresh).
    """
    import multiprocessing

    method = (multiprocessing.get_start_method(allow_none=True)
              or multiprocessing.get_all_start_methods()[0])  # not set: the platform's default
    if method != "fork":
        return
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        import h5netcdf  # noqa: F401
        import matplotlib.backends.backend_agg  # noqa: F401
        import matplotlib.figure  # noqa: F401
        import pandas  # noqa: F401
        import xarray  # noqa: F401
        from PIL import PngImagePlugin  # noqa: F401  (matplotlib writes its PNG files with it)

        from ... import plots  # noqa: F401
        from ...model.registry import model_names

        model_names()  # the built-in models, imported on first use
        _shipped_literature()


def _call(function, *arguments):
    """``function(*arguments)``: one task of the pool, which runs one function on every task."""
    return function(*arguments)


def _index_map_in_worker(results_dir) -> bytes | None:
    """:func:`index_map_png` in a worker, or None where it fails: the index then draws its map
    itself, and any error is raised there, after the reports, as without workers."""
    try:
        return index_map_png(results_dir)
    except Exception:  # noqa: BLE001 - drawn (and raised) again by write_index
        return None


def _task_lost(arguments, why: str):
    if arguments[0] is _index_map_in_worker:
        return None  # drawn again here
    return None, False, f"the worker process drawing it died twice ({why})"


def _drawing_cost(folder: Path) -> int:
    """A rough relative cost of drawing the report of ``folder``: its marginals figure has one
    panel per varied parameter of the posterior (a report without a posterior draws none)."""
    try:
        posterior = read_summary(folder).posterior or {}
    except TwitchfitError:
        return 0
    return 1 + len(posterior.get("parameters") or {})


def write_reports_and_index(results_dir, javascript: str | None = SHARED,
                            jobs: int = 1) -> ReportsWritten:
    """Write ``report.html`` in every result folder of ``results_dir``, then the index.

    A report that is already current (it carries the digest of its folder, twitchfit's code and
    the plotting libraries as they are now) is left as it is and listed in ``unchanged``. A
    folder whose report cannot be made (unreadable summary, broken prior) is listed in
    ``failures`` and skipped; the others are still written.

    Parameters
    ----------
    results_dir : path
    javascript : {"shared", "inline"} or None
        How the pages load plotly.js (None: static pages).
    jobs : int
        Worker processes drawing the reports that are not current
        (:class:`twitchfit.fit.workers.WorkerPool`), the most costly first, and the index's
        feasibility map beside them; 1 draws them in this process. The reports and the index are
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
            outcomes[position] = _report_of(folder, javascript)
        elif report_is_current(folder, javascript):
            outcomes[position] = (folder / REPORT_FILE, False, None)
        else:
            stale.append(position)
    map_png = None
    if len(stale) == 1:
        outcomes[stale[0]] = _report_of(folders[stale[0]], javascript)
    elif stale:
        from ...fit.workers import WorkerPool

        stale.sort(key=lambda position: _drawing_cost(folders[position]), reverse=True)
        import_for_reports()
        # the index's map first: drawn beside the reports, not after them
        tasks = [(_index_map_in_worker, root)] + [(_report_of, folders[i], javascript)
                                                  for i in stale]
        with WorkerPool(min(jobs, len(tasks))) as pool:
            for task, outcome in pool.completed(_call, tasks, on_lost=_task_lost):
                if task == 0:
                    map_png = outcome
                else:
                    outcomes[stale[task - 1]] = outcome
    reports, failures, unchanged = [], [], []
    for folder, (path, written, why) in zip(folders, outcomes):
        if why is not None:
            failures.append((folder, why))
        else:
            (reports if written else unchanged).append(path)
    return ReportsWritten(tuple(reports), write_index(root, javascript=javascript,
                                                      map_png=map_png),
                          tuple(failures), tuple(unchanged))
