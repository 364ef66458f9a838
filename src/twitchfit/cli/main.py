"""The ``twitchfit`` command line: parse, call the library, print, and map errors to exit status 2.

Every sub-command prints human-readable text by default and plain JSON with ``--json``. Bad input
(a non-positive or non-numeric rate, a missing file, an invalid spec) ends with one line on stderr naming
the argument or file, field and value, and exit status 2; never a traceback.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys

from ..errors import TwitchfitError
from ..model.parameters import PAPER_FEATURES, PAPER_PARAMETERS, PARAMETER_NAMES

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USAGE = 2


class UsageError(Exception):
    """A command-line argument is invalid (reported in one line, exit status 2)."""


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line and an exception, not usage text and sys.exit."""

    def error(self, message):
        raise UsageError(f"{self.prog}: {message}")


def _finite_positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f"must be a finite positive number, got {text!r}")
    return value


def _int_at_least(text: str, minimum: int) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number, got {text!r}") from None
    if value < minimum:
        raise argparse.ArgumentTypeError(f"must be at least {minimum}, got {text!r}")
    return value


def _positive_int(text: str) -> int:
    return _int_at_least(text, 1)


def _non_negative_int(text: str) -> int:
    return _int_at_least(text, 0)


def _add_model_options(parser) -> None:
    group = parser.add_argument_group("model parameters (rates in 1/ms; defaults: the paper's values)")
    for name in PARAMETER_NAMES:
        default = getattr(PAPER_PARAMETERS, name)
        group.add_argument(f"--{name.replace('_', '-')}", dest=name, type=_finite_positive,
                           default=default, metavar="VALUE", help=f"{name} (default {default})")


def _model_parameters(args) -> dict[str, float]:
    return {name: getattr(args, name) for name in PARAMETER_NAMES}


def _print_json(payload) -> None:
    """Print plain JSON: NaN and infinities (e.g. an undefined distance) become null."""
    from ..results.folder import json_ready

    print(json.dumps(json_ready(payload), indent=2, allow_nan=False))


def _features_payload(parameters) -> dict:
    """Exact features, the ode45-like grid reading, and the paper's numbers at its own parameter set."""
    from ..model.features import twitch_features
    from ..model.reference import features_from_grid

    exact = twitch_features(**parameters)
    grid_t_c, grid_t_half, grid_f_peak = features_from_grid(**parameters)
    payload = {
        "parameters": parameters,
        "exact": exact.summary(),
        "ode45_like_grid": {"t_c": grid_t_c, "t_half": grid_t_half, "f_peak": grid_f_peak,
                            "method": "scipy solve_ivp RK45, rtol 1e-3, atol 1e-6, read off a 0.1 ms grid"},
    }
    if parameters == PAPER_PARAMETERS.as_dict():
        payload["paper"] = dict(PAPER_FEATURES, method="MATLAB ode45 output (paper Fig. 5)")
    return payload


def _print_features(payload) -> None:
    exact = payload["exact"]
    grid = payload["ode45_like_grid"]
    print("twitch features (time after stimulus, ms)")
    print(f"  {'':28s} {'t_c':>10s} {'t_half':>10s} {'f_peak':>12s}")
    print(f"  {'exact (closed form)':28s} {exact['t_c']:10.4f} {exact['t_half']:10.4f} "
          f"{exact['f_peak']:12.6g}")
    print(f"  {'ode45-like, 0.1 ms grid':28s} {grid['t_c']:10.4f} {grid['t_half']:10.4f} "
          f"{grid['f_peak']:12.6g}")
    if "paper" in payload:
        paper = payload["paper"]
        print(f"  {'paper (MATLAB ode45)':28s} {paper['t_c']:10.4f} {paper['t_half']:10.4f}")
    print(f"  impulse (force-time integral): {exact['impulse']:.6g} model units x ms")


def _check_plot_option(args) -> None:
    """Refuse a ``--plot`` path that cannot take a figure, before anything is computed or written."""
    if args.plot:
        from ..plots import check_figure_path

        check_figure_path(args.plot, "--plot")


def _command_simulate(args) -> int:
    import numpy as np

    from ..model.features import twitch_features
    from ..model.closed_form import simulate
    from ..results.folder import atomic_path, check_output_path

    if args.out:
        check_output_path(args.out, "--out")
    _check_plot_option(args)
    parameters = _model_parameters(args)
    time = np.arange(0.0, args.t_max + 0.5 * args.dt, args.dt)
    frame = simulate(time, **parameters)
    payload = _features_payload(parameters)
    figure = None
    if args.plot:
        from ..plots import save_figure, twitch_figure

        figure = twitch_figure(frame, twitch_features(**parameters), payload.get("paper"))
    # Everything is computed before the first file is written; each file is written atomically.
    if args.out:
        with atomic_path(args.out) as temporary:
            frame.to_csv(temporary, index=False, float_format="%.12g")
        payload["csv"] = str(args.out)
    if figure is not None:
        save_figure(figure, args.plot)
        payload["plot"] = str(args.plot)
    if args.json:
        _print_json(payload)
    else:
        _print_features(payload)
        if args.out:
            print(f"wrote {args.out} ({len(frame)} rows: t, P, C, F)")
        if args.plot:
            print(f"wrote {args.plot} (normalised P, C, F as in Fig. 4; the twitch with t_c and t_1/2 as in Fig. 5)")
    return EXIT_OK


