"""Self-contained HTML reports of fit results, one per result folder, and an index of a results
folder.

A report is built from a result folder ``DIR/<name>/`` alone: ``summary.json`` is its single source
of numbers and words, ``posterior.nc`` supplies the posterior draws for the prior-versus-posterior
figure, and the figures ``fit.png``, ``corner.png`` and ``chains.png`` written with the fit are
embedded. The HTML file needs nothing else: images are ``data:image/png;base64`` URIs, the CSS is
inline, there is no script and no external link, so it opens offline and prints to PDF
(``@media print`` rules keep figures and tables whole).

Sections, each with a stable ``id``, in this order: ``warnings`` (status badge and every warning,
first), ``fitted`` (the spec, the data and their provenance, the priors), ``least-squares``,
``posterior``, ``figures``, ``comparison`` (only where other fits of the same data are in the
results folder: the ranking of :mod:`twitchfit.results.compare`, :mod:`.comparison`),
``diagnostics`` (convergence and identifiability) and ``provenance``.

Traceability. Numbers are shown to 4 significant digits. Every number that is also in
``summary.json`` is written in an element carrying ``data-key`` (its dotted path in the summary,
list positions as integers, e.g. ``posterior.parameters.<name>.median`` or ``targets.0.t_c``) and
``data-value`` (the full-precision value as Python's shortest round-trip ``repr``), so that
``float(data-value)`` equals the summary's number exactly.

Functions: :func:`render_report` / :func:`write_report` for one folder, :func:`render_index` /
:func:`write_index` for a folder of result folders, :func:`write_reports_and_index` for both
(returning a :class:`ReportsWritten`); :func:`marginals_figure` and :func:`read_posterior_draws` are
the pieces of the prior-versus-posterior figure. Files are written atomically (temporary file, then
``os.replace``). Nothing here prints.

The summary is read once, as a :class:`twitchfit.results.summary.Summary` (format 2, or a 0.1
summary migrated on read); parameter meanings, units and the model's equations come from the model
it names.

Modules: :mod:`.html` (numbers with their keys, tables, the page), :mod:`.words` (statuses and
meanings), :mod:`.fitted` (warnings, what was fitted), :mod:`.estimates` (least squares, posterior),
:mod:`.figures`, :mod:`.diagnostics` (convergence, identifiability, provenance), :mod:`.document`
(one report), :mod:`.freshness` (whether a report is current, so that ``report --index`` draws only
the reports whose inputs changed), :mod:`.index` (a results folder) and :mod:`.study` (calibration
studies).
"""
from __future__ import annotations

from .document import REPORT_FILE, render_report, write_report
from .figures import marginals_figure, read_posterior_draws
from .html import DIGITS, figure_png, format_number
from .index import INDEX_FILE, ReportsWritten, render_index, write_index, write_reports_and_index
from .study import STUDY_ALARM_P, render_study_report
from .words import STATUS_TEXT

__all__ = [
    "DIGITS", "INDEX_FILE", "REPORT_FILE", "STATUS_TEXT", "STUDY_ALARM_P", "ReportsWritten",
    "figure_png", "format_number", "marginals_figure", "read_posterior_draws", "render_index",
    "render_report", "render_study_report", "write_index", "write_report",
    "write_reports_and_index",
]
