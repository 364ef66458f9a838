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
    from ..fit.batch import run_batch

    output_folder(args.out, "--out")
    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        items = run_batch(args.specs, args.out, jobs=args.jobs, dask_scheduler=args.dask_scheduler,
                          progress=not args.no_progress, resume=args.resume)
    except KeyboardInterrupt:
        print(f"twitchfit: interrupted; {_kept_chains(args.out)}", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        signal.signal(signal.SIGTERM, previous)
    failed = [item for item in items if item.status == "failed"]
    if args.json:
        print(json.dumps([item.summary() for item in items], indent=2))
    else:
        for item in items:
            if item.status == "failed":
                continue
            print(_one_fit_text(item.fit_summary, item))
        if len(items) > 1:
            counts = {}
            for item in items:
                counts[item.status] = counts.get(item.status, 0) + 1
            print("batch: " + ", ".join(f"{n} {status}" for status, n in sorted(counts.items())))
    for item in failed:
        print(f"twitchfit: error: {item.error}", file=sys.stderr)
    if failed:
        return EXIT_USAGE if all(item.input_error for item in failed) else EXIT_FAILED
    return EXIT_OK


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


def _one_fit_text(summary, item) -> str:
    """The lines printed for one fit: status, warnings, parameters and sampler (from its
    :class:`~twitchfit.results.summary.Summary`)."""
    done = {"fitted": "", "resumed": ", interrupted chain continued",
            "up_to_date": ", up to date: kept (same spec, data and version)"}[item.action]
    lines = [f"{summary.name}: {summary.status}  ({item.seconds:.1f} s{done}) -> {item.result_dir}"]
    for entry in summary.failed_checks:
        lines.append(f"  check failed: {entry.sentence}")
    for warning in summary.warnings:
        lines.append(f"  warning: {warning}")
    least = summary.least_squares["parameters"]
    posterior = (summary.posterior or {}).get("parameters", {})
    lines.append(f"  {'parameter':12s} {'least sq.':>11s} {'stderr':>10s} {'post. median':>13s} "
                 f"{'90 % interval':>25s}")
    for name, entry in least.items():
        post = posterior.get(name)
        interval = "" if not post else f"[{_fmt(post['q05'])}, {_fmt(post['q95'])}]"
        lines.append(f"  {name:12s} {_fmt(entry['value']):>11s} {_fmt(entry['stderr']):>10s} "
                     f"{_fmt(post['median']) if post else '-':>13s} {interval:>25s}")
    derived = (summary.posterior or {}).get("derived", {})
    for name in ("t_c", "t_half", "f_peak"):
        if name in derived:
            d = derived[name]
            interval = "[" + _fmt(d["q05"]) + ", " + _fmt(d["q95"]) + "]"
            lines.append(f"  {name:12s} {_fmt(summary.least_squares_derived.get(name)):>11s} "
                         f"{'':>10s} {_fmt(d['median']):>13s} {interval:>25s}")
    diagnostics = summary.diagnostics
    if diagnostics:
        taus = [t for t in diagnostics["tau"].values() if t is not None]
        lines.append(f"  sampler: {diagnostics['n_steps']} steps, "
                     f"{diagnostics['chain_length_in_tau']:.0f} x max tau ({max(taus):.0f}), "
                     f"acceptance {diagnostics['acceptance_fraction']:.2f}, "
                     f"converged {diagnostics['converged']}")
    return "\n".join(lines)


def _add_fit(commands) -> None:
    fit = commands.add_parser("fit", help="fit specs: least squares, then the emcee posterior")
    fit.add_argument("specs", nargs="+", metavar="SPEC", help="fit specification(s), fits/*.toml")
    fit.add_argument("--out", default="results",
                     help="parent folder of the result folders (results)")
    fit.add_argument("--jobs", type=positive_int, default=1, help="local worker processes (1)")
    fit.add_argument("--dask-scheduler", metavar="ADDRESS",
                     help="run the batch on an existing Dask distributed scheduler")
    fit.add_argument("--no-progress", action="store_true", help="no progress bars")
    fit.add_argument("--resume", action="store_true",
                     help="continue interrupted chains (OUT/<name>.chain.h5) and keep result "
                     "folders that are up to date with their spec and data")
    fit.add_argument("--json", action="store_true", help="print a plain-JSON list of outcomes")
    fit.set_defaults(handler=_command_fit)


#: The sub-commands of this module: name -> function adding its parser to the sub-parser collection.
PARSERS = {"fit": _add_fit}
