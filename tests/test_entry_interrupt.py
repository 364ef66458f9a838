"""Ctrl-C at any moment of the ``twitchfit`` console script: one line, exit 130, no traceback.

The script's entry point is read from the installed metadata, so this tests what ``twitchfit``
runs (``twitchfit_entry:main``); with the former ``twitchfit.cli:main`` a SIGINT during
``import twitchfit`` (its first ~0.2 s) printed a ``KeyboardInterrupt`` traceback.

The child says when its interpreter has started (after ``site``, whose own imports a SIGINT
interrupts with CPython's "Fatal Python error: init_import_site", before any code of ours runs) and
SIGINT follows after each of :data:`DELAYS`. What stays unprotected is the import of the entry
module itself (a 1 kB file, 2-10 ms here with the editable install's finder), so the delays
start after it.

A ``features`` call can end before the later delays on an idle machine (0.1-0.2 s in all with a
wheel install): a child that has already exited is not signalled and must have succeeded, and at
least :data:`MIN_INTERRUPTED` of the delays must have caught it running, so that the test keeps
its point on any machine. A signal that reaches the child after its whole output, as the
interpreter exits, leaves exit status 0 and no message: the command had done its work.
"""
import signal
import subprocess
import sys
import time
from importlib.metadata import entry_points

import pytest

#: Seconds between the interpreter's start and SIGINT: during ``import twitchfit`` and its NumPy
#: import (about 0.2 s after the start), and once the command runs (``features`` takes 0.5-1 s).
DELAYS = (0.03, 0.045, 0.06, 0.08, 0.1, 0.13, 0.16, 0.2, 0.25, 0.3)
#: How many of the delays must interrupt a running child (the first ones fall inside its imports).
MIN_INTERRUPTED = 3
#: The last line ``features`` prints: a child that printed it and exited 0 had finished its work
#: when SIGINT arrived (during the interpreter's exit, where CPython no longer raises it).
COMPLETE_OUTPUT = "impulse (force-time integral)"


def _console_script_code() -> str:
    """Python code that does what the installed ``twitchfit`` script does, after a line out."""
    (entry,) = entry_points(group="console_scripts", name="twitchfit")
    return (f"import os, sys; os.write(1, b'started\\n'); from {entry.module} import {entry.attr}; "
            f"sys.exit({entry.attr}())")


def _interrupt_after(delay: float) -> tuple[subprocess.CompletedProcess, bool]:
    """The child's outcome, and whether SIGINT was sent (False: it had exited already)."""
    child = subprocess.Popen([sys.executable, "-c", _console_script_code(), "features"],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert child.stdout.readline() == "started\n"
    time.sleep(delay)
    signalled = child.poll() is None
    if signalled:
        child.send_signal(signal.SIGINT)
    stdout, stderr = child.communicate(timeout=60)
    return subprocess.CompletedProcess(child.args, child.returncode, stdout, stderr), signalled


@pytest.mark.slow
def test_sigint_at_start_is_one_line_and_exit_130():
    interrupted = 0
    for delay in DELAYS:
        done, signalled = _interrupt_after(delay)
        assert "Traceback" not in done.stderr, (delay, done.stderr)
        if not signalled:  # the command had finished before the delay
            assert done.returncode == 0, (delay, done.returncode, done.stderr)
            continue
        if done.returncode == 0 and not done.stderr and COMPLETE_OUTPUT in done.stdout:
            continue  # the signal came as the interpreter exited, after the whole output
        interrupted += 1
        assert done.returncode == 130, (delay, done.returncode, done.stderr)
        assert done.stderr.strip().splitlines() == ["twitchfit: interrupted"], (delay, done.stderr)
    assert interrupted >= MIN_INTERRUPTED, interrupted
