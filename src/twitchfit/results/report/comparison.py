"""The model comparison in the reports: in a fit's report, the ranking of every fit of the same data
in its results folder; in the index, one ranking per group of fits of the same data.

The numbers are :mod:`twitchfit.results.compare`'s (PSIS-LOO from each ``posterior.nc``, AIC and
BIC of the least-squares stage); this module only finds the fits to compare and draws the tables.
A comparison that cannot be made (a fit's ``posterior.nc`` unreadable, the same file fitted in
another window) is a note with the reason, not a failed report. A folder with no other fit of its
data gets no section, so its report is as it was.

Rankings (and each folder's data key) are cached per set of folders and the state (size,
modification time) of their ``summary.json`` and ``posterior.nc``: ``report --index`` of n fits of
one data set ranks them once, not n times.
"""
from __future__ import annotations

import functools
import os
from pathlib import Path
from urllib.parse import quote

from ...errors import TwitchfitError
from ..compare.fits import data_key
from ..compare.text import table_cells
from ..folder import POSTERIOR_FILE, find_result_dirs
from ..summary import read_summary
from ..summary.file import SUMMARY_FILE
from .html import escape_html

_CAPTION = ("Ranked by PSIS-LOO (elpd_loo: expected log pointwise predictive density, higher is "
            "better; elpd_diff: the best minus this fit, with its paired standard error); k>0.7: "
            "data points where the PSIS estimate is unreliable; k: varied parameters; AIC and BIC "
            "of the least-squares stage (lower is better). Also: twitchfit compare.")


def _state(folder: Path) -> tuple:
    out = [str(folder)]
    for name in (SUMMARY_FILE, POSTERIOR_FILE):
        try:
            status = os.stat(folder / name)
            out += [status.st_size, status.st_mtime_ns]
        except OSError:
            out += [None, None]
    return tuple(out)


@functools.lru_cache(maxsize=16)
def _ranked(states: tuple):
    from ..compare import compare_results

    return compare_results([Path(state[0]) for state in states])


def ranking(folders):
    """:func:`twitchfit.results.compare.compare_results` of ``folders``, cached (see the module
    docstring)."""
    return _ranked(tuple(_state(Path(folder)) for folder in folders))


@functools.lru_cache(maxsize=1024)
def _data_key_of(state: tuple):
    """:func:`data_key` of the summary in the folder ``state[0]`` in that state (cached: every
    report of a results folder looks at every other fit in it)."""
    return data_key(read_summary(Path(state[0])))


def same_data_folders(result_dir) -> list[Path]:
    """The result folders beside ``result_dir`` (in its parent) that fit the same data, itself
    included, sorted by name; empty where it is the only one (or its summary is unreadable)."""
    folder = Path(result_dir)
    try:
        key = _data_key_of(_state(folder))
        siblings = find_result_dirs(folder.parent)
    except TwitchfitError:
        return []
    out = []
    for sibling in siblings:
        try:
            if sibling.resolve() == folder.resolve() or _data_key_of(_state(sibling)) == key:
                out.append(sibling)
        except TwitchfitError:
            continue
    return out if len(out) > 1 else []


def _table(comparison, link, current=None) -> str:
    headings, cells = table_cells(comparison)
    head = "".join(f"<th>{escape_html(text)}</th>" for text in headings)
    body = []
    for row, line in zip(comparison.rows, cells):
        texts = [escape_html(text) for text in line]
        texts[1] = link(row)
        marker = ' class="this-fit"' if current is not None and row.result == current else ""
        body.append(f'<tr data-fit="{escape_html(row.name)}"{marker}>'
                    + "".join(f"<td>{text}</td>" for text in texts) + "</tr>")
    return (f'<table class="comparison"><caption class="note">{escape_html(_CAPTION)}</caption>'
            f"<thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>")


def _comparison_or_note(folders):
    try:
        return ranking(folders), None
    except TwitchfitError as error:
        return None, error.one_line()


def section_comparison(result_dir) -> str:
    """The report's ``comparison`` section, or ``""`` where no other fit of the same data is in
    the results folder."""
    folders = same_data_folders(result_dir)
    if not folders:
        return ""
    folder = Path(result_dir)
    comparison, note = _comparison_or_note(folders)
    parts = ['<section id="comparison">', "<h2>Comparison with the other fits of these data</h2>"]
    if comparison is None:
        parts.append(f'<p class="note">No comparison: {escape_html(note)}</p>')
    else:
        current = next(row.result for row in comparison.rows
                       if Path(row.result).resolve() == folder.resolve())

        def link(row):
            if row.result == current:
                return f"<strong>{escape_html(row.name)}</strong> (this fit)"
            return (f'<a href="../{escape_html(quote(Path(row.result).name))}/report.html">'
                    f"{escape_html(row.name)}</a>")

        parts.append(_table(comparison, link, current))
    parts.append("</section>")
    return "\n".join(parts)


def comparison_folders(result_dir) -> list[Path]:
    """The other folders the report of ``result_dir`` draws its comparison from (for the digest of
    its inputs, :mod:`.freshness`)."""
    folder = Path(result_dir).resolve()
    return [other for other in same_data_folders(result_dir) if other.resolve() != folder]


def section_index_comparisons(entries) -> str:
    """The index's ``comparisons`` section: one ranking per group of two or more fits of the same
    data, or ``""`` where there is none.

    Parameters
    ----------
    entries : list of dict
        The index's rows: ``name``, ``folder`` and ``summary`` (None where unreadable).
    """
    groups = {}
    for entry in entries:
        if entry["summary"] is not None:
            groups.setdefault(data_key(entry["summary"]), []).append(entry["folder"])
    groups = [folders for folders in groups.values() if len(folders) > 1]
    if not groups:
        return ""
    parts = ['<section id="comparisons">', "<h2>Fits of the same data compared</h2>"]
    for folders in groups:
        comparison, note = _comparison_or_note(folders)
        names = ", ".join(Path(folder).name for folder in folders)
        if comparison is None:
            parts.append(f'<p class="note">{escape_html(names)}: no comparison: '
                         f"{escape_html(note)}</p>")
            continue

        def link(row):
            name = quote(Path(row.result).name)
            return f'<a href="{escape_html(name)}/report.html">{escape_html(row.name)}</a>'

        parts.append(f"<h3>{len(folders)} fits of {comparison.n_data} data points</h3>")
        parts.append(_table(comparison, link))
    parts.append("</section>")
    return "\n".join(parts)
