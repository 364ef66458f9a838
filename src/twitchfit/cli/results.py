"""Sub-commands on finished fits: ``twitchfit report``, ``twitchfit compare``, ``twitchfit export``
and ``twitchfit db``.

Registered by :data:`twitchfit.cli.main.COMMANDS`. Each is a thin layer over
:mod:`twitchfit.results.report`, :mod:`twitchfit.results.compare` and
:mod:`twitchfit.results.database`; errors are
:class:`~twitchfit.errors.TwitchfitError` and become one line and exit status 2 in
:func:`twitchfit.cli.main`.
"""
from __future__ import annotations

import functools
import json
import sys
from pathlib import Path

from ..errors import DataError
from ..files import resolve_path
from ..model.vocabulary import STATUSES
from .arguments import (
    EXIT_FAILED,
    EXIT_OK,
    check_plot_option,
    output_file,
    output_folder,
    positive_int,
    print_json,
)


def _result_dirs(paths) -> list[Path]:
    """Result folders named on the command line; a folder of result folders gives those in it."""
    from ..results.folder import find_result_dirs
    from ..results.summary.file import SUMMARY_FILE

    folders = []
    for text in paths:
        resolve_path(text, "RESULT_DIR")  # a NUL, '~nosuchuser' or a symlink loop: one line
        path = Path(text)
        if (path / SUMMARY_FILE).is_file():
            folders.append(path)
            continue
        if not path.is_dir():
            what = "is a file, not a result folder" if path.exists() else "no such result folder"
            raise DataError(what, file=str(path), field="RESULT_DIR", value=str(path))
        inside = find_result_dirs(path)
        if not inside:
            raise DataError("neither a result folder (no summary.json) nor a folder of result "
                            "folders",
                            file=str(path), field="RESULT_DIR", value=str(path))
        folders.extend(inside)
    return folders


def _refuse_inputs_as_outputs(outputs, folders, besides=()) -> None:
    """Refuse an output that is a file the command reads (one of the result folders' files but
    ``besides``): writing it would replace the input. ``outputs`` are (option, path) pairs."""
    from ..results.contents import files_read

    inputs = files_read(folders, besides)
    for option, path in outputs:
        read = inputs.get(resolve_path(path, option))
        if read is not None:
            raise DataError(f"is an input of this command ({read}); writing it would replace it: "
                            "choose another output", file=str(path), field=option, value=str(path))


def _refuse_shared_targets(targets, folders, option: str) -> None:
    """Refuse two results written to one file (same-named result folders into one ``--out``
    folder, or one folder given twice), rather than keep only the last."""
    seen = {}
    for target, folder in zip(targets, folders):
        key = resolve_path(target, option)
        if key in seen:
            first = seen[key]
            why = (f"the result folder {str(folder)!r} is given twice" if
                   resolve_path(first) == resolve_path(folder) else
                   f"the result folders {str(first)!r} and {str(folder)!r} would both be "
                   "written to it; report them to different --out folders")
            raise DataError(why, file=str(target), field=option, value=str(target))
        seen[key] = folder


def _sqlite_file(url):
    """The SQLite file a ``--db`` value names, or None (another database, or an invalid URL, which
    the export reports itself)."""
    from ..results.database.connect import parse_url, sqlite_database_file

    try:
        return sqlite_database_file(parse_url(url))
    except DataError:
        return None


def _naming_db_option(command):
    """Wrap a command so that errors in the database URL name the option (``--db``), not ``url``."""
    @functools.wraps(command)
    def wrapped(args) -> int:
        try:
            return command(args)
        except DataError as error:
            if error.field != "url":
                raise
            raise DataError(error.message, file=error.file, field="--db",
                            value=error.value) from None
    return wrapped


def default_report_jobs() -> int:
    """Worker processes of ``report --index`` without ``--jobs``: one per core the process may
    use (drawing a report's figures is matplotlib work, about a second each; only reports that
    are not current are drawn, and one alone is drawn in this process)."""
    import os

    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on every platform
        return max(1, os.cpu_count() or 1)


