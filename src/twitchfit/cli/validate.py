"""``twitchfit validate sbc``, ``validate recovery`` and ``validate bootstrap``: checks of a spec's
intervals.

Registered by :data:`twitchfit.cli.main.COMMANDS`; the work is :mod:`twitchfit.fit.calibration` and
:mod:`twitchfit.fit.bootstrap`.
"""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from .arguments import (
    EXIT_OK,
    finite_positive,
    non_negative_int,
    output_folder,
    positive_int,
    print_json,
)


def _truth_item(text: str) -> tuple[str, float]:
    name, _, value = text.partition("=")
    try:
        number = float(value)
    except ValueError:
        number = math.nan
    if not name or not math.isfinite(number):
        raise argparse.ArgumentTypeError(f"expected NAME=NUMBER, got {text!r}")
    return name, number


def _statuses_text(summary: dict) -> str:
    return ", ".join(f"{count} {status}" for status, count in sorted(summary["statuses"].items()))


def _checks_text(summary: dict) -> str:
    """How many replicates failed a check (the study's false-alarm rate where the model is
    right)."""
    checks = summary.get("checks") or {}
    if not checks or not summary["n"]:
        return "  checks: -"
    failing = ", ".join(f"{name} {count}" for name, count in checks["replicates_failing"].items())
    return (f"  checks: {checks['n_with_failed_check']} of {summary['n']} replicates failed a "
            f"check ({100 * checks['fraction_with_failed_check']:.1f} %; status check "
            f"{100 * checks['fraction_check']:.1f} %)" + (f": {failing}" if failing else ""))


def _fmt(value, digits: int = 3) -> str:
    return "-" if value is None else f"{value:.{digits}g}"


def _coverage_text(entry: dict, mass: str) -> str:
    value = entry["coverage"][mass]["observed"]
    return "-" if value is None else f"{100 * value:.0f} %"


def _sbc_text(summary: dict) -> str:
    lines = [(f"SBC of {summary['spec']}: {summary['n']} replicates, {summary['n_ranked']} ranked; "
             f"{_statuses_text(summary)}"),
             f"  {'parameter':12s} {'chi-square':>10s} {'p':>8s} {'50 % cov.':>10s} "
             f"{'90 % cov.':>10s}"]
    for name, entry in summary["parameters"].items():
        histogram = entry["histogram"]
        lines.append(f"  {name:12s} {_fmt(histogram['chi_square'], 4):>10s} "
                     f"{_fmt(histogram['p_value']):>8s} "
                     f"{_coverage_text(entry, '50'):>10s} {_coverage_text(entry, '90'):>10s}")
    uniformity = summary["uniformity"]
    lines.append(f"  uniformity: smallest p {_fmt(uniformity['min_p_value'])}, Bonferroni "
                 f"{_fmt(uniformity['bonferroni_p_value'])}")
    lines.append(_checks_text(summary))
    lines.extend(f"  warning: {warning}" for warning in summary["warnings"])
    return "\n".join(lines)


def _recovery_text(summary: dict) -> str:
    lines = [f"recovery for {summary['spec']}: {summary['n']} replicates; "
             f"{_statuses_text(summary)}",
             (f"  {'parameter':12s} {'truth':>10s} {'bias':>10s} {'+- s.e.':>9s} "
              f"{'rel. bias':>10s} "
             f"{'rmse':>10s} {'50 % cov.':>10s} {'90 % cov.':>10s}")]
    for name, entry in summary["parameters"].items():
        lines.append(f"  {name:12s} {_fmt(entry['truth'], 4):>10s} {_fmt(entry.get('bias')):>10s} "
                     f"{_fmt(entry.get('bias_se'), 2):>9s} "
                     f"{_fmt(entry.get('relative_bias'), 2):>10s} "
                     f"{_fmt(entry.get('rmse')):>10s} {_coverage_text(entry, '50'):>10s} "
                     f"{_coverage_text(entry, '90'):>10s}")
    lines.append(_checks_text(summary))
    return "\n".join(lines)


def _command_validate(args) -> int:
    from ..fit.calibration import (
        default_truth,
        recovery_summary,
        run_study,
        sbc_summary,
        write_study,
    )
    from ..inputs.spec import load_spec

    if args.out is not None:
        output_folder(args.out, "--out")
    spec = load_spec(args.spec)  # bad specs and outputs end here, before any replicate runs
    truth = None
    if args.study == "recovery":
        truth = default_truth(spec.path, dict(args.truth or []))
    replicates = run_study(spec.path, args.n, args.seed, truth=truth, jobs=args.jobs,
                           progress=not args.no_progress, dask_scheduler=args.dask_scheduler)
    if args.study == "sbc":
        summary = sbc_summary(replicates, spec.path, args.seed)
    else:
        summary = recovery_summary(replicates, spec.path, args.seed, truth)
    folder = None if args.out is None else write_study(summary, args.out)
    if args.json:
        shown = {key: value for key, value in summary.items() if key != "replicates"}
        print(json.dumps(shown, indent=2))
    else:
        print(_sbc_text(summary) if args.study == "sbc" else _recovery_text(summary))
        if folder is not None:
            print(f"  -> {folder}")
    return EXIT_OK


