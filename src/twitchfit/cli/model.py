"""Sub-commands on the model itself: ``simulate``, ``features``, ``mechanics``, ``feasibility`` and
``literature``.

Registered by :data:`twitchfit.cli.main.COMMANDS`; the work is in :mod:`twitchfit.model` and
:mod:`twitchfit.inputs.literature`.
"""
from __future__ import annotations

import math
import sys

from ..errors import DataError
from ..model.parameters import (
    PAPER_FEATURES,
    PAPER_PARAMETERS,
    PARAMETER_NAMES,
    PARAMETER_UNITS,
)
from .arguments import (
    EXIT_OK,
    UsageError,
    check_plot_option,
    finite_positive,
    output_file,
    positive_between,
    print_json,
    write_simulation,
)

#: The range of each rate on the command line, 1/ms (time constants from 1 us to 10 s): beyond it
#: the features divide by zero (k1 = 1e308, k3 = 1e-308) or the ode45-like reference takes minutes.
RATE_RANGE = (1e-4, 1e3)
#: The range of p0 (dimensionless): the force stays a finite float.
P0_RANGE = (1e-100, 1e100)
#: The most samples ``simulate`` computes (``--t-max / --dt + 1``; 10 million rows, about 0.5 GB of
#: CSV).
MAX_SAMPLES = 10_000_000


def _add_model_options(parser) -> None:
    group = parser.add_argument_group(
        f"model parameters (rates in 1/ms, {RATE_RANGE[0]:g} to {RATE_RANGE[1]:g}; p0 "
        f"{P0_RANGE[0]:g} to {P0_RANGE[1]:g}; defaults: the paper's values)")
    for name in PARAMETER_NAMES:
        default = getattr(PAPER_PARAMETERS, name)
        low, high = P0_RANGE if name == "p0" else RATE_RANGE
        group.add_argument(f"--{name.replace('_', '-')}", dest=name,
                           type=positive_between(low, high, PARAMETER_UNITS[name]),
                           default=default, metavar="VALUE", help=f"{name} (default {default})")


def _model_parameters(args) -> dict[str, float]:
    return {name: getattr(args, name) for name in PARAMETER_NAMES}


