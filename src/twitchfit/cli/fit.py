"""``twitchfit fit``: the fitting pipeline on specs (see :data:`twitchfit.cli.main.COMMANDS`)."""
from __future__ import annotations

import json
import signal
import sys

from .arguments import (
    EXIT_FAILED,
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_USAGE,
    output_folder,
    positive_int,
)


def _interrupt(signum, frame):
    """SIGTERM (a scheduler stopping the job) is handled like Ctrl-C: save the chain, then stop."""
    raise KeyboardInterrupt


def _command_fit(args) -> int:
    from ..fit.batch import read_specs, run_batch

    output_folder(args.out, "--out")
    specs, unreadable = read_specs(args.specs)  # each spec loaded once, here
    if unreadable:
        # Every spec is checked before the first fit starts: a typo in the last of 20 specs is
        # reported now, and nothing is fitted until all of them are valid.
        if args.json:
            print(json.dumps([item.summary() for item in unreadable], indent=2))
        for line in (line for item in unreadable for line in item.error.splitlines()):
            print(f"twitchfit: error: {line}", file=sys.stderr)
        return EXIT_USAGE
    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        items = run_batch(args.specs, args.out, jobs=args.jobs, dask_scheduler=args.dask_scheduler,
                          progress=progress_option(args), resume=args.resume,
                          report=args.report, specs=specs)
    except KeyboardInterrupt:
        print(f"twitchfit: interrupted; {_kept_chains(args.out)}", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        signal.signal(signal.SIGTERM, previous)
    failed = [item for item in items if item.status == "failed"]
    if args.json:
        print(json.dumps([item.summary() for item in items], indent=2))
    else:
        finished = [item for item in items if item.status != "failed"]
        batch = len(items) > 1
        for item in finished:
            print(_one_fit_text(item.fit_summary, item, brief=batch))
        if batch:
            shared = shared_warnings([item.fit_summary.warnings for item in finished])
            if shared:
                print("warnings of several fits (each counted once):")
                for warning, count in shared:
                    print(f"  {count} fits: {warning}")
            counts = {}
            for item in items:
                counts[item.status] = counts.get(item.status, 0) + 1
            print("batch: " + ", ".join(f"{n} {status}" for status, n in sorted(counts.items())))
    for item in failed:
        print(f"twitchfit: error: {item.error}", file=sys.stderr)
    if failed:
        return EXIT_USAGE if all(item.input_error for item in failed) else EXIT_FAILED
    return EXIT_OK


def progress_option(args):
    """``progress`` of :func:`~twitchfit.fit.batch.run_batch` from ``--progress`` and
    ``--no-progress``: False, ``"always"``, or True (bars on a terminal only)."""
    from ..fit.progress import ALWAYS

    if args.no_progress:
        return False
    return ALWAYS if getattr(args, "progress", False) else True


def _kept_chains(out) -> str:
    """What an interrupt left in the output folder ``out``: the chains saved, or that there are
    none (an interrupt before the first sampler step, in least squares say)."""
    from pathlib import Path

    from ..fit.checkpoint import SUFFIX

    chains = sorted(path.name for path in Path(out).glob(f"*{SUFFIX}"))
    if not chains:
        return ("no chain had been sampled yet, so nothing was kept: run the same command again "
                "to start over")
    return (f"the chains sampled so far are kept in {out}/ ({', '.join(chains)}): run the same "
            "command with --resume to continue them")


def _fmt(value, digits=4):
    return "-" if value is None else f"{value:.{digits}g}"


def warning_kind(warning: str) -> str:
    """A short name for the kind of a warning, to count a fit's warnings in one line."""
    if warning.startswith("the data do not determine"):
        return "left to the prior by the data"
    if warning.startswith(("infeasible", "not converged")):
        return warning.split(":", 1)[0]
    if ": no prior was given" in warning:
        return "no prior: uniform over the bounds assumed"
    if ": not reachable" in warning:
        return "target not reachable"
    head = warning.split(":", 1)[0]
    words = head.split()
    return head if len(words) <= 6 else " ".join(words[:6]) + " ..."


def warnings_line(warnings) -> str:
    """``3 warnings (summary.json, report.html): infeasible; left to the prior by the data x2``."""
    kinds = {}
    for warning in warnings:
        kind = warning_kind(warning)
        kinds[kind] = kinds.get(kind, 0) + 1
    listed = "; ".join(kind if n == 1 else f"{kind} x{n}" for kind, n in kinds.items())
    return (f"{len(warnings)} warning{'s' if len(warnings) != 1 else ''} (in full in its "
            f"summary.json and report): {listed}")


def shared_warnings(warning_lists) -> list[tuple[str, int]]:
    """The warnings that several fits give word for word, with the number of fits giving each,
    most frequent first (ties in the order they first appear)."""
    counts = {}
    for warnings in warning_lists:
        for warning in dict.fromkeys(warnings):
            counts[warning] = counts.get(warning, 0) + 1
    return sorted(((w, n) for w, n in counts.items() if n > 1), key=lambda entry: -entry[1])


def _one_fit_text(summary, item, brief: bool = False) -> str:
    """The lines printed for one fit: status, warnings, parameters and sampler (from its
    :class:`~twitchfit.results.summary.Summary`); ``brief`` (a batch) counts the warnings in one
    line instead of printing each."""
    done = {"fitted": "", "resumed": ", interrupted chain continued",
            "up_to_date": ", up to date: kept (same spec, data and version)"}[item.action]
    lines = [f"{summary.name}: {summary.status}  ({item.seconds:.1f} s{done}) -> {item.result_dir}"]
    for entry in summary.failed_checks:
        lines.append(f"  check failed: {entry.sentence}")
    if brief and summary.warnings:
        lines.append(f"  {warnings_line(summary.warnings)}")
    elif not brief:
        lines.extend(f"  warning: {warning}" for warning in summary.warnings)
    least = summary.least_squares["parameters"]
    posterior = (summary.posterior or {}).get("parameters", {})
    width = max([12, *(len(name) for name in least)])  # copies per condition have long names
    lines.append(f"  {'parameter':{width}s} {'least sq.':>11s} {'stderr':>10s} "
                 f"{'post. median':>13s} {'90 % interval':>25s}")
    for name, entry in least.items():
        post = posterior.get(name)
        interval = "" if not post else f"[{_fmt(post['q05'])}, {_fmt(post['q95'])}]"
        lines.append(f"  {name:{width}s} {_fmt(entry['value']):>11s} {_fmt(entry['stderr']):>10s} "
                     f"{_fmt(post['median']) if post else '-':>13s} {interval:>25s}")
    footnote = _dash_footnote(least, posterior)
    derived = (summary.posterior or {}).get("derived", {})
    for name in ("t_c", "t_half", "f_peak"):
        if name in derived:
            d = derived[name]
            interval = "[" + _fmt(d["q05"]) + ", " + _fmt(d["q95"]) + "]"
            lines.append(f"  {name:{width}s} {_fmt(summary.least_squares_derived.get(name)):>11s} "
                         f"{'':>10s} {_fmt(d['median']):>13s} {interval:>25s}")
    if footnote:
        lines.append(f"  {footnote}")
    diagnostics = summary.diagnostics
    if diagnostics:
        taus = [t for t in diagnostics["tau"].values() if t is not None]
        lines.append(f"  sampler: {diagnostics['n_steps']} steps, "
                     f"{diagnostics['chain_length_in_tau']:.0f} x max tau ({max(taus):.0f}), "
                     f"acceptance {diagnostics['acceptance_fraction']:.2f}, "
                     f"converged {diagnostics['converged']}")
    return "\n".join(lines)


def _dash_footnote(least: dict, posterior: dict) -> str:
    """The line under the parameter table that says what its dashes mean ("" when it has none).

    A least-squares standard error is missing (None in summary.json) where ``J^T J`` is singular:
    some direction of the parameters is not determined by the data at the optimum, so no
    covariance exists (as in lmfit); a posterior column is empty when no posterior was sampled.
    """
    notes = []
    if any(entry["stderr"] is None for entry in least.values()):
        notes.append("stderr '-': no least-squares standard error, because the data do not "
                     "determine every direction at the optimum (singular covariance); quote the "
                     "posterior interval instead")
    if not posterior:
        notes.append("posterior '-': no posterior was sampled (see the warnings)")
    return "; ".join(notes)


def _add_fit(commands) -> None:
    fit = commands.add_parser("fit", help="fit specs: least squares, then the emcee posterior")
    fit.add_argument("specs", nargs="+", metavar="SPEC", help="fit specification(s), fits/*.toml")
    fit.add_argument("--out", default="results",
                     help="parent folder of the result folders (results)")
    fit.add_argument("--jobs", type=positive_int, default=1, help="local worker processes (1)")
    fit.add_argument("--dask-scheduler", metavar="ADDRESS",
                     help="run the batch on an existing Dask distributed scheduler")
    bars = fit.add_mutually_exclusive_group()
    bars.add_argument("--no-progress", action="store_true", help="no progress bars")
    bars.add_argument("--progress", action="store_true",
                      help="progress bars even when stderr is not a terminal (a log file); "
                      "without it they are drawn only on a terminal")
    fit.add_argument("--resume", action="store_true",
                     help="continue interrupted chains (OUT/<name>.chain.h5) and keep result "
                     "folders that are up to date with their spec and data")
    reports = fit.add_mutually_exclusive_group()
    reports.add_argument("--no-report", dest="report", action="store_false",
                         help="do not draw each fit's report.html now (twitchfit report "
                         "--index draws it later, about a second a fit)")
    reports.add_argument("--report", dest="report", action="store_true",
                         help="write each fit's report.html with its folder (the default; as "
                         "twitchfit report would, so report --index finds it current)")
    fit.set_defaults(report=True)
    fit.add_argument("--json", action="store_true", help="print a plain-JSON list of outcomes")
    fit.set_defaults(handler=_command_fit)


#: The sub-commands of this module: name -> function adding its parser to the sub-parser collection.
PARSERS = {"fit": _add_fit}