def _bootstrap_text(summary: dict, folder) -> str:
    """The side-by-side table of a bootstrap: posterior and bootstrap 90 % intervals per
    quantity."""
    blocks = "; ".join(f"{b['target']} {b['samples']} samples = {b['ms']:.4g} ms ({b['chosen_by']})"
                       for b in summary["block_length"]["targets"])
    lines = [f"block bootstrap of {summary['spec']}: {summary['n']} refits, "
             f"{summary['n_failed']} failed; fit status {summary['fit']['status']}",
             f"  block length: {blocks}",
             f"  {'quantity':10s} {'least sq.':>10s} {'posterior 90 % interval':>25s} "
             f"{'bootstrap 90 % interval':>25s} {'ratio':>6s}"]
    for name, entry in summary["quantities"].items():
        post, boot = entry["posterior"], entry["bootstrap"]
        post_text = "-" if post is None else f"[{_fmt(post['q05'], 4)}, {_fmt(post['q95'], 4)}]"
        boot_text = f"[{_fmt(boot['q05'], 4)}, {_fmt(boot['q95'], 4)}]"
        lines.append(f"  {name:10s} {_fmt(entry['least_squares'], 4):>10s} {post_text:>25s} "
                     f"{boot_text:>25s} {_fmt(entry['width_ratio'], 3):>6s}  "
                     f"{entry.get('unit') or ''}")
    lines.append("  ratio: bootstrap width / posterior width")
    lines.extend(f"  note: {note}" for note in summary["notes"])
    lines.extend(f"  warning: {warning}" for warning in summary["warnings"])
    lines.append(f"  -> {folder}")
    return "\n".join(lines)


def _command_bootstrap(args) -> int:
    from ..fit.bootstrap import (
        block_lengths,
        bootstrap_summary,
        check_block_ms,
        run_bootstrap,
        write_bootstrap,
    )
    from ..fit.calibration import prepared_spec
    from ..fit.pipeline import fit_prepared

    output_folder(args.out, "--out")
    spec, prepared = prepared_spec(str(args.spec))
    check_block_ms(prepared.problem, args.block_ms, spec.path)  # before the fit
    progress = not args.no_progress
    result = fit_prepared(spec, prepared, progress=None if progress else False)
    theta = result.least_squares.values
    blocks = block_lengths(prepared.problem, theta, args.block_ms)
    replicates = run_bootstrap(spec.path, theta, [block.samples for block in blocks], args.n,
                               args.seed, jobs=args.jobs, progress=progress)
    summary = bootstrap_summary(result, blocks, replicates, args.seed, args.block_ms)
    folder = write_bootstrap(summary, Path(args.out) / spec.name)
    if args.json:
        print_json({key: value for key, value in summary.items() if key != "replicates"})
    else:
        print(_bootstrap_text(summary, folder))
    return EXIT_OK


def _add_bootstrap(studies) -> None:
    from ..fit.bootstrap import DEFAULT_REPLICATES

    bootstrap = studies.add_parser(
        "bootstrap", help="circular block bootstrap of the least-squares fit of a trace: its "
        "90 % intervals beside the posterior's")
    bootstrap.add_argument("spec", metavar="SPEC", help="fit specification with a trace target")
    bootstrap.add_argument("--out", required=True, metavar="DIR",
                           help="writes DIR/<name>/: bootstrap.json, bootstrap.png, report.html")
    bootstrap.add_argument("--n", type=positive_int, default=DEFAULT_REPLICATES,
                           help=f"bootstrap replicates ({DEFAULT_REPLICATES})")
    bootstrap.add_argument("--block-ms", type=finite_positive, default=None, metavar="L",
                           help="block length in ms (default: automatic, Politis & White 2004)")
    bootstrap.add_argument("--seed", type=non_negative_int, default=1, help="bootstrap seed (1)")
    bootstrap.add_argument("--jobs", type=positive_int, default=1, help="worker processes (1)")
    bootstrap.add_argument("--no-progress", action="store_true", help="no progress bars")
    bootstrap.add_argument("--json", action="store_true",
                           help="print the summary (without the replicates) as plain JSON")
    bootstrap.set_defaults(handler=_command_bootstrap)


def _add_validate(commands) -> None:
    validate = commands.add_parser("validate", help="calibration studies (SBC, parameter "
                                   "recovery) and the block bootstrap")
    studies = validate.add_subparsers(dest="study", metavar="STUDY")
    studies.required = True
    sbc = studies.add_parser("sbc", help="simulation-based calibration: truths from the prior, "
                             "rank histograms and interval coverage")
    recovery = studies.add_parser("recovery", help="fit synthetic data from known parameters: "
                                  "bias and interval coverage")
    for parser, out_required in ((sbc, True), (recovery, False)):
        parser.add_argument("spec", metavar="SPEC", help="fit specification, fits/*.toml")
        parser.add_argument("--n", type=positive_int, default=20, help="replicates (20)")
        parser.add_argument("--out", required=out_required, metavar="DIR",
                            help="study folder: JSON summary, figure and report.html")
        parser.add_argument("--seed", type=non_negative_int, default=1, help="study seed (1)")
        parser.add_argument("--jobs", type=positive_int, default=1, help="worker processes (1)")
        parser.add_argument("--dask-scheduler", metavar="ADDRESS",
                            help="run the replicates on the Dask cluster of this scheduler "
                            "(tcp://HOST:PORT) instead of --jobs")
        parser.add_argument("--no-progress", action="store_true", help="no progress bar")
        parser.add_argument("--json", action="store_true", help="print the summary as plain JSON")
        parser.set_defaults(handler=_command_validate)
    _add_bootstrap(studies)
    recovery.add_argument("--truth", type=_truth_item, action="append", metavar="NAME=VALUE",
                          help="true value of a varied parameter (default: the spec's values)")


#: The sub-commands of this module: name -> function adding its parser to the sub-parser collection.
PARSERS = {"validate": _add_validate}
