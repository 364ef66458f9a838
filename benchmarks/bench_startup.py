"""Benchmark of start-up: prints its figures, checks nothing (not a test).

Usage (from the repository root)::

    python benchmarks/bench_startup.py            # best of 5 runs of each command
    python benchmarks/bench_startup.py --repeats 10
    git archive ebabfda src | tar -x -C /tmp/before    # the code before the lazy imports
    python benchmarks/bench_startup.py --before /tmp/before/src

Figures, all measured in this run, wall time of a fresh interpreter, best of ``--repeats``:

(a) ``python -c pass``: the baseline (the interpreter's own start-up);
(b) ``twitchfit --help`` (target: under 1 s);
(c) ``twitchfit features`` at the paper's parameters (target: under 1 s): exact features (numba
    kernels loaded from their cache) and the ode45-like grid reading (scipy's ``solve_ivp``);
(d) ``python -c "import twitchfit"``;
and each over the baseline. With ``--before SRC`` every command is also timed with ``SRC`` (another
checkout's ``src`` folder) first on ``PYTHONPATH``, in the same run, and the ratio printed.
``python -X importtime -m twitchfit features`` shows where the time goes.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

COMMANDS = (
    ("python -c pass (baseline)", [sys.executable, "-c", "pass"]),
    ("twitchfit --help", [sys.executable, "-m", "twitchfit", "--help"]),
    ("twitchfit features", [sys.executable, "-m", "twitchfit", "features"]),
    ("import twitchfit", [sys.executable, "-c", "import twitchfit"]),
)


def best_seconds(command: list[str], repeats: int, source: str | None = None) -> float:
    """Best wall time of ``repeats`` runs of ``command``, seconds (output discarded); with
    ``source``, that folder first on ``PYTHONPATH``."""
    environment = dict(os.environ)
    if source:
        environment["PYTHONPATH"] = os.pathsep.join(filter(None, (source,
                                                                   environment.get("PYTHONPATH"))))
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        subprocess.run(command, check=True, stdout=subprocess.DEVNULL, env=environment)
        best = min(best, time.perf_counter() - start)
    return best


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--before", metavar="SRC", help="also time the code in SRC")
    args = parser.parse_args(argv)
    for source in {None, args.before}:  # warm-up: numba's caches written, files in the OS cache
        best_seconds(COMMANDS[2][1], 1, source)
    baseline = None
    for label, command in COMMANDS:
        seconds = best_seconds(command, args.repeats)
        baseline = seconds if baseline is None else baseline
        line = f"{label:28s} {seconds:7.3f} s {seconds / baseline:6.1f} x baseline"
        if args.before and baseline is not seconds:
            before = best_seconds(command, args.repeats, args.before)
            line += f"   before {before:7.3f} s, {before / seconds:5.1f} x faster now"
        print(line)


if __name__ == "__main__":
    main()
