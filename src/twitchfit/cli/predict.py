"""The ``predict`` sub-command: a temperature fit's rates and twitch times at any temperature,
or a pooled fit's for one recording (``--condition recording=ID``) or a new one.

The work is :func:`twitchfit.results.prediction.predict_at` and
:func:`twitchfit.results.pooled_prediction.predict_pooled`; this module parses, checks the
output path first, and prints.
"""
from __future__ import annotations

from pathlib import Path

from ..errors import DataError
from .arguments import EXIT_OK, UsageError, check_plot_option, print_json


def _result_dir(text: str) -> Path:
    """The result folder named on the command line (one line naming RESULT_DIR if it is not)."""
    from ..files import resolve_path
    from ..results.summary.file import SUMMARY_FILE

    resolve_path(text, "RESULT_DIR")  # a NUL, '~nosuchuser' or a symlink loop: one line
    path = Path(text)
    if not (path / SUMMARY_FILE).is_file():
        what = ("no summary.json: not a result folder" if path.is_dir() else
                "is a file, not a result folder" if path.exists() else "no such result folder")
        raise DataError(what, file=str(path), field="RESULT_DIR", value=str(path))
    return path


def _temperature(text: str) -> float:
    from ..checks import parse_number
    from ..model.temperature import TEMPERATURE_RANGE_C

    try:
        value = parse_number(text)
    except (TypeError, ValueError):
        value = None
    low, high = TEMPERATURE_RANGE_C
    if value is None or not low <= value <= high:
        raise UsageError(f"twitchfit predict: --temperature: must be a number of degrees C from "
                         f"{low:g} to {high:g}, got {text!r}")
    return value


def _command_predict(args) -> int:
    from ..results.prediction import predict_at, read_temperature_draws

    if args.temperature is None or args.condition is not None:
        return _command_predict_pooled(args)
    temperature = _temperature(args.temperature)
    folder = _result_dir(args.result_dir)
    check_plot_option(args)
    if args.plot:
        from ..results.contents import files_read

        if Path(args.plot).resolve() in {path.resolve() for path in files_read([folder])}:
            raise DataError("is a file of the result folder this command reads; choose another "
                            "name", file=str(args.plot), field="--plot", value=str(args.plot))
    prediction = predict_at(folder, temperature)
    payload = prediction.summary()
    if args.plot:
        from ..plots import save_figure
        from ..results.prediction_figure import temperature_figure

        draws = read_temperature_draws(folder)
        save_figure(temperature_figure(draws, temperature), args.plot)
        payload["plot"] = str(args.plot)
    if args.json:
        print_json(payload)
        return EXIT_OK
    print(f"{prediction.name} at {temperature:g} °C (reference {prediction.reference_c:g} °C, "
          f"{prediction.n_draws} posterior draws):")
    _print_table(prediction)
    if args.plot:
        print(f"wrote {args.plot}")
    return EXIT_OK


def _command_predict_pooled(args) -> int:
    """``predict`` of a pooled fit: one recording's twitch, or a new recording's."""
    from ..results.pooled_prediction import parse_condition, predict_pooled

    if args.temperature is not None:
        raise UsageError("twitchfit predict: --condition: a pooled fit has one temperature; give "
                         "--temperature or --condition, not both")
    if args.plot:
        raise UsageError("twitchfit predict: --plot: draws a temperature fit only")
    recording = None
    if args.condition is not None:
        try:
            recording = parse_condition(args.condition)[1]
        except ValueError as error:
            raise UsageError(f"twitchfit predict: --condition: {error}") from None
    prediction = predict_pooled(_result_dir(args.result_dir), recording)
    if args.json:
        print_json(prediction.summary())
        return EXIT_OK
    what = (f"recording {recording}" if recording is not None
            else f"a new recording drawn from the population (seed {prediction.seed})"
            if prediction.seed is not None else "every recording (complete pooling)")
    print(f"{prediction.name}, {what} ({prediction.mode} pooling, {prediction.n_draws} "
          "posterior draws):")
    _print_table(prediction)
    return EXIT_OK


def _print_table(prediction) -> None:
    """The twitch times and rates of a prediction, one row each."""
    print(f"  {'':<10} {'mean':>10} {'sd':>10} {'median':>10} {'q05':>10} {'q95':>10}")
    rows = [(f"{name} (ms)", getattr(prediction, name)) for name in ("t_c", "t_half")]
    rows += [(f"{rate} (1/ms)", stats) for rate, stats in prediction.rates.items()]
    for label, stats in rows:
        print(f"  {label:<10} " + " ".join(f"{stats[key]:>10.4g}" if stats[key] is not None
                                           else f"{'-':>10}"
                                           for key in ("mean", "sd", "median", "q05", "q95")))


def _add_predict(commands) -> None:
    predict = commands.add_parser("predict", help="a temperature fit's twitch at any "
                                  "temperature, or a pooled fit's for one recording")
    predict.add_argument("result_dir", metavar="RESULT_DIR",
                         help="the result folder of a fit of a spec with [temperature] or "
                              "[pooling]")
    predict.add_argument("--temperature", metavar="T",
                         help="degrees C (a temperature fit; required there)")
    predict.add_argument("--condition", metavar="KEY=VALUE",
                         help="a pooled fit: recording=ID for that recording's twitch; without "
                              "it, a new recording drawn from the population")
    predict.add_argument("--plot", metavar="FILE",
                         help="draw t_c and t_half against temperature with the fitted targets")
    predict.add_argument("--json", action="store_true", help="print plain JSON")
    predict.set_defaults(handler=_command_predict)


#: The sub-commands of this module.
PARSERS = {"predict": _add_predict}
