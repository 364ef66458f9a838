"""``twitchfit init``: write a commented starter spec that fits as it is.

Registered by :data:`twitchfit.cli.main.COMMANDS`. The spec is :mod:`twitchfit.inputs.starter`'s;
this module reads the options, refuses to overwrite an existing file without ``--force``, writes and
says what it guessed.
"""
from __future__ import annotations

import sys
from pathlib import Path

from ..errors import DataError
from .arguments import EXIT_OK


def _starter(args):
    from ..inputs import starter
    from ..model.registry import model_names

    if args.model not in model_names():
        raise DataError(f"unknown model {args.model!r}; choose from {', '.join(model_names())}",
                        field="--model", value=args.model)
    if args.sd is not None and args.times is None:
        raise DataError("--sd goes with --times", field="--sd", value=args.sd)
    if args.trace is not None:
        return starter.trace_starter(args.trace, args.out, model=args.model, name=args.name,
                                     time_column=args.time_column,
                                     signal_column=args.signal_column,
                                     stimulus_column=args.stimulus_column)
    if args.literature is not None:
        try:
            return starter.literature_starter(args.literature, model=args.model, name=args.name)
        except DataError as error:
            if error.field != "id":
                raise
            raise DataError(error.message, file=error.file, field="--literature",
                            value=error.value) from None
    return starter.times_starter(args.times[0], args.times[1],
                                 None if args.sd is None else tuple(args.sd), model=args.model,
                                 name=args.name)


def _command_init(args) -> int:
    out = Path(args.out)
    if out.exists() and not args.force:
        raise DataError("exists; give --force to overwrite it", file=str(out), field="--out",
                        value=str(out))
    if out.suffix.lower() != ".toml":
        raise DataError("a spec file must end in .toml", file=str(out), field="--out",
                        value=str(out))
    if args.trace is not None and not Path(args.trace).is_file():
        raise DataError("trace file not found", file=args.trace, field="--trace",
                        value=args.trace)
    result = _starter(args)
    if not out.parent.is_dir():
        raise DataError("its folder does not exist", file=str(out), field="--out",
                        value=str(out.parent))
    out.write_text(result.text, encoding="utf-8")
    for note in result.notes:
        print(f"  {note}", file=sys.stderr)
    print(f"wrote {out} (every choice is a comment in it); fit it with: twitchfit fit {out} "
          "--out results")
    return EXIT_OK


def _add_init(commands) -> None:
    # The model names are checked when the command runs: listing them here would import the
    # models (and numba) for every command line, --help included.
    parser = commands.add_parser(
        "init", help="write a commented starter spec from a recording or twitch times",
        description="Write a fit spec that fits as it is: from a recording (--trace, CSV or .ddf: "
                    "columns, units, window, priors from the data's own scale), a Table 1 row "
                    "(--literature) or two twitch times (--times). Every choice is a TOML comment "
                    "you can change. Full key list: docs/spec.md.")
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--trace", metavar="FILE", help="a force recording, .csv or .ddf")
    source.add_argument("--literature", metavar="ID",
                        help="a Table 1 row id (twitchfit literature lists them)")
    source.add_argument("--times", nargs=2, type=float, metavar=("T_C", "T_HALF"),
                        help="contraction time (stimulus to peak) and half-relaxation time "
                             "(peak to half), ms")
    parser.add_argument("--sd", nargs=2, type=float, metavar=("SD_TC", "SD_THALF"),
                        help="with --times: their spreads, ms (default 10 %% of each)")
    parser.add_argument("--model", default="biomimetic",
                        help="the model, a registered name (default biomimetic)")
    parser.add_argument("--name", default=None,
                        help="the spec's name, which names its output folder (default: from the "
                             "file or times)")
    parser.add_argument("--time-column", default=None, help="CSV: the time column (default: "
                        "guessed from the header)")
    parser.add_argument("--signal-column", default=None, help="CSV: the force column; .ddf: the "
                        "channel (default: guessed)")
    parser.add_argument("--stimulus-column", default=None,
                        help="the stimulus-marker column (default: guessed for CSV, Stim for .ddf)")
    parser.add_argument("--out", required=True, metavar="SPEC.toml", help="the spec to write")
    parser.add_argument("--force", action="store_true", help="overwrite an existing --out")
    parser.set_defaults(handler=_command_init)


PARSERS = {"init": _add_init}
