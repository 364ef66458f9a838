"""Result folders: writing a fit's outputs atomically and reading them back.

``DIR/<name>/`` holds ``summary.json`` (plain JSON, the single source for reports and the database;
its contents are :class:`twitchfit.results.summary.Summary`),
``posterior.nc`` (ArviZ InferenceData in NetCDF, see :mod:`twitchfit.results.posterior`: posterior,
prior, observed data, pointwise log-likelihood, posterior predictive and sample stats), and the
figures ``fit.png``, ``corner.png`` and ``chains.png`` (and ``residuals.png`` for a fit with a
trace), and ``predictive.csv``, the curves of ``fit.png``
(:func:`twitchfit.fit.predictive_curves.predictive_table`). Everything is written into a
temporary folder that is renamed into place when complete, so a result folder that exists is
always whole.
"""
from __future__ import annotations

import shutil
from pathlib import Path

from ..errors import DataError
from ..files import check_free_space, partial_folder, publish_folder, write_json
from .posterior import inference_data
from .summary.file import (  # noqa: F401 (re-exported: the summary file's name and reader)
    FORMAT_VERSION,
    SUMMARY_FILE,
    read_summary_json,
)

POSTERIOR_FILE = "posterior.nc"
FIGURES = ("fit.png", "corner.png", "chains.png")


def write_result(result, out_dir, figures: bool = True, before_publish=None) -> Path:
    """Write ``out_dir/<name>/`` atomically and return its path.

    Parameters
    ----------
    result : twitchfit.fit.pipeline.FitResult
    out_dir : path
        The parent folder (created if missing).
    figures : bool
        Draw the figures; False writes ``summary.json`` and ``posterior.nc`` alone (what
        ``twitchfit compare`` and the database read), for studies that fit many times.
    before_publish : callable, optional
        Called with the complete temporary folder just before it is renamed into place, to add a
        file made from the others: ``twitchfit fit --report`` passes
        :func:`twitchfit.results.report.document.write_report_if_stale`, so the folder appears
        with its ``report.html``.
    """
    from ..fit.predictive_curves import PREDICTIVE_FILE, predictive_table
    from ..plots import chains_figure, corner_figure, fit_figure, residuals_figure, save_figure

    final = Path(out_dir) / result.spec.name
    partial = partial_folder(final)
    try:
        summary = result.typed_summary
        files = {"summary": SUMMARY_FILE, "posterior": None, "figures": {}}
        units = {name: summary.data_unit(name) for name in summary.units["parameters"]}
        problem = result.prepared.problem
        least = result.least_squares
        if figures:
            save_figure(fit_figure(problem, result.prepared.prepared_traces, least.values,
                                   result.posterior,
                                   title=f"{result.spec.title} [{result.status}]"),
                        partial / "fit.png", crop=False)
            files["figures"]["fit"] = "fit.png"
            # the numbers of fit.png, for the report's zoomable twitch and its CSV download
            predictive_table(problem, result.prepared.prepared_traces, least.values,
                             result.posterior).to_csv(partial / PREDICTIVE_FILE, index=False)
        if figures and problem.traces:
            save_figure(residuals_figure(problem, least.values), partial / "residuals.png",
                        crop=False)
            files["figures"]["residuals"] = "residuals.png"
        if result.posterior is not None:
            if figures:
                log_scale = {parameter.name: parameter.log_scale for parameter in problem.varied}
                drawn, values = _figure_columns(result.posterior, problem, least.values)
                save_figure(corner_figure(drawn, values, units,
                                          [log_scale.get(name, False) for name in drawn.names]),
                            partial / "corner.png", crop=False)
                save_figure(chains_figure(drawn, units), partial / "chains.png", crop=False)
                files["figures"].update({"corner": "corner.png", "chains": "chains.png"})
            _write_netcdf(inference_data(result, summary.units), partial / POSTERIOR_FILE,
                          final / POSTERIOR_FILE)
            files["posterior"] = POSTERIOR_FILE
        write_json(summary.with_files(files).to_json(), partial / SUMMARY_FILE)
        if before_publish is not None:
            before_publish(partial)
        publish_folder(partial, final)
    except BaseException:
        shutil.rmtree(partial, ignore_errors=True)
        raise
    return final


def _write_netcdf(data, path: Path, shown: Path) -> None:
    """Write the InferenceData ``data`` to ``path`` after checking the free space for it; a failed
    write (disk full) is one DataError naming ``shown``, the file's published name."""
    size = sum(getattr(data, group).nbytes for group in data.groups())
    check_free_space(shown, size, f"the posterior file ({POSTERIOR_FILE})")
    try:
        data.to_netcdf(str(path))
    except OSError as error:
        raise DataError(f"cannot write the file ({error.strerror or error})", file=str(shown),
                        value=str(shown)) from None


def find_result_dirs(parent, field: str = "result folder") -> list[Path]:
    """The result folders directly inside ``parent`` (subfolders holding a ``summary.json``).

    Hidden folders (the ``.name.partial-*`` folders of writes in progress) are skipped. Sorted by
    name.

    Raises
    ------
    DataError
        If ``parent`` is not a folder (``field`` names the argument in the message).
    """
    parent = Path(parent)
    if not parent.is_dir():
        raise DataError("not a folder", file=str(parent), field=field, value=str(parent))
    return sorted(child for child in parent.iterdir()
                  if child.is_dir() and not child.name.startswith(".")
                  and (child / SUMMARY_FILE).is_file())


def _figure_columns(posterior, problem, least_squares_values):
    """The posterior and the least-squares values restricted to ``problem.figure_parameters``."""
    from dataclasses import replace

    import numpy as np

    shown = set(problem.figure_parameters)
    columns = [j for j, name in enumerate(posterior.names) if name in shown]
    if len(columns) == len(posterior.names):
        return posterior, least_squares_values
    return replace(posterior, names=tuple(posterior.names[j] for j in columns),
                   samples=posterior.samples[..., columns],
                   full_chain=posterior.full_chain[..., columns],
                   tau=np.asarray(posterior.tau)[columns],
                   ess=np.asarray(posterior.ess)[columns]), \
        np.asarray(least_squares_values)[columns]
