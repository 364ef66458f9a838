"""Benchmark of start-up: prints its figures, checks nothing (not a test).

Usage (from the repository root)::

    python benchmarks/bench_startup.py            # best of 5 runs of each command
    python benchmarks/bench_startup.py --repeats 10
    git archive ebabfda src | tar -x -C /tmp/before    # the code before the lazy imports
    python benchmarks/bench_startup.py --before /tmp/before/src

Figures, all measured in this run, wall time of a fresh interpreter, best of ``--repeats``:

(a) ``python -c pass``: the baseline (the interpreter's own start-up);
(b) ``twitchfit --help`` (target: under 1 s);
(c) ``twitchfit features`` at the paper's parameters (target: under 1 s): exact features (the
    numba kernels run as interpreted Python, see ``cli/model.py``; before, loaded from numba's
    cache) and the ode45-like grid reading (scipy's ``solve_ivp``);
(d) ``python -c "import twitchfit"``;
and each over the baseline, as wall time and as CPU time (user + system: on a shared machine the
wall time measures the other work too). With ``--before SRC`` every command is also timed with
``SRC`` (another checkout's ``src`` folder) first on ``PYTHONPATH``, in the same run, the two
checkouts in turns, and the ratios printed.
``python -X importtime -m twitchfit features`` shows where the time goes.
"""
from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import time

COMMANDS = (
    ("python -c pass (baseline)", [sys.executable, "-c", "pass"]),
    ("twitchfit --help", [sys.executable, "-m", "twitchfit", "--help"]),
    ("twitchfit features", [sys.executable, "-m", "twitchfit", "features"]),
    ("import twitchfit", [sys.executable, "-c", "import twitchfit"]),
)


def _environment(source: str | None) -> dict:
    environment = dict(os.environ)
    if source:
        environment["PYTHONPATH"] = os.pathsep.join(filter(None, (source,
                                                                   environment.get("PYTHONPATH"))))
    return environment


def _run_once(command: list[str], source: str | None) -> tuple[float, float]:
    """Wall time and CPU time (user + system) of one run of ``command``, seconds."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL, env=_environment(source))
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def best_seconds(command: list[str], repeats: int, source: str | None = None) -> float:
    """Best wall time of ``repeats`` runs of ``command``, seconds (output discarded); with
    ``source``, that folder first on ``PYTHONPATH``."""
    return min(_run_once(command, source)[0] for _ in range(repeats))


def best_in_turns(command: list[str], repeats: int, sources) -> list[tuple[float, float]]:
    """Best wall and best CPU time of ``command`` for each of ``sources`` (None: this checkout),
    the sources run in turns, so that a change of the machine's load falls on all of them."""
    best = [(float("inf"), float("inf")) for _ in sources]
    for _ in range(repeats):
        for position, source in enumerate(sources):
            wall, cpu = _run_once(command, source)
            best[position] = (min(best[position][0], wall), min(best[position][1], cpu))
    return best


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--before", metavar="SRC", help="also time the code in SRC")
    args = parser.parse_args(argv)
    for source in {None, args.before}:  # warm-up: numba's caches written, files in the OS cache
        best_seconds(COMMANDS[2][1], 1, source)
    print(f"load average {os.getloadavg()[0]:.2f}; best of {args.repeats}, wall (CPU: user + "
          "system)" + ("; this checkout and --before in turns" if args.before else ""))
    baseline = None
    sources = [None, args.before] if args.before else [None]
    for label, command in COMMANDS:
        timings = best_in_turns(command, args.repeats, sources if baseline else [None])
        seconds, cpu = timings[0]
        baseline = seconds if baseline is None else baseline
        line = f"{label:28s} {seconds:7.3f} s ({cpu:5.3f} s) {seconds / baseline:6.1f} x baseline"
        if len(timings) > 1:
            before, before_cpu = timings[1]
            line += (f"   before {before:7.3f} s ({before_cpu:5.3f} s), {before / seconds:5.2f} x "
                     f"faster now (CPU {before_cpu / cpu:5.2f} x)")
        print(line)


if __name__ == "__main__":
    main()
