"""Fitting many specs: in this process, in local worker processes, or on a Dask cluster.

Each spec is fitted by :func:`fit_one`, which never raises: it returns a plain :class:`BatchItem`
saying what happened, so one failure does not stop the others. Seeds come from the specs, so results
are identical whichever way the batch ran. Local parallelism uses :mod:`concurrent.futures`
processes; a lab that outgrows one machine passes the address of an existing Dask distributed
scheduler (no home-made scheduler here).
"""
from __future__ import annotations

import os
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import FitError, TwitchfitError
from . import cluster
from .progress import show_progress

#: Seconds a batch waits for a Dask scheduler (``--dask-scheduler``) before it gives up.
DASK_CONNECT_TIMEOUT_S = cluster.DASK_CONNECT_TIMEOUT_S


@dataclass(frozen=True)
class BatchItem:
    """The outcome of one spec in a batch.

    Attributes
    ----------
    spec_path : str
    name : str or None
        The spec's name (None if the spec could not be read).
    status : str
        The fit's status (``ok``, ``infeasible``, ``not_converged``) or ``failed``.
    result_dir : str or None
    error : str or None
        One line saying why it failed (from :func:`read_specs`: one line per problem).
    input_error : bool
        True when the failure was bad input (an invalid spec or data file).
    seconds : float
    action : str
        ``fitted`` (from the start), ``resumed`` (an interrupted chain was continued) or
        ``up_to_date`` (with ``resume``: the result folder was already complete and made from the
        same spec, data and version, so nothing was done).
    fit_summary : twitchfit.results.summary.Summary or None
        The written folder's summary (None for a failed spec), so that nobody reads it back.
    """

    spec_path: str
    name: str | None
    status: str
    result_dir: str | None
    error: str | None
    input_error: bool
    seconds: float
    action: str = "fitted"
    fit_summary: object = field(default=None, compare=False, repr=False)

    def summary(self) -> dict:
        """Plain-JSON form (the fields above, without ``fit_summary``)."""
        return {name: getattr(self, name) for name in self.__dataclass_fields__
                if name != "fit_summary"}


def fit_one(spec_path, out_dir, progress: bool = False, resume: bool = False,
            report: bool = False) -> BatchItem:
    """Load, fit and write one spec; report failures instead of raising.

    The chain is checkpointed next to the result folder while sampling (``out_dir/<name>.chain.h5``)
    and removed once the folder is written. With ``resume``, an interrupted chain is continued, and
    a result folder that is complete and was made from the same spec, data files and twitchfit
    version is kept as it is. A changed input is never mixed with old results: it is fitted afresh
    (or, for a saved chain, refused with one line). With ``report``, the folder also holds its
    ``report.html``, written before it is published, as ``twitchfit report`` would write it.
    """
    from ..inputs.spec import load_spec
    from ..results.folder import write_result
    from .checkpoint import checkpoint_path
    from .pipeline import run_fit
    from .workers import clear_stop_request, stop_requested

    clear_stop_request()
    start = time.perf_counter()
    name = None
    try:
        spec = load_spec(spec_path)
        name = spec.name
        chain = checkpoint_path(out_dir, name)
        if resume and not chain.exists():
            final = Path(out_dir) / name
            kept = _up_to_date_summary(final, spec)
            if kept is not None:
                return BatchItem(str(spec_path), name, kept.status, str(final), None, False,
                                 time.perf_counter() - start, "up_to_date", kept)
        action = "resumed" if resume and chain.exists() else "fitted"
        result = run_fit(spec, progress=progress, checkpoint_dir=out_dir, resume=resume)
        folder = write_result(result, out_dir, before_publish=_write_report if report else None)
        chain.unlink(missing_ok=True)
        # an interrupt that came as the chain finished: this fit is done, stop now
        if stop_requested():
            raise KeyboardInterrupt
        return BatchItem(str(spec_path), name, result.status, str(folder), None, False,
                         time.perf_counter() - start, action, result.typed_summary)
    except TwitchfitError as error:
        return BatchItem(str(spec_path), name, "failed", None, error.one_line(),
                         not isinstance(error, FitError), time.perf_counter() - start)
    except Exception as error:  # noqa: BLE001 - a batch reports every failure and goes on
        where = traceback.extract_tb(error.__traceback__)[-1]
        text = f"{type(error).__name__}: {error} (at {Path(where.filename).name}:{where.lineno})"
        return BatchItem(str(spec_path), name, "failed", None, text, False,
                         time.perf_counter() - start)