def _command_report(args) -> int:
    from ..files import write_text_atomic
    from ..results.report import REPORT_FILE, render_report, write_reports_and_index
    from ..results.report.document import report_scripts, write_report_files

    javascript = "inline" if args.inline_js else "shared"
    if args.jobs is not None and args.jobs > 1 and not args.index:
        raise DataError("--jobs is for --index (the reports of a results folder)", field="--jobs",
                        value=args.jobs)
    if args.index:
        if len(args.result_dirs) != 1:
            raise DataError("--index takes one RESULTS_DIR (the --out folder of twitchfit fit)",
                            field="--index", value=" ".join(args.result_dirs))
        jobs = args.jobs if args.jobs is not None else default_report_jobs()
        written = write_reports_and_index(args.result_dirs[0], javascript, jobs=jobs)
        for failure_folder, message in written.failures:
            print(f"twitchfit: error: could not write the report of {failure_folder}: {message}",
                  file=sys.stderr)
        for path in written.reports:
            print(f"wrote {path}")
        for path in written.unchanged:
            print(f"up to date {path}")
        print(f"wrote {written.index}")
        return EXIT_FAILED if written.failures else EXIT_OK
    folders = _result_dirs(args.result_dirs)
    if args.out and len(folders) > 1:
        out_dir = output_folder(args.out, "--out")
        targets = [out_dir / f"{folder.name}.html" for folder in folders]
    elif args.out:
        targets = [output_file(args.out, "--out")]
    else:
        targets = [folder / REPORT_FILE for folder in folders]
    _refuse_shared_targets(targets, folders, "--out" if args.out else "RESULT_DIR")
    _refuse_inputs_as_outputs([("--out", target) for target in targets], folders,
                              besides=(REPORT_FILE,))
    # Every report is rendered before the first is written, so a bad folder leaves nothing behind
    # (nor the draws.csv and assets/plotly.min.js the interactive reports load).
    depth = 0 if args.out else 1
    texts = [render_report(folder, report_scripts(javascript, depth)) for folder in folders]
    for folder, target, text in zip(folders, targets, texts):
        write_report_files(folder, target.parent.parent if depth else target.parent, javascript)
        print(f"wrote {write_text_atomic(target, text)}")
    return EXIT_OK


def _command_compare(args) -> int:
    from ..files import write_json
    from ..results.compare import load_fits, rank_fits
    from ..results.compare.text import format_comparison

    if args.out:
        output_file(args.out, "--out")
    check_plot_option(args)
    folders = _result_dirs(args.result_dirs)
    _refuse_inputs_as_outputs([(option, path) for option, path in
                               (("--out", args.out), ("--plot", args.plot)) if path], folders)
    fits = load_fits(folders)
    comparison = rank_fits(fits)
    if args.json:
        print_json(comparison.summary())
    else:
        print(format_comparison(comparison))
    if args.out:
        write_json(comparison.summary(), args.out)
        print(f"wrote {args.out}")
    if args.plot:
        from ..plots import save_figure
        from ..results.compare.figure import comparison_figure

        print(f"wrote {save_figure(comparison_figure(comparison, fits), args.plot)}")
    return EXIT_OK


@_naming_db_option
def _command_export(args) -> int:
    from ..results.database import (
        export_csv,
        export_json,
        export_parquet,
        export_results,
        format_export_report,
        require_pyarrow,
    )
    from ..results.database.connect import connect, is_in_memory, parse_url

    for option, path, check in (("--csv", args.csv, output_folder),
                                ("--parquet", args.parquet, output_folder),
                                ("--json", args.json_file, output_file)):
        if path:
            check(path, option)
    if args.parquet:
        require_pyarrow()
    folders = _result_dirs(args.result_dirs)
    database_file = _sqlite_file(args.db)
    _refuse_inputs_as_outputs([(option, path) for option, path in
                               (("--db", database_file), ("--json", args.json_file)) if path],
                              folders)
    # An in-memory database (sqlite://) lives as long as its engine: one engine for the export and
    # the files written from it (else --csv would read a new, empty database).
    engine = connect(args.db, create=True) if is_in_memory(parse_url(args.db)) else None
    database = args.db if engine is None else engine
    try:
        report = export_results(folders, database)
        if args.json_output:
            print(json.dumps(report.summary() if hasattr(report, "summary") else str(report),
                             indent=2))
        else:
            print(format_export_report(report))
        if args.csv:
            for path in export_csv(database, args.csv):
                print(f"wrote {path}")
        if args.parquet:
            for path in export_parquet(database, args.parquet):
                print(f"wrote {path}")
        if args.json_file:
            print(f"wrote {export_json(database, args.json_file)}")
    finally:
        if engine is not None:
            engine.dispose()
    return EXIT_OK


@_naming_db_option
def _command_db_list(args) -> int:
    from ..results.database import format_fit_list, list_fits

    frame = list_fits(args.db, species=args.species, muscle=args.muscle, status=args.status)
    if args.json:
        print(frame.to_json(orient="records", indent=2))
    else:
        print(format_fit_list(frame))
    return EXIT_OK


