"""The report of one result folder: its sections in order, as one self-contained HTML document."""
from __future__ import annotations

import warnings
from pathlib import Path

from ...files import write_text_atomic
from ..summary import read_summary
from .diagnostics import section_diagnostics, section_provenance
from .estimates import section_least_squares, section_posterior
from .figures import section_figures
from .fitted import section_fitted, section_warnings
from .freshness import inputs_digest, is_current, stamped
from .html import document_html

#: File name of a fit's report inside its result folder.
REPORT_FILE = "report.html"


def render_report(result_dir) -> str:
    """The HTML report of one result folder, as text.

    Parameters
    ----------
    result_dir : path
        A folder written by :func:`twitchfit.results.folder.write_result` (``summary.json``,
        figures, and ``posterior.nc`` where a posterior was sampled).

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
                    section_posterior(summary), section_figures(summary, folder),
                    section_diagnostics(summary), section_provenance(summary)]
    title = f"twitchfit report: {summary.title or summary.name} [{summary.status}]"
    return document_html(title, "\n".join(sections))


def write_report(result_dir, out_file=None) -> Path:
    """Write the report of one result folder and return its path.

    Parameters
    ----------
    result_dir : path
        The result folder.
    out_file : path, optional
        Where to write; default ``result_dir/report.html``. Written to a temporary file in the same
        folder and renamed into place, so a report that exists is always whole.

    Raises
    ------
    DataError
        As :func:`render_report`.
    """
    text = render_report(result_dir)
    path = Path(result_dir) / REPORT_FILE if out_file is None else Path(out_file)
    return write_text_atomic(path, text)


def report_is_current(result_dir) -> bool:
    """Whether ``result_dir/report.html`` is current (see :func:`write_report_if_stale`)."""
    try:
        return is_current(Path(result_dir) / REPORT_FILE, inputs_digest(result_dir, REPORT_FILE))
    except OSError:
        return False


def write_report_if_stale(result_dir) -> tuple[Path, bool]:
    """Write ``result_dir/report.html`` unless the one there is current; return its path and
    whether it was written.

    The report is :func:`render_report`'s text with the digest of its inputs as its second line
    (:func:`.freshness.stamped`); :func:`write_report` writes it without.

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
        digest = inputs_digest(result_dir, REPORT_FILE)
    except OSError:  # an unreadable folder: render_report says what is wrong with it
        digest = None
    if digest is not None and is_current(path, digest):
        return path, False
    text = render_report(result_dir)
    if digest is None:
        digest = inputs_digest(result_dir, REPORT_FILE)
    return write_text_atomic(path, stamped(text, digest)), True