def _write_report(folder) -> None:
    """The ``report.html`` of a result folder about to be published (``twitchfit fit``, unless
    ``--no-report``)."""
    from ..results.report.document import write_report_if_stale

    write_report_if_stale(folder)


def _up_to_date_summary(folder: Path, spec):
    """The summary of a complete result folder made from exactly the spec's inputs, else None.

    The data files are hashed only when there is a result folder to compare with. A summary of an
    older format (twitchfit 0.1) is never up to date: the fit is made again.
    """
    from ..results.fingerprint import spec_data_items
    from ..results.summary import inputs_fingerprint, read_summary
    from ..version import __version__

    try:
        summary = read_summary(folder)
    except TwitchfitError:
        return None
    if summary.read_format != summary.format_version:
        return None
    wanted = inputs_fingerprint(spec.sha256, spec_data_items(spec), __version__)
    return summary if summary.inputs_fingerprint() == wanted else None


def _lost_fit(arguments, why: str) -> BatchItem:
    """The failed item of a spec whose worker process died twice (see
    :meth:`twitchfit.fit.workers.WorkerPool.completed`)."""
    from ..inputs.spec import load_spec

    spec_path = arguments[0]
    try:
        name = load_spec(spec_path).name
    except TwitchfitError:
        name = None
    return BatchItem(str(spec_path), name, "failed", None,
                     f"{spec_path}: the worker process fitting it died twice ({why}; out of "
                     "memory?); the other fits were not affected", False, 0.0)


def read_specs(spec_paths) -> tuple[dict, list[BatchItem]]:
    """Load and check every spec once, as ``twitchfit fit`` does before any fit starts.

    A missing file, invalid TOML or a broken schema rule in any spec is found in a second, not
    after the fits listed before it have run (minutes or hours); the specs loaded are handed to
    :func:`run_batch`, which does not load them again.

    Parameters
    ----------
    spec_paths : sequence of path

    Returns
    -------
    specs : dict of str to FitSpec
        The specs :func:`~twitchfit.inputs.spec.load_spec` accepts, keyed by the path as given.
    failures : list of BatchItem
        One failed item (``input_error`` True) per spec it rejects, in the order of
        ``spec_paths``; its ``error`` has one line per problem, each naming file, key and value.
    """
    from ..inputs.spec import load_spec

    specs, failures = {}, []
    for path in spec_paths:
        if str(path) in specs:
            continue
        try:
            specs[str(path)] = load_spec(path)
        except TwitchfitError as error:
            failures.append(BatchItem(str(path), None, "failed", None, "\n".join(error.lines()),
                                      True, 0.0))
    return specs, failures


def _check_unique_names(spec_paths, specs) -> dict[int, BatchItem]:
    """Specs that share a name would overwrite each other's folder: fail the later ones up front.

    ``specs`` are the loaded specs by path (:func:`read_specs`; a path missing there is reported
    when it is fitted). Returns the failures keyed by their position in ``spec_paths`` (the same
    file listed twice is fitted once; its later listings fail).
    """
    seen = {}
    duplicates = {}
    for position, path in enumerate(spec_paths):
        if path not in specs:
            continue  # reported when it is fitted
        name = specs[path].name
        if name in seen:
            duplicates[position] = BatchItem(
                str(path), name, "failed", None,
                f"{path}: name: {name!r} is also the name of {seen[name]}; each spec needs its own "
                "name (its output folder), and each is fitted once", True, 0.0)
        else:
            seen[name] = str(path)
    return duplicates


#: Relative cost of a trace target against a features target in :func:`estimated_cost` (a trace's
#: likelihood sums hundreds of samples per walker and step, a features target a handful of terms).
TRACE_TARGET_COST = 10


def estimated_cost(spec) -> int:
    """A rough relative cost of fitting ``spec``, used only to start the longest fits first.

    The varied parameters times the targets, a trace target counting :data:`TRACE_TARGET_COST`
    features targets: on the shipped specs this puts the four fits to traces (the pooled
    recordings, the tetanus, the longest at about 70 s on an idle 2-core machine, and the two
    single traces) first, then the temperature fit (three targets), then the single twitch
    times. It does not predict seconds: chain lengths are known only once the chains have run.
    """
    targets = sum(TRACE_TARGET_COST if getattr(target, "kind", None) == "trace" else 1
                  for target in spec.targets)
    return max(1, spec.n_varied) * max(1, targets)