@_naming_db_option
def _command_db_show(args) -> int:
    from ..results.database import format_fit, get_fit

    details = get_fit(args.db, args.name)
    if args.json:
        records = {key: json.loads(frame.to_json(orient="records"))
                   for key, frame in details.items()}
        print(json.dumps(records, indent=2))
    else:
        print(format_fit(details))
    return EXIT_OK


def _add_report(commands) -> None:
    report = commands.add_parser("report", help="self-contained HTML reports of finished fits")
    report.add_argument("result_dirs", nargs="+", metavar="RESULT_DIR",
                        help="result folder(s) DIR/<name>, or the folder holding them")
    report.add_argument("--out", metavar="FILE",
                        help="output file (one fit) or folder (several); "
                        "default RESULT_DIR/report.html")
    report.add_argument("--index", action="store_true",
                        help="RESULT_DIR is a results folder: write every fit's report and "
                        "index.html")
    report.add_argument("--inline-js", action="store_true",
                        help="put plotly.js inside every page written (one file to e-mail, "
                        "4.8 MB more) instead of one shared assets/plotly.min.js beside the "
                        "results")
    report.add_argument("--jobs", type=positive_int, default=None,
                        help="with --index: worker processes drawing the reports that are not "
                        "current (default: one per core; the reports are the same either way)")
    report.set_defaults(handler=_command_report)


def _add_compare(commands) -> None:
    compare = commands.add_parser(
        "compare", help="rank fits of the same data by PSIS-LOO (with AIC and BIC)",
        description="Rank fits of the same data (different models, noise models or varied "
        "parameters) by PSIS-LOO from each posterior.nc (arviz.loo, arviz.compare), with AIC and "
        "BIC of the least-squares stage. Fits of different data are refused.")
    compare.add_argument("result_dirs", nargs="+", metavar="RESULT_DIR",
                         help="result folders DIR/<name> (at least two), or a folder holding them")
    compare.add_argument("--json", action="store_true",
                         help="print the rows, best first, as plain JSON")
    compare.add_argument("--out", metavar="FILE", help="also write the JSON rows to FILE")
    compare.add_argument("--plot", metavar="FILE",
                         help="figure of the fits over the data and their residuals")
    compare.set_defaults(handler=_command_compare)


def _add_export(commands) -> None:
    export = commands.add_parser("export", help="put finished fits into the parameter database")
    export.add_argument("result_dirs", nargs="+", metavar="RESULT_DIR",
                        help="result folder(s) DIR/<name>, or the folder holding them")
    export.add_argument("--db", default="params.sqlite",
                        help="SQLite file or any SQLAlchemy URL (default params.sqlite)")
    export.add_argument("--csv", metavar="DIR", help="also write every table as CSV into DIR")
    export.add_argument("--parquet", metavar="DIR",
                        help="also write every table as Parquet into DIR")
    export.add_argument("--json", dest="json_file", metavar="FILE",
                        help="also write the whole database as one plain-JSON file")
    export.add_argument("--print-json", dest="json_output", action="store_true",
                        help="print what was exported as JSON")
    export.set_defaults(handler=_command_export)


def _add_db(commands) -> None:
    database = commands.add_parser("db", help="what the parameter database holds")
    sub = database.add_subparsers(dest="db_command", metavar="ACTION", required=True)
    listing = sub.add_parser("list", help="one line per stored fit")
    listing.add_argument("--db", default="params.sqlite", help="SQLite file or SQLAlchemy URL")
    listing.add_argument("--species", help="only fits whose species contains this text")
    listing.add_argument("--muscle", help="only fits whose muscle contains this text")
    listing.add_argument("--status", help="only fits with this status: "
                         + ", ".join(STATUSES))
    listing.add_argument("--json", action="store_true", help="print plain JSON")
    listing.set_defaults(handler=_command_db_list)
    show = sub.add_parser("show", help="everything stored for one fit")
    show.add_argument("name", help="the fit's name")
    show.add_argument("--db", default="params.sqlite", help="SQLite file or SQLAlchemy URL")
    show.add_argument("--json", action="store_true", help="print plain JSON")
    show.set_defaults(handler=_command_db_show)


#: The sub-commands of this module: name -> function adding its parser to the sub-parser collection.
PARSERS = {"report": _add_report, "compare": _add_compare, "export": _add_export,
           "db": _add_db}
