"""The ``twitchfit timing`` sub-command: model-free twitch kinetics of a recording.

Registered by :data:`twitchfit.cli.main.COMMANDS`. The numbers are
:func:`twitchfit.inputs.traces.timing.trace_timing` (workloopR's ``isometric_timing``
definitions) and, with ``--result``, :func:`twitchfit.results.timing.model_timing` (the fitted
model's set-point times with posterior intervals); this module reads the options and prints.
"""
from __future__ import annotations

from ..errors import DataError
from .arguments import EXIT_OK, print_json

#: Reading options of a CSV file and their defaults (the shipped CSV's column names).
CSV_DEFAULTS = {"time_column": "time_ms", "signal_column": "force",
                "stimulus_column": "stimulus", "time_unit": "ms"}


def _set_points(text: str, option: str) -> tuple:
    """``"10,90"`` to ``(10.0, 90.0)``; an empty string is no set point."""
    from ..inputs.traces.timing import check_set_points

    cells = [cell.strip() for cell in text.split(",")] if text.strip() else []
    values = []
    for cell in cells:
        try:
            values.append(float(cell))
        except ValueError:
            raise DataError(f"must be comma-separated numbers (percent), e.g. 10,90, got {text!r}",
                            field=option, value=text) from None
    return check_set_points(values, option.lstrip("-"), field=option)


def _read(args):
    """The trace of FILE with the reader options given (CSV defaults where none)."""
    from pathlib import Path

    from ..inputs.traces import TRACE_FORMATS, read_trace

    file_format = args.format or Path(args.file).suffix.lower().lstrip(".")
    if file_format not in TRACE_FORMATS:
        raise DataError(f"unknown trace format; expected one of {', '.join(TRACE_FORMATS)} (give "
                        "--format)", file=args.file, field="--format", value=file_format)
    if file_format == "ddf":
        for option in ("time_column", "time_unit"):
            if getattr(args, option) is not None:
                raise DataError("is only for CSV files (a .ddf file's clock is its Sample "
                                "Frequency header)", file=args.file,
                                field=f"--{option.replace('_', '-')}", value=getattr(args, option))
        options = {"channel": args.signal_column,
                   "stimulus_column": args.stimulus_column or "Stim"}
    else:
        options = {name: getattr(args, name) or default for name, default in CSV_DEFAULTS.items()}
    try:
        return read_trace(args.file, file_format, **options)
    except DataError as error:
        # The readers name their arguments; the user typed options.
        option = _OPTIONS.get(error.field)
        if option is None:
            raise
        raise DataError(error.message, file=error.file, field=option, value=error.value) from None


#: The readers' argument names and the options that set them.
_OPTIONS = {"time_column": "--time-column", "signal_column": "--signal-column",
            "stimulus_column": "--stimulus-column", "channel": "--signal-column",
            "time_unit": "--time-unit"}


def _payload(args) -> dict:
    from ..inputs.traces.timing import trace_timing, workloopr_clock

    rising = _set_points(args.rising, "--rising")
    relaxing = _set_points(args.relaxing, "--relaxing")
    trace = _read(args)
    timing = trace_timing(trace, rising, relaxing)
    payload = {
        "file": trace.source, "sha256": trace.sha256, "format": trace.metadata.get("format"),
        "channel": trace.channel, "force_unit": trace.unit,
        "definitions": "workloopR isometric_timing (R/analysis_functions.R, workloopR 1.1.3): "
                       "stimulus = first sample at the marker's maximum; peak = first sample at "
                       "the maximum force; set point X = X/100 (peak - force at stimulus) + force "
                       "at stimulus; rising: first sample above it, relaxing: last sample above "
                       "it; no interpolation",
        "workloopR": timing.workloopr_fields(workloopr_clock(trace)),
        "workloopR_time_unit": "s",
        "workloopR_clock": ("read_ddf: data row r (from 1) at r / sample frequency"
                            if trace.metadata.get("format") == "ddf"
                            else "the file's time column, in s (as_muscle_stim with Time)"),
        "timing": timing.summary(),
        "model": None,
    }
    if args.result is not None:
        if timing.pulse_train:
            raise DataError(f"{timing.n_stimuli} stimuli: model set points are computed for single "
                            "twitches only (a trace fit models one twitch)", file=args.file,
                            field="--result", value=args.result)
        from ..results.timing import model_timing

        model = model_timing(args.result, trace.sha256, trace.source, rising, relaxing,
                             channel=trace.channel)
        if abs(model.stimulus_ms - timing.time_stim_ms) > 1e-9:
            timing_note = (f"the fit's stimulus is at {model.stimulus_ms:g} ms, the marker's at "
                           f"{timing.time_stim_ms:g} ms: model times count from the fit's")
            payload["timing"]["notes"].append(timing_note)
        payload["model"] = model.summary()
    return payload