def _command_features(args) -> int:
    payload = _features_payload(_model_parameters(args))
    if args.json:
        _print_json(payload)
    else:
        _print_features(payload)
    return EXIT_OK


def _command_mechanics(args) -> int:
    import numpy as np

    from ..model.mechanics import internal_forces, lead_lag, viscoelastic_constants

    _check_plot_option(args)
    parameters = _model_parameters(args)
    constants = viscoelastic_constants(parameters["k2_star"], parameters["k3"], args.stiffness,
                                       args.dforce_dcalcium)
    claim = lead_lag(**parameters, dforce_dcalcium=args.dforce_dcalcium)
    payload = {"parameters": parameters, "viscoelastic_constants": constants.summary(),
               "lead_lag": claim.summary()}
    if args.plot:
        from ..plots import internal_forces_figure, save_figure

        time = np.linspace(0.0, args.t_max, 2001)
        frame = internal_forces(time, **parameters, dforce_dcalcium=args.dforce_dcalcium)
        save_figure(internal_forces_figure(frame, claim, constants), args.plot)
        payload["plot"] = str(args.plot)
    if args.json:
        _print_json(payload)
        return EXIT_OK
    summary = constants.summary()
    print("energetic-viscoelastic constants (eqs. 18-29)")
    for name, unit in (("tau3", "ms"), ("tau2_star", "ms"), ("c1", "force ms/length"),
                       ("c12", "force ms/length"), ("c2", "force ms/length")):
        value = summary[name]
        print(f"  {name:10s} {'inf' if value is None else f'{value:.6g}':>12s} {unit}")
    if constants.warning:
        print(f"  warning: {constants.warning}")
    crossing = "never" if claim.crossing_time is None else f"at {claim.crossing_time:.4g} ms"
    print(f"F_A = (dF/dC) C peaks at {claim.active_peak_time:.4g} ms, F at {claim.force_peak_time:.4g} ms; "
          f"they cross {crossing}")
    print(f"  F_A > F throughout the rise: {claim.leads_during_rise}; "
          f"F_A < F after the crossing: {claim.lags_during_relaxation}")
    if args.plot:
        print(f"wrote {args.plot}")
    return EXIT_OK


def _command_feasibility(args) -> int:
    from ..model.feasibility import describe, feasibility

    if (args.t_c is None) != (args.t_half is None):
        raise UsageError("twitchfit feasibility: give both --t-c and --t-half, or neither (map only)")
    _check_plot_option(args)
    payload = {}
    points = []
    if args.t_c is not None:
        result = feasibility(args.t_c, args.t_half, args.t_c_sd, args.t_half_sd)
        payload = result.summary()
        payload["description"] = describe(result)
        points.append({"t_c": args.t_c, "t_half": args.t_half, "label": "your twitch"})
    if args.plot:
        from ..inputs.literature import load_literature
        from ..plots import feasibility_figure, save_figure

        save_figure(feasibility_figure(load_literature(), points), args.plot)
        payload["plot"] = str(args.plot)
    if args.json:
        _print_json(payload)
    else:
        if "description" in payload:
            print(f"t_c = {args.t_c} ms, t_half = {args.t_half} ms: {payload['description']}")
        else:
            from ..model.feasibility import MINIMUM_RATIO

            print(f"reachable iff t_half / t_c >= {MINIMUM_RATIO:.6f} (three equal rates)")
        if args.plot:
            print(f"wrote {args.plot}")
    return EXIT_OK


def _command_literature(args) -> int:
    from ..inputs.literature import get_literature_row, load_literature

    table = load_literature(args.path)
    if args.id:
        row = get_literature_row(args.id, table)
        record = {key: (None if _is_missing(value) else _plain(value)) for key, value in row.items()}
        if args.json:
            _print_json(record)
        else:
            width = max(len(key) for key in record)
            for key, value in record.items():
                print(f"{key:>{width}s}  {'' if value is None else value}")
        return EXIT_OK
    if args.json:
        records = [{key: (None if _is_missing(value) else _plain(value)) for key, value in row.items()}
                   for row in table.to_dict(orient="records")]
        _print_json(records)
        return EXIT_OK
    columns = ["id", "t_c_ms", "t_half_ms", "ratio", "temp_min_c", "temp_max_c", "feasible"]
    print(table[columns].to_string(index=False, float_format=lambda x: f"{x:.4g}"))
    n_bad = int((~table["feasible"].astype(bool)).sum())
    print(f"\n{len(table)} rows; {n_bad} cannot be reached by the linear cascade "
          "(t_half/t_c below its minimum)")
    return EXIT_OK


