"""Helpers of the benchmarks that time this checkout against another one (not a benchmark).

``bench_step.py``, ``bench_replicate.py`` and ``bench_fit.py --before`` run the same measurement in
a fresh interpreter per checkout (``PYTHONPATH`` set to its ``src``), the checkouts taking turns
and each taking each place in turn, so a change of the machine's load affects both alike.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys


def run_child(src: str, code: str, *arguments, **environment) -> dict:
    """Run ``code`` with ``python -c`` and ``src`` on the path; the JSON of its last output line."""
    variables = dict(os.environ, PYTHONPATH=src, **environment)
    output = subprocess.run([sys.executable, "-c", code, *map(str, arguments)], env=variables,
                            capture_output=True, text=True, check=True).stdout
    return json.loads(output.strip().splitlines()[-1])


def in_turns(checkouts: dict, rounds: int, measure) -> dict:
    """``measure(src)`` for every checkout (name to ``src`` folder) in each of ``rounds`` rounds,
    the order reversed every other round; the results per checkout name, in round order."""
    results = {name: [] for name in checkouts}
    for round_index in range(rounds):
        order = list(checkouts) if round_index % 2 == 0 else list(reversed(checkouts))
        for name in order:
            results[name].append(measure(checkouts[name]))
    return results


def comparison_parser(description: str, rounds: int):
    """An argument parser with ``--before`` (the other checkout's ``src``, required) and
    ``--rounds`` (default ``rounds``)."""
    import argparse

    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--before", required=True, help="src folder of the code to compare with")
    parser.add_argument("--rounds", type=int, default=rounds)
    return parser