def _print(payload) -> None:
    timing = payload["timing"]
    fields = payload["workloopR"]
    after = {"time_stim": 0.0, "time_peak": timing["time_to_peak_ms"]}
    since_peak = {}
    for point in timing["set_points"]:
        after[f"time_{point['name']}"] = point["after_stimulus_ms"]
        if "after_peak_ms" in point:
            since_peak[f"time_{point['name']}"] = point["after_peak_ms"]
    interval = timing["sample_interval_ms"]
    stimuli = timing["n_stimuli"]
    print(f"model-free twitch timing of {payload['file']} (workloopR isometric_timing "
          "definitions)")
    print(f"  {stimuli} {'stimulus' if stimuli == 1 else 'stimuli'}"
          f"{' (pulse train: rising set points only)' if timing['pulse_train'] else ''}; "
          f"sampling interval {interval:g} ms: every time is a sample time")
    print(f"  {'field':22s} {'value':>14s} {'unit':11s} {'after stimulus, ms':>19s} "
          f"{'after peak, ms':>15s}")
    for name, value in fields.items():
        unit = payload["workloopR_time_unit"] if name.startswith("time_") else payload["force_unit"]
        extra = f"{after[name]:19.6g}" if name in after else f"{'':19s}"
        peak = f"{since_peak[name]:15.6g}" if name in since_peak else ""
        print(f"  {name:22s} {value:14.6g} {unit:11s} {extra} {peak}".rstrip())
    print(f"  (values as workloopR reports them: times in s, {payload['workloopR_clock']})")
    for note in timing["notes"]:
        print(f"  note: {note}")
    model = payload["model"]
    if model is None:
        print("model-free numbers only; give --result RESULT_DIR (a fit of this file) for the "
              "fitted model's set-point times with 90 % intervals")
        return
    print(f"fitted model ({model['fit']}, {model['n_draws']} posterior draws): times after the "
          "stimulus, ms, continuous (not sample times)")
    print(f"  {'set point':14s} {'median':>10s} {'90 % interval':>24s} {'model-free':>11s}")
    for point in model["points"]:
        name = "time to peak" if point["name"] == "peak" else point["name"]
        sampled = after.get("time_peak" if point["name"] == "peak" else f"time_{point['name']}")
        column = "" if sampled is None else f" {sampled:11.6g}"
        print(f"  {name:14s} {point['median_ms']:10.4f}   [{point['q05_ms']:9.4f}, "
              f"{point['q95_ms']:9.4f}]{column}")


def _command_timing(args) -> int:
    payload = _payload(args)
    if args.json:
        print_json(payload)
    else:
        _print(payload)
    return EXIT_OK


def _add_timing(commands) -> None:
    parser = commands.add_parser(
        "timing", help="model-free twitch kinetics of a recording (workloopR's isometric_timing)",
        description="Time to peak and rise and relaxation set points of a recorded twitch, with "
                    "the definitions of workloopR's isometric_timing (first sample above each "
                    "rising set point, last sample above each relaxing one, force at the stimulus "
                    "as the reference). A pulse train gets rising set points only. With --result, "
                    "also the fitted model's set-point times with 90 % posterior intervals.")
    parser.add_argument("file", metavar="FILE", help="the recording (.csv or .ddf)")
    parser.add_argument("--format", choices=("csv", "ddf"), default=None,
                        help="file format (default: from the suffix)")
    parser.add_argument("--time-column", default=None,
                        help="CSV: time column (default time_ms)")
    parser.add_argument("--signal-column", default=None,
                        help="CSV: force column (default force); .ddf: the channel, e.g. AI1 "
                             "(default: the one analog input in a force unit)")
    parser.add_argument("--stimulus-column", default=None,
                        help="stimulus-marker column (default stimulus for CSV, Stim for .ddf)")
    parser.add_argument("--time-unit", choices=("ms", "s"), default=None,
                        help="CSV: unit of the time column (default ms)")
    parser.add_argument("--rising", default="10,90", metavar="X,Y,...",
                        help="rising set points, percent, increasing (default 10,90)")
    parser.add_argument("--relaxing", default="90,50", metavar="X,Y,...",
                        help="relaxing set points, percent, decreasing (default 90,50; '' for "
                             "none)")
    parser.add_argument("--result", default=None, metavar="RESULT_DIR",
                        help="a fit of FILE: adds the model's set-point times (posterior median "
                             "and 90 %% interval)")
    parser.add_argument("--json", action="store_true", help="print plain JSON")
    parser.set_defaults(handler=_command_timing)


PARSERS = {"timing": _add_timing}