def _features_payload(parameters) -> dict:
    """Exact features, the ode45-like grid reading, and the paper's numbers at its parameters."""
    from ..model.features import twitch_features
    from ..model.reference import features_from_grid

    exact = twitch_features(**parameters)
    grid_t_c, grid_t_half, grid_f_peak = features_from_grid(**parameters)
    payload = {
        "parameters": parameters,
        "exact": exact.summary(),
        "ode45_like_grid": {"t_c": grid_t_c, "t_half": grid_t_half, "f_peak": grid_f_peak,
                            "method": "scipy solve_ivp RK45, rtol 1e-3, atol 1e-6, read off a "
                                      "0.1 ms grid"},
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


def _command_simulate(args) -> int:
    from ..train_commands import command_train, wants_train

    if wants_train(args):
        return command_train(args)
    import numpy as np

    from ..model.closed_form import simulate
    from ..model.features import twitch_features

    if args.out:
        output_file(args.out, "--out")
    check_plot_option(args)
    samples = args.t_max / args.dt + 1.0  # may be inf
    if not samples <= MAX_SAMPLES:
        count = (f"{math.floor(samples)}" if samples < 1e15 else f"{samples:.3g}"
                 if math.isfinite(samples) else "more than 1e308")
        raise DataError(f"--t-max {args.t_max:g} ms at --dt {args.dt:g} ms gives {count} "
                        f"samples; at most {MAX_SAMPLES} (a larger --dt or a smaller --t-max)",
                        field="--dt, --t-max", value=samples)
    parameters = _model_parameters(args)
    time = np.arange(0.0, args.t_max + 0.5 * args.dt, args.dt)
    frame = simulate(time, **parameters)
    payload = _features_payload(parameters)
    figure = None
    if args.plot:
        from ..plots import twitch_figure

        figure = twitch_figure(frame, twitch_features(**parameters), payload.get("paper"))
    # Everything is computed before the first file is written; each file is written atomically.
    write_simulation(args, frame, figure, payload)
    if args.json:
        print_json(payload)
    else:
        _print_features(payload)
        if args.out:
            print(f"wrote {args.out} ({len(frame)} rows: t, P, C, F)")
        if args.plot:
            print(f"wrote {args.plot} (normalised P, C, F as in Fig. 4; the twitch with t_c and "
                  "t_1/2 as in Fig. 5)")
    return EXIT_OK


def _interpret_kernels_for_one_call() -> None:
    """Let numba run the feature kernels as the Python they are written in, for ``twitchfit
    features`` run as its own process.

    One parameter set costs microseconds of interpreted Python, against about 0.3 s (0.5 s under
    load) for numba to load the compiled kernel from its cache: with ``NUMBA_DISABLE_JIT`` set
    before numba is imported, its decorators return the functions unchanged, the same code on the
    same floating-point operations (the printed and ``--json`` numbers are the compiled kernel's,
    digit for digit: ``tests/test_features_startup.py``). Only where this process is the command
    itself (``sys.argv`` names it) and numba is not imported yet: inside another program, or a
    test calling :func:`twitchfit.cli.main.main`, the compiled kernels stay compiled for
    everything that follows. A ``NUMBA_DISABLE_JIT`` already set is left as it is.
    """
    import os

    if sys.argv[1:2] == ["features"] and "numba" not in sys.modules:
        os.environ.setdefault("NUMBA_DISABLE_JIT", "1")


def _command_features(args) -> int:
    _interpret_kernels_for_one_call()
    payload = _features_payload(_model_parameters(args))
    if args.json:
        print_json(payload)
    else:
        _print_features(payload)
    return EXIT_OK


def _command_mechanics(args) -> int:
    import numpy as np

    from ..model.mechanics import internal_forces, lead_lag, viscoelastic_constants

    check_plot_option(args)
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
        print_json(payload)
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
    print(f"F_A = (dF/dC) C peaks at {claim.active_peak_time:.4g} ms, "
          f"F at {claim.force_peak_time:.4g} ms; they cross {crossing}")
    print(f"  F_A > F throughout the rise: {claim.leads_during_rise}; "
          f"F_A < F after the crossing: {claim.lags_during_relaxation}")
    if args.plot:
        print(f"wrote {args.plot}")
    return EXIT_OK


def _feasibility_model(args):
    """The model of ``--model`` (None: the paper's cascade); one line and exit 2 if unknown."""
    if args.model in (None, "biomimetic"):
        return None
    from ..model.registry import get_model, model_names

    if args.model not in model_names():
        raise DataError(f"unknown model {args.model!r}; choose from {', '.join(model_names())}",
                        field="--model", value=args.model)
    return get_model(args.model)


def _model_literature(model):
    """Table 1 with ``feasible`` for ``model`` (the cascade's column where model is None)."""
    from ..inputs.literature import load_literature

    table = load_literature()
    if model is not None:
        table["feasible"] = [
            model.reachability(float(row["t_c_ms"]), float(row["t_half_ms"])).feasible
            for _, row in table.iterrows()]
    return table


def _command_feasibility(args) -> int:
    from ..model.feasibility import describe, feasibility, latency_needed, latency_needed_within

    if (args.t_c is None) != (args.t_half is None):
        raise UsageError("twitchfit feasibility: give both --t-c and --t-half, "
                         "or neither (map only)")
    check_plot_option(args)
    model = _feasibility_model(args)
    payload = {}
    if model is not None:
        low, high = model.reachable_boundary()
        payload = {"model": model.name, "minimum_ratio": low, "maximum_ratio": high}
    points = []
    if args.t_c is not None and model is not None:
        reach = model.reachability(args.t_c, args.t_half, args.t_c_sd, args.t_half_sd)
        payload.update(reach.summary, description=reach.description)
        point = {"t_c": args.t_c, "t_half": args.t_half, "label": "your twitch", "marker": "*",
                 "color": "black"}
        if not reach.feasible and payload.get("closest_t_c") is not None:
            point["landed"] = (payload["closest_t_c"], payload["closest_t_half"])
            point["label"] = "your twitch (hollow: the closest reachable twitch)"
        points.append(point)
    elif args.t_c is not None:
        result = feasibility(args.t_c, args.t_half, args.t_c_sd, args.t_half_sd)
        payload = result.summary()
        payload["description"] = describe(result)
        payload["latency_needed_ms"] = latency_needed(args.t_c, args.t_half)
        payload["latency_needed_2sd_ms"] = (
            None if args.t_c_sd is None or args.t_half_sd is None
            else latency_needed_within(args.t_c, args.t_half, args.t_c_sd, args.t_half_sd))
        point = {"t_c": args.t_c, "t_half": args.t_half, "label": "your twitch", "marker": "*",
                 "color": "black"}
        if not bool(result.feasible):
            # where a fit to it lands: the closest reachable twitch
            point["landed"] = (float(result.closest_t_c), float(result.closest_t_half))
            point["label"] = "your twitch (hollow: the closest reachable twitch)"
        points.append(point)
    if args.plot:
        from ..plots import feasibility_figure, save_figure

        save_figure(feasibility_figure(_model_literature(model), points, model=model), args.plot)
        payload["plot"] = str(args.plot)
    if args.json:
        print_json(payload)
    else:
        if "description" in payload:
            print(f"t_c = {args.t_c} ms, t_half = {args.t_half} ms: {payload['description']}")
            if payload.get("latency_needed_ms", 0.0) > 0.0:
                text = (f"an electromechanical latency of {payload['latency_needed_ms']:.3g} ms "
                        "(t_c - t_half / minimum ratio) would make it reachable")
                if payload["latency_needed_2sd_ms"] is not None:
                    text += (f"; {payload['latency_needed_2sd_ms']:.3g} ms within 2 reported "
                             "spreads")
                print(text)
        elif model is not None:
            low, high = model.reachable_boundary()
            print(f"the {model.short_title} reaches t_half / t_c in "
                  f"[{'0' if low is None else f'{low:.6f}'}, "
                  f"{'infinity' if high is None else f'{high:.6f}'}]"
                  + (f" ({model.boundary_description})" if model.boundary_description else ""))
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
        record = _record(row)
        if args.json:
            print_json(record)
        else:
            width = max(len(key) for key in record)
            for key, value in record.items():
                print(f"{key:>{width}s}  {'' if value is None else value}")
        return EXIT_OK
    if args.json:
        records = [_record(row) for row in table.to_dict(orient="records")]
        print_json(records)
        return EXIT_OK
    columns = ["id", "t_c_ms", "t_half_ms", "ratio", "temp_min_c", "temp_max_c", "feasible",
               "latency_needed_ms", "latency_needed_2sd_ms"]
    print(table[columns].to_string(index=False, float_format=lambda x: f"{x:.4g}"))
    n_bad = int((~table["feasible"].astype(bool)).sum())
    print(f"\n{len(table)} rows; {n_bad} cannot be reached by the linear cascade "
          "(t_half/t_c below its minimum)")
    print("latency_needed_ms: the electromechanical latency (ms) after which the cascade could "
          "reach the row, t_c - t_half / MINIMUM_RATIO; latency_needed_2sd_ms: the same within 2 "
          "reported spreads (NaN without spreads)")
    return EXIT_OK


def _record(row) -> dict:
    """One literature row as plain values, missing ones as None."""
    return {key: (None if _is_missing(value) else _plain(value)) for key, value in row.items()}


def _is_missing(value) -> bool:
    return isinstance(value, float) and math.isnan(value)


def _plain(value):
    if hasattr(value, "item"):
        return value.item()
    return value


def _add_simulate(commands) -> None:
    simulate = commands.add_parser("simulate",
                                   help="simulate a twitch; write a CSV and the paper's figures")
    _add_model_options(simulate)
    simulate.add_argument("--t-max", type=finite_positive, default=400.0, help="end time, ms (400)")
    simulate.add_argument("--dt", type=finite_positive, default=0.1,
                          help="time step of the CSV, ms (0.1)")
    simulate.add_argument("--out", metavar="CSV", default="twitch.csv",
                          help="CSV to write (twitch.csv)")
    simulate.add_argument("--plot", metavar="FILE",
                          help="write Fig. 4 and Fig. 5 of the paper to FILE")
    simulate.add_argument("--json", action="store_true", help="print plain JSON")
    from ..train_commands import add_train_options

    add_train_options(simulate)
    simulate.set_defaults(handler=_command_simulate)


def _add_features(commands) -> None:
    features = commands.add_parser("features", help="t_c, t_half, f_peak and impulse of a twitch")
    _add_model_options(features)
    features.add_argument("--json", action="store_true", help="print plain JSON")
    features.set_defaults(handler=_command_features)


def _add_mechanics(commands) -> None:
    mechanics = commands.add_parser("mechanics", help="the energetic-viscoelastic reading: tau3, "
                                    "tau2*, c1, c12, c2 and the internal forces F_A, F_C")
    _add_model_options(mechanics)
    mechanics.add_argument("--stiffness", type=finite_positive, required=True,
                           help="series elastic stiffness k, force per length")
    mechanics.add_argument("--dforce-dcalcium", type=finite_positive, required=True,
                           help="dF/dC, force per calcium unit")
    mechanics.add_argument("--t-max", type=finite_positive, default=400.0,
                           help="end of the plot, ms")
    mechanics.add_argument("--plot", metavar="FILE", help="draw F, F_A and F_C with the crossing")
    mechanics.add_argument("--json", action="store_true", help="print plain JSON")
    mechanics.set_defaults(handler=_command_mechanics)


def _add_feasibility(commands) -> None:
    feasible = commands.add_parser("feasibility", help="can the model reach a (t_c, t_half) pair?")
    feasible.add_argument("--t-c", type=finite_positive, help="contraction time, ms")
    feasible.add_argument("--t-half", type=finite_positive, help="half-relaxation time, ms")
    feasible.add_argument("--t-c-sd", type=finite_positive, help="spread of t_c, ms")
    feasible.add_argument("--t-half-sd", type=finite_positive, help="spread of t_half, ms")
    feasible.add_argument("--plot", metavar="FILE",
                          help="draw the reachable region with Table 1 on it")
    feasible.add_argument("--model", metavar="NAME",
                          help="a registered model (default biomimetic, the paper's cascade)")
    feasible.add_argument("--json", action="store_true", help="print plain JSON")
    feasible.set_defaults(handler=_command_feasibility)


def _add_literature(commands) -> None:
    literature = commands.add_parser("literature", help="the paper's Table 1 with reachability")
    literature.add_argument("--id", help="show one row")
    literature.add_argument("--path", help="a literature CSV of your own (same columns)")
    literature.add_argument("--json", action="store_true", help="print plain JSON")
    literature.set_defaults(handler=_command_literature)


#: The sub-commands of this module: name -> function adding its parser to the sub-parser collection.
PARSERS = {
    "simulate": _add_simulate,
    "features": _add_features,
    "mechanics": _add_mechanics,
    "feasibility": _add_feasibility,
    "literature": _add_literature,
}