def _is_missing(value) -> bool:
    return isinstance(value, float) and math.isnan(value)


def _plain(value):
    if hasattr(value, "item"):
        return value.item()
    return value


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``twitchfit`` command."""
    from .. import __version__

    parser = _Parser(prog="twitchfit", description="Parameters of the biomimetic twitch model "
                     "(Neidhard-Doll et al. 2004) from twitch data. Time in ms, rates in 1/ms.")
    parser.add_argument("--version", action="version", version=f"twitchfit {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    simulate = commands.add_parser("simulate", help="simulate a twitch; write a CSV and the paper's figures")
    _add_model_options(simulate)
    simulate.add_argument("--t-max", type=_finite_positive, default=400.0, help="end time, ms (400)")
    simulate.add_argument("--dt", type=_finite_positive, default=0.1, help="time step of the CSV, ms (0.1)")
    simulate.add_argument("--out", metavar="CSV", default="twitch.csv", help="CSV to write (twitch.csv)")
    simulate.add_argument("--plot", metavar="FILE", help="write Fig. 4 and Fig. 5 of the paper to FILE")
    simulate.add_argument("--json", action="store_true", help="print plain JSON")
    simulate.set_defaults(handler=_command_simulate)

    features = commands.add_parser("features", help="t_c, t_half, f_peak and impulse of a twitch")
    _add_model_options(features)
    features.add_argument("--json", action="store_true", help="print plain JSON")
    features.set_defaults(handler=_command_features)

    mechanics = commands.add_parser("mechanics", help="the energetic-viscoelastic reading: tau3, tau2*, "
                                    "c1, c12, c2 and the internal forces F_A, F_C")
    _add_model_options(mechanics)
    mechanics.add_argument("--stiffness", type=_finite_positive, required=True,
                           help="series elastic stiffness k, force per length")
    mechanics.add_argument("--dforce-dcalcium", type=_finite_positive, required=True,
                           help="dF/dC, force per calcium unit")
    mechanics.add_argument("--t-max", type=_finite_positive, default=400.0, help="end of the plot, ms")
    mechanics.add_argument("--plot", metavar="FILE", help="draw F, F_A and F_C with the crossing")
    mechanics.add_argument("--json", action="store_true", help="print plain JSON")
    mechanics.set_defaults(handler=_command_mechanics)

    feasible = commands.add_parser("feasibility", help="can the model reach a (t_c, t_half) pair?")
    feasible.add_argument("--t-c", type=_finite_positive, help="contraction time, ms")
    feasible.add_argument("--t-half", type=_finite_positive, help="half-relaxation time, ms")
    feasible.add_argument("--t-c-sd", type=_finite_positive, help="spread of t_c, ms")
    feasible.add_argument("--t-half-sd", type=_finite_positive, help="spread of t_half, ms")
    feasible.add_argument("--plot", metavar="FILE", help="draw the reachable region with Table 1 on it")
    feasible.add_argument("--json", action="store_true", help="print plain JSON")
    feasible.set_defaults(handler=_command_feasibility)

    literature = commands.add_parser("literature", help="the paper's Table 1 with reachability")
    literature.add_argument("--id", help="show one row")
    literature.add_argument("--path", help="a literature CSV of your own (same columns)")
    literature.add_argument("--json", action="store_true", help="print plain JSON")
    literature.set_defaults(handler=_command_literature)

    _add_later_commands(commands)
    return parser


def _add_later_commands(commands) -> None:
    """Sub-commands of the fitting pipeline, reports and database (registered by their modules)."""
    try:
        from .fit import add_commands
    except ImportError:  # pragma: no cover - during development of the later stages
        return
    add_commands(commands)


def main(argv=None) -> int:
    """Run the command line; return the exit status."""
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        if not getattr(args, "handler", None):
            parser.print_help()
            return EXIT_USAGE
        return args.handler(args)
    except UsageError as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_USAGE
    except TwitchfitError as error:
        print(f"twitchfit: error: {error.one_line()}", file=sys.stderr)
        return EXIT_USAGE
    except BrokenPipeError:
        # The reader went away (``twitchfit literature | head``): stop quietly.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return EXIT_OK
    except OSError as error:
        name = getattr(error, "filename", None)
        print(f"twitchfit: error: {name or ''}: {error.strerror or error}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("twitchfit: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
