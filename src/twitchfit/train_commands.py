"""``twitchfit simulate`` with ``--model``, ``--stimuli`` or ``--frequencies``: any registered
model, a pulse train, and the force-frequency curve.

:mod:`twitchfit.cli.model` (the cascade's commands) adds these options to ``simulate`` and
hands over here when one is given (a module of its own, outside
:mod:`twitchfit.cli`, whose command modules import only :mod:`twitchfit.cli.arguments`);
the work is :meth:`~twitchfit.model.base.TwitchModel.train_matrix` and
:func:`twitchfit.model.trains.force_frequency`. Parameters: the model's example values (the paper's
for ``biomimetic``, from its ``--k1 ...`` options), each overridden by ``--set NAME=VALUE``.
"""
from __future__ import annotations

import math

from .cli.arguments import (
    EXIT_OK,
    UsageError,
    check_plot_option,
    output_file,
    print_json,
    write_simulation,
)
from .errors import DataError, ParameterError


def add_train_options(parser) -> None:
    """The options of ``simulate`` that this module serves."""
    group = parser.add_argument_group("models and pulse trains")
    group.add_argument("--model", default="biomimetic",
                       help="a registered model (default biomimetic: the rate options above)")
    group.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                       help="a parameter of --model (repeatable); others take its example values")
    group.add_argument("--stimuli", metavar="T0,T1,...",
                       help="stimulus times in ms (a pulse train; default one stimulus at 0)")
    group.add_argument("--frequencies", metavar="F1,F2,...",
                       help="the force-frequency curve: peak force of a --train-ms train at each "
                            "frequency (Hz)")
    group.add_argument("--train-ms", type=float, default=500.0,
                       help="length of each train of --frequencies, ms (500)")


def wants_train(args) -> bool:
    """Whether ``simulate`` was asked for a model, a train or a curve."""
    return args.model != "biomimetic" or bool(args.stimuli or args.frequencies or args.set)


def _number_list(text: str, option: str) -> list[float]:
    try:
        values = [float(item) for item in text.split(",") if item.strip()]
    except ValueError:
        raise UsageError(f"twitchfit simulate: {option} must be comma-separated numbers, got "
                         f"{text!r}") from None
    if not values or not all(math.isfinite(v) for v in values):
        raise UsageError(f"twitchfit simulate: {option} must be finite numbers, got {text!r}")
    return values


def model_values(args, model) -> dict:
    """The parameter set: the example (or the cascade's options), ``--set`` overrides, completed.

    Raises
    ------
    UsageError
        For a ``--set`` that is not ``NAME=VALUE`` with a parameter of the model and a number.
    """
    from .model.parameters import PARAMETER_NAMES

    if model.name == "biomimetic":
        values = {name: getattr(args, name) for name in PARAMETER_NAMES}
    else:
        values = {**model.defaults(), **getattr(model, "example", {})}
    for item in args.set:
        name, _, text = item.partition("=")
        if model.info(name) is None:
            raise UsageError(f"twitchfit simulate: --set {item!r}: {model.name} has no parameter "
                             f"{name!r} (it has {', '.join(model.parameter_names)})")
        try:
            value = float(text)
        except ValueError:
            raise UsageError(f"twitchfit simulate: --set {item!r}: the value must be a number"
                             ) from None
        if not math.isfinite(value) or (model.info(name).positive and value <= 0.0):
            raise UsageError(f"twitchfit simulate: --set {item!r}: must be a finite "
                             f"{'positive ' if model.info(name).positive else ''}number")
        values[name] = value
    missing = [name for name in model.parameter_names if name not in values
               and not (model.name == "biomimetic" and name == "amplitude")]
    if missing:
        raise UsageError(f"twitchfit simulate: {model.name} needs --set for "
                         f"{', '.join(missing)}")
    return model.complete(values)


def command_train(args) -> int:
    """``simulate`` for ``--model``, ``--stimuli`` or ``--frequencies``."""
    import numpy as np
    import pandas as pd

    from .model.registry import get_model, model_names
    from .model.trains import check_stimuli, force_frequency

    if args.model not in model_names():
        raise UsageError(f"twitchfit simulate: --model must be one of {', '.join(model_names())},"
                         f" got {args.model!r}")
    if args.out:
        output_file(args.out, "--out")
    check_plot_option(args)
    model = get_model(args.model)
    values = model_values(args, model)
    try:
        stimuli = check_stimuli(_number_list(args.stimuli, "--stimuli") if args.stimuli
                                else [0.0], "--stimuli")
    except ParameterError as error:
        raise DataError(error.message, field="--stimuli", value=error.value) from None
    end = max(args.t_max, float(stimuli[-1]) + args.dt)
    if end / args.dt + 1.0 > 10_000_000:
        raise DataError(f"--t-max {end:g} ms at --dt {args.dt:g} ms gives more than 10000000 "
                        "samples", field="--dt, --t-max", value=end / args.dt)
    time = np.arange(0.0, end + 0.5 * args.dt, args.dt)
    gain = float(np.ravel(model.gain(values))[0])
    force = gain * model.train_matrix(time, values, np.zeros(1), stimuli)[0]
    frame = pd.DataFrame({"t": time, "F": force})
    payload = {"model": model.name, "parameters": {k: float(np.ravel(v)[0])
                                                   for k, v in values.items()},
               "stimuli_ms": [float(t) for t in stimuli], "peak_force": float(np.max(force)),
               "peak_time_ms": float(time[int(np.argmax(force))])}
    curve = None
    if args.frequencies:
        frequencies = _number_list(args.frequencies, "--frequencies")
        if any(f <= 0.0 or f > 1000.0 for f in frequencies):
            raise DataError("--frequencies must lie in (0, 1000] Hz", field="--frequencies",
                            value=frequencies)
        if not (math.isfinite(args.train_ms) and 0.0 < args.train_ms <= 10000.0):
            raise DataError("--train-ms must lie in (0, 10000] ms", field="--train-ms",
                            value=args.train_ms)
        curve = force_frequency(model, values, frequencies, args.train_ms,
                                step_ms=min(args.dt, 0.5))
        payload["force_frequency"] = curve.summary()
    figure = None
    if args.plot:
        from .train_plots import train_figure

        figure = train_figure(model, values, time, force, stimuli, curve)
    write_simulation(args, frame, figure, payload)
    if args.json:
        print_json(payload)
        return EXIT_OK
    count = f"{len(stimuli)} stimuli" if len(stimuli) > 1 else "1 stimulus"
    print(f"{model.name}: {count}; peak force {payload['peak_force']:.6g} "
          f"(model units) at {payload['peak_time_ms']:.4g} ms")
    if curve is not None:
        print(f"force-frequency ({args.train_ms:g} ms trains): frequency Hz, peak force, "
              "peak / twitch peak")
        for frequency, peak in zip(curve.frequencies_hz, curve.peak_force):
            print(f"  {frequency:8g} {peak:14.6g} {peak / curve.twitch_peak:10.4f}")
    if args.out:
        print(f"wrote {args.out} ({len(frame)} rows: t, F)")
    if args.plot:
        print(f"wrote {args.plot}")
    return EXIT_OK
