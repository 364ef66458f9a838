"""What the sub-commands share: the parser class, argument types, output-path checks, JSON printing.

Exit statuses are :data:`twitchfit.errors.EXIT_OK` and its siblings, re-exported here. Nothing in
this module imports another sub-command module, so every ``twitchfit.cli.*`` module can import it.
"""
from __future__ import annotations

import argparse
import json

from ..checks import parse_number
from ..errors import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE

__all__ = [
    "EXIT_FAILED", "EXIT_INTERRUPTED", "EXIT_OK", "EXIT_USAGE", "Parser", "UsageError",
    "check_plot_option", "finite_positive", "non_negative_int", "output_file", "output_folder",
    "positive_between", "positive_int", "print_json",
]


class UsageError(Exception):
    """A command-line argument is invalid (reported in one line, exit status 2)."""


class Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line and an exception, not usage text and sys.exit."""

    def error(self, message):
        raise UsageError(f"{self.prog}: {message}")


def finite_positive(text: str) -> float:
    """Argument type: a finite number above zero (a rate in 1/ms, a time in ms, ...)."""
    value = parse_number(text)
    if value is None:
        try:
            float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if value is None or not value > 0.0:
        raise argparse.ArgumentTypeError(f"must be a finite positive number, got {text!r}")
    return value


def positive_between(low: float, high: float, unit: str = ""):
    """Argument type: a finite number from ``low`` to ``high`` (inclusive), e.g. a rate in the
    range the model's numerics are checked for; ``unit`` is shown in the message."""
    def parse(text: str) -> float:
        value = finite_positive(text)
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(
                f"must be between {low:g} and {high:g}{unit and ' ' + unit}, got {text!r}")
        return value
    return parse


def _int_at_least(text: str, minimum: int) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number, got {text!r}") from None
    if value < minimum:
        raise argparse.ArgumentTypeError(f"must be at least {minimum}, got {text!r}")
    return value


def positive_int(text: str) -> int:
    """Argument type: a whole number of at least 1 (worker processes, replicates)."""
    return _int_at_least(text, 1)


def non_negative_int(text: str) -> int:
    """Argument type: a whole number of at least 0 (a seed)."""
    return _int_at_least(text, 0)


def output_file(path, option: str):
    """Check an output file option (e.g. ``--out``) before anything is computed; return the Path.

    Raises
    ------
    DataError
        Naming the option and the path (see :func:`twitchfit.results.folder.check_output_path`).
    """
    from ..files import check_output_path

    return check_output_path(path, option)


def output_folder(path, option: str):
    """Check an output folder option before anything is computed; return the Path."""
    from ..files import check_output_path

    return check_output_path(path, option, folder=True)


def check_plot_option(args) -> None:
    """Refuse a ``--plot`` path that cannot take a figure, before anything is computed."""
    if args.plot:
        from ..plots import check_figure_path

        check_figure_path(args.plot, "--plot")


def print_json(payload) -> None:
    """Print plain JSON: NaN and infinities (e.g. an undefined distance) become null."""
    from ..files import json_ready

    print(json.dumps(json_ready(payload), indent=2, allow_nan=False))


def write_simulation(args, frame, figure, payload: dict) -> None:
    """Write a simulated twitch's CSV (``args.out``) and figure (``args.plot``), each atomically
    and only after everything is computed, and name them in ``payload`` (``csv``, ``plot``).

    Parameters
    ----------
    args : argparse.Namespace
        With ``out`` and ``plot`` (paths or None).
    frame : pandas.DataFrame
        The samples, written with 12 significant digits.
    figure : matplotlib.figure.Figure or None
    payload : dict
        The command's JSON, updated in place.
    """
    from ..files import atomic_path

    if args.out:
        with atomic_path(args.out) as temporary:
            frame.to_csv(temporary, index=False, float_format="%.12g")
        payload["csv"] = str(args.out)
    if figure is not None:
        from ..plots import save_figure

        save_figure(figure, args.plot)
        payload["plot"] = str(args.plot)