def longest_first(todo, specs) -> list:
    """``todo`` (``(position, path)`` pairs) ordered by :func:`estimated_cost` of their specs,
    highest first (ties and specs that are not loaded keep their order).

    A batch on ``jobs`` workers can never end before its longest fit; started last, that fit
    runs alone while the other workers are idle (longest-processing-time-first scheduling).
    """
    def cost(entry):
        spec = specs.get(entry[1])
        return estimated_cost(spec) if spec is not None else 0

    return sorted(todo, key=cost, reverse=True)  # sorted is stable: ties keep their order


def run_batch(spec_paths, out_dir, jobs: int = 1, dask_scheduler: str | None = None,
              progress: bool = True, on_done=None, resume: bool = False,
              report: bool = False, specs: dict | None = None) -> list[BatchItem]:
    """Fit every spec and write its result folder under ``out_dir``.

    Parameters
    ----------
    spec_paths : sequence of path
    out_dir : path
    jobs : int
        Local worker processes (1: in this process, with the sampler's own progress bar for a single
        spec). A spec whose worker dies is fitted once more in a process of its own; if that dies
        too, it alone is reported failed.
    dask_scheduler : str, optional
        Address of a running Dask distributed scheduler, e.g. ``tcp://10.0.0.5:8786``; overrides
        ``jobs``.
    progress : bool or "always"
        Show progress: the sampler's bar for a single spec, one overall bar for a batch; True
        only when stderr is a terminal (:func:`twitchfit.fit.progress.show_progress`).
    on_done : callable, optional
        Called with each :class:`BatchItem` as it completes.
    resume : bool
        Continue interrupted chains and keep up-to-date result folders (see :func:`fit_one`).
    report : bool
        Write each fit's ``report.html`` with its folder (see :func:`fit_one`).
    specs : dict of str to FitSpec, optional
        The specs already loaded by :func:`read_specs` from these ``spec_paths`` (as given), so
        that they are not loaded again here; by default they are loaded here (once).

    Returns
    -------
    list of BatchItem
        In the order of ``spec_paths``. With several workers (or a Dask cluster) the fits are
        started longest first (:func:`longest_first`); each fit is the same whenever it runs.
    """
    given = [str(p) for p in spec_paths]
    specs = dict(specs or {})
    missing = [path for path in given if path not in specs]
    if missing:  # a spec that cannot be loaded fails in fit_one, with its reasons
        specs.update(read_specs(missing)[0])
    # Absolute paths, so that workers (local processes or Dask workers in other folders) read and
    # write where the batch was submitted.
    spec_paths = [str(Path(p).resolve()) if Path(p).exists() else str(p) for p in given]
    specs = {absolute: specs[path] for path, absolute in zip(given, spec_paths) if path in specs}
    out_dir = str(Path(out_dir).resolve())
    duplicates = _check_unique_names(spec_paths, specs)
    todo = [(position, path) for position, path in enumerate(spec_paths)
            if position not in duplicates]
    results = dict(duplicates)
    single = len(todo) == 1 and dask_scheduler is None
    bar = None
    if show_progress(progress) and not single:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(spec_paths), desc="fits", unit="fit", initial=len(duplicates))

    def finish(position, item):
        results[position] = item
        if bar is not None:
            bar.update(1)
            bar.set_postfix_str(f"{item.name or Path(item.spec_path).name}: {item.status}")
        if on_done is not None:
            on_done(item)

    if dask_scheduler is not None or (jobs > 1 and len(todo) > 1):
        todo = longest_first(todo, specs)
    if dask_scheduler is not None:
        arguments = [(path, out_dir, False, resume, report) for _, path in todo]
        for index, item in cluster.dask_completed(dask_scheduler, fit_one, arguments,
                                                  timeout=DASK_CONNECT_TIMEOUT_S):
            finish(todo[index][0], item)
    elif jobs <= 1 or len(todo) <= 1:
        for position, path in todo:
            finish(position, fit_one(path, out_dir, progress=progress if single else False,
                                     resume=resume, report=report))
    else:
        from .workers import WorkerPool

        # A Ctrl-C or SIGTERM stops every running fit after its current step, with its chain saved,
        # and starts nothing new (see twitchfit.fit.workers).
        with WorkerPool(min(jobs, len(todo), os.cpu_count() or 1)) as pool:
            arguments = [(path, out_dir, False, resume, report) for _, path in todo]
            for index, item in pool.completed(fit_one, arguments, on_lost=_lost_fit):
                finish(todo[index][0], item)
    if bar is not None:
        bar.close()
    return [results[position] for position in range(len(spec_paths))]
