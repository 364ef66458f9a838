"""The ``twitchfit`` command line: the table of sub-commands, the parser, and errors to exit
statuses.

Every sub-command prints human-readable text by default and plain JSON with ``--json``. Bad input
(a non-positive or non-numeric rate, a missing file, an invalid spec) ends with one line on stderr
naming the argument or file, field and value, and exit status 2; never a traceback.

To add a sub-command, write ``_add_<name>(commands)`` (its parser, with
``set_defaults(handler=...)``) in one of the modules below, put it in that module's ``PARSERS`` and
add the name to :data:`COMMANDS`. Shared argument types and exit statuses are in
:mod:`twitchfit.cli.arguments`.
"""
from __future__ import annotations

import os
import sys
from importlib import import_module

from ..errors import TwitchfitError
from .arguments import EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE, Parser, UsageError

#: Every sub-command, in the order of ``twitchfit --help``, and the module (in :mod:`twitchfit.cli`)
#: whose ``PARSERS`` defines it.
COMMANDS = (
    ("init", "init"),
    ("simulate", "model"),
    ("features", "model"),
    ("mechanics", "model"),
    ("feasibility", "model"),
    ("literature", "model"),
    ("fit", "fit"),
    ("predict", "predict"),
    ("report", "results"),
    ("compare", "results"),
    ("export", "results"),
    ("db", "results"),
    ("validate", "validate"),
    ("timing", "timing"),
)


def build_parser() -> Parser:
    """The parser of the ``twitchfit`` command, with every sub-command of :data:`COMMANDS`."""
    from ..version import __version__

    parser = Parser(prog="twitchfit", description="Parameters of the biomimetic twitch model "
                    "(Neidhard-Doll et al. 2004) from twitch data. Time in ms, rates in 1/ms.")
    parser.add_argument("--version", action="version", version=f"twitchfit {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    for name, module in COMMANDS:
        import_module(f".{module}", __package__).PARSERS[name](commands)
    return parser


def usage_message(error: UsageError) -> str:
    """The message of a command-line error without the program name that leads it
    (``twitchfit fit: ...`` becomes ``fit: ...``), for the one prefix ``twitchfit: error:``."""
    message = str(error)
    for lead in ("twitchfit: ", "twitchfit "):
        if message.startswith(lead):
            return message[len(lead):]
    return message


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
        print(f"twitchfit: error: {usage_message(error)}", file=sys.stderr)
        return EXIT_USAGE
    except TwitchfitError as error:
        for line in error.lines():
            print(f"twitchfit: error: {line}", file=sys.stderr)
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
        return EXIT_INTERRUPTED


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
