"""The ``twitchfit`` console script: Ctrl-C is one line and exit 130 from the first instant.

Importing any module of the :mod:`twitchfit` package runs ``twitchfit/__init__.py`` first, which
imports NumPy (about 0.2 s). A Ctrl-C in that time would end in a ``KeyboardInterrupt`` traceback,
before :func:`twitchfit.cli.main.main` is running to turn it into one line. So the console script
is this top-level module, which imports only the standard library's :mod:`os`, :mod:`signal` and
:mod:`sys`, installs its SIGINT handler, and then imports and runs the real entry point.

Not for anything else: ``python -m twitchfit`` and the Python interface do not pass through here.
"""
import os
import signal
import sys

#: The exit status of an interrupted command (the shell's 128 + SIGINT); the same as
#: ``twitchfit.errors.EXIT_INTERRUPTED``, which cannot be imported yet.
EXIT_INTERRUPTED = 130


def _interrupted_while_starting(signal_number, frame):
    """SIGINT before the command runs: nothing has been written yet, so stop at once."""
    os.write(2, b"twitchfit: interrupted\n")
    os._exit(EXIT_INTERRUPTED)


def main() -> int:
    """Install the start-up SIGINT handler, import the command line, and run it.

    Returns
    -------
    int
        The command's exit status.
    """
    previous = signal.signal(signal.SIGINT, _interrupted_while_starting)
    from twitchfit.cli.main import main as run

    # From here on the command's own handling applies (KeyboardInterrupt -> one line, exit 130).
    signal.signal(signal.SIGINT, previous)
    status = run()
    # The command is done and has said so; a Ctrl-C while the interpreter exits changes nothing.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    return status


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
