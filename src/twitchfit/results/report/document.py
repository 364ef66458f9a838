"""The report of one result folder: its sections in order, as one self-contained HTML document."""
from __future__ import annotations

import warnings
from pathlib import Path

from ...files import write_text_atomic
from ..summary import read_summary
from .comparison import comparison_folders, section_comparison
from .diagnostics import section_diagnostics, section_provenance
from .estimates import section_least_squares, section_posterior
from .figures import section_figures
from .fitted import section_fitted, section_warnings
from .freshness import inputs_digest, is_current, stamped, with_related
from .html import document_html
from .interactive import DRAWS_FILE, section_interactive, write_draws_csv
from .javascript import INLINE, JAVASCRIPT_CHOICES, Scripts, shared, write_plotly_asset

#: File name of a fit's report inside its result folder.
REPORT_FILE = "report.html"


def render_report(result_dir, scripts=None) -> str:
    """The HTML report of one result folder, as text.

    Parameters
    ----------
    result_dir : path
        A folder written by :func:`twitchfit.results.folder.write_result` (``summary.json``,
        figures, and ``posterior.nc`` where a posterior was sampled).
    scripts : twitchfit.results.report.javascript.Scripts, optional
        Where the page gets plotly.js from. With it the report has its interactive section
        (``interactive``, after ``posterior``: zoomable twitch, marginals, pair plot, CSV files,
        :mod:`.interactive`) and sortable tables; without it, it is static, with no script at all.

    Returns
    -------
    str
        A complete, self-contained HTML document.

    Raises
    ------
    DataError
        If the folder has no ``summary.json`` (``field="summary.json"``), or it is not valid JSON,
        lacks a required key or has an ill-typed one
        (:func:`twitchfit.results.summary.read_summary`), or states a prior that cannot be rebuilt.
        A summary written by twitchfit 0.1 (format 1) is read too.
    """
    folder = Path(result_dir)
    summary = read_summary(folder)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        sections = [section_warnings(summary), section_fitted(summary),
                    section_least_squares(summary),
                    section_posterior(summary)]
        if scripts is not None:
            sections.append(section_interactive(summary, folder))
        sections += [section_figures(summary, folder),
                    section_diagnostics(summary), section_provenance(summary)]
        comparison = section_comparison(folder)  # "" without another fit of the same data
        if comparison:
            sections.insert(-2, comparison)
    title = f"twitchfit report: {summary.title or summary.name} [{summary.status}]"
    return document_html(title, "\n".join(sections), scripts)


def report_scripts(javascript: str | None, depth: int) -> Scripts | None:
    """Where a report ``depth`` folders below the shared ``assets/`` folder gets plotly.js.

    Parameters
    ----------
    javascript : {"shared", "inline"} or None
        None: a static report.
    """
    if javascript is None:
        return None
    if javascript not in JAVASCRIPT_CHOICES:
        raise ValueError(f"javascript must be one of {JAVASCRIPT_CHOICES} or None: {javascript!r}")
    return Scripts(inline=True) if javascript == INLINE else shared(depth)


def write_report_files(result_dir, assets_parent: Path, javascript: str | None,
                       refresh: bool = True) -> None:
    """Write what an interactive report loads: ``draws.csv`` in the result folder (with
    ``refresh`` False only where it is missing) and, for ``"shared"``,
    ``assets_parent/assets/plotly.min.js``. Nothing for a static report. Called after the report
    is rendered, so that a report that cannot be made leaves nothing behind.
    """
    if javascript is None:
        return
    if refresh or not (Path(result_dir) / DRAWS_FILE).exists():
        write_draws_csv(result_dir)
    if javascript != INLINE:
        write_plotly_asset(assets_parent)


def write_report(result_dir, out_file=None, javascript: str | None = "shared") -> Path:
    """Write the report of one result folder and return its path.

    Parameters
    ----------
    result_dir : path
        The result folder.
    out_file : path, optional
        Where to write; default ``result_dir/report.html``. Written to a temporary file in the same
        folder and renamed into place, so a report that exists is always whole.
    javascript : {"shared", "inline"} or None
        ``shared`` (default): interactive, loading plotly.js from ``assets/plotly.min.js`` in the
        folder holding the result folder (for ``out_file``, in the folder holding the file),
        written once (:func:`.javascript.write_plotly_asset`); ``inline``: interactive, with
        plotly.js inside the file (one file to e-mail); None: static, no script. An interactive
        report also writes ``draws.csv`` into the result folder.

    Raises
    ------
    DataError
        As :func:`render_report`.
    """
    path = Path(result_dir) / REPORT_FILE if out_file is None else Path(out_file)
    depth = 1 if out_file is None else 0
    text = render_report(result_dir, report_scripts(javascript, depth))
    write_report_files(result_dir, path.parent.parent if depth else path.parent, javascript)
    return write_text_atomic(path, text)


def report_digest(result_dir, javascript: str | None = "shared") -> str:
    """The digest of what the report of ``result_dir`` is made from (:mod:`.freshness`): its
    folder, how it loads plotly.js and, where its comparison section draws on them, the other fits
    of the same data."""
    return with_related(inputs_digest(result_dir, REPORT_FILE, variant=str(javascript)),
                        [inputs_digest(other, REPORT_FILE)
                         for other in comparison_folders(result_dir)])


def report_is_current(result_dir, javascript: str | None = "shared") -> bool:
    """Whether ``result_dir/report.html`` is current (see :func:`write_report_if_stale`)."""
    try:
        return is_current(Path(result_dir) / REPORT_FILE, report_digest(result_dir, javascript))
    except OSError:
        return False


def write_report_if_stale(result_dir, javascript: str | None = "shared") -> tuple[Path, bool]:
    """Write ``result_dir/report.html`` unless the one there is current; return its path and
    whether it was written.

    The report is :func:`render_report`'s text with the digest of its inputs as its second line
    (:func:`.freshness.stamped`); :func:`write_report` writes it without. ``javascript`` is as
    for :func:`write_report` (and part of the digest).

    Current means it carries the digest of the folder, twitchfit's code and the plotting
    libraries as they are now (:mod:`.freshness`): the report that would be written is, byte for
    byte, the one already there. Skipping it saves the drawing of its figures (about 2 s a fit on
    a loaded 2-core machine).

    Raises
    ------
    DataError
        As :func:`render_report`.
    """
    path = Path(result_dir) / REPORT_FILE
    try:
        digest = report_digest(result_dir, javascript)
    except OSError:  # an unreadable folder: render_report says what is wrong with it
        digest = None
    if digest is not None and is_current(path, digest):
        write_report_files(result_dir, path.parent.parent, javascript, refresh=False)
        return path, False
    text = render_report(result_dir, report_scripts(javascript, 1))
    write_report_files(result_dir, path.parent.parent, javascript)
    if digest is None:
        digest = report_digest(result_dir, javascript)
    return write_text_atomic(path, stamped(text, digest)), True
