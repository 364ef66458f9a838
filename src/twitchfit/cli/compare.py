"""``twitchfit compare``: fits of the same data ranked by PSIS-LOO, with AIC and BIC beside.

Registered by :data:`twitchfit.cli.main.COMMANDS`; a thin layer over
:mod:`twitchfit.results.compare`.
"""
from __future__ import annotations

from .arguments import EXIT_OK, check_plot_option, output_file, print_json


def _command_compare(args) -> int:
    from ..files import write_json
    from ..results.compare import load_fits, rank_fits
    from ..results.compare.text import format_comparison
    from .results import _refuse_inputs_as_outputs, _result_dirs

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


#: The sub-commands of this module.
PARSERS = {"compare": _add_compare}
