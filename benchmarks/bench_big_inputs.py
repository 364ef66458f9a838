"""Benchmark of reading a long recording: prints its figures, checks nothing (not a test).

Usage (from the repository root)::

    python benchmarks/bench_big_inputs.py                 # 10 minutes at 10 kHz: 6 million rows
    python benchmarks/bench_big_inputs.py --minutes 1     # quicker
    python benchmarks/bench_big_inputs.py --no-baseline   # skip the whole-file reads

It writes a CSV and a ``.ddf`` record of ``--minutes`` minutes at 10 kHz (a twitch every second on a
noisy baseline; neither is shipped) to a temporary folder, and then reads each in a fresh
interpreter, two ways:

(a) the baseline: ``read_trace(path)``, every row (the reader's checks on every cell);
(b) ``read_trace(path, read_window=(-50, 300))``: the rows within 50 ms before and 300 ms after the
    first stimulus (:mod:`twitchfit.inputs.traces.windowed`);

each with its wall time (best of ``--repeats``) and the child's peak resident memory
(``resource.getrusage(RUSAGE_SELF).ru_maxrss``), against that of a child that only imports
twitchfit's trace readers, and the ratios (a)/(b). It also checks that (b)'s samples equal (a)'s in
the window.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

RATE_HZ = 10_000.0
WINDOW_MS = (-50.0, 300.0)

_CHILD = r"""
import json, resource, sys, time
start = time.perf_counter()
from twitchfit.inputs.traces import read_trace
imported = time.perf_counter()
path, fmt, window = sys.argv[1], sys.argv[2], json.loads(sys.argv[3])
options = ({"time_column": "time_ms", "signal_column": "force (mN)", "stimulus_column": "stimulus"}
           if fmt == "csv" else {})
rows = None
if window != "none":  # "none": import only; null: every row
    trace = read_trace(path, fmt, read_window=window, **options)
    rows = int(trace.time_ms.shape[0])
    if len(sys.argv) > 4:
        import numpy as np
        np.savez(sys.argv[4], time=trace.time_ms, signal=trace.signal, stimulus=trace.stimulus_ms)
done = time.perf_counter()
print(json.dumps({"seconds": done - imported, "rows": rows,
                  "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0}))
"""


def _record(minutes: float, seed: int):
    """A long record: time (ms), force (mN) and a 0/1 stimulus marker, a twitch every second."""
    rng = np.random.default_rng(seed)
    count = int(round(minutes * 60.0 * RATE_HZ))
    time_ms = np.arange(count) / RATE_HZ * 1000.0
    since = np.mod(time_ms - 500.0, 1000.0)  # the first stimulus at 500 ms, then every second
    force = np.where(time_ms >= 500.0, 2.0 * (since / 15.0) * np.exp(1.0 - since / 15.0), 0.0)
    force += rng.normal(0.0, 0.02, count)
    stimulus = ((time_ms >= 500.0) & (since < 0.5)).astype(float)
    return time_ms, force, stimulus


def _write(folder: Path, minutes: float, seed: int) -> dict:
    from twitchfit.inputs.traces import write_ddf

    time_ms, force, stimulus = _record(minutes, seed)
    csv_path = folder / "long.csv"
    with open(csv_path, "w") as stream:  # as write_trace_csv writes, without building a frame
        stream.write("time_ms,force (mN),stimulus\n")
        np.savetxt(stream, np.column_stack([time_ms, force, stimulus]), fmt="%.10g",
                   delimiter=",")
    ddf_path = write_ddf(folder / "long.ddf", force, stimulus, sample_rate_hz=RATE_HZ)
    return {"csv": csv_path, "ddf": ddf_path}


def _child(path, fmt, window, save=None) -> dict:
    arguments = [sys.executable, "-c", _CHILD, str(path), fmt, json.dumps(window)]
    if save:
        arguments.append(str(save))
    done = subprocess.run(arguments, check=True, capture_output=True, text=True)
    return json.loads(done.stdout)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--no-baseline", action="store_true", help="skip the whole-file reads")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="twitchfit-bench-big-") as work:
        folder = Path(work)
        start = time.perf_counter()
        paths = _write(folder, args.minutes, args.seed)
        rows = int(round(args.minutes * 60.0 * RATE_HZ))
        print(f"{rows:,} rows at 10 kHz written in {time.perf_counter() - start:.1f} s: "
              + ", ".join(f"{fmt} {path.stat().st_size / 1e6:.0f} MB"
                          for fmt, path in paths.items()))
        imported = _child(paths["csv"], "csv", "none")
        print(f"importing the readers alone: peak RSS {imported['peak_mb']:.0f} MB")
        print("| format | read | rows kept | time | peak RSS | time ratio | memory ratio |")
        print("|---|---|---|---|---|---|---|")
        for fmt, path in paths.items():
            _child(path, fmt, list(WINDOW_MS), folder / f"{fmt}_w.npz")
            run = min((_child(path, fmt, list(WINDOW_MS)) for _ in range(args.repeats)),
                      key=lambda run: run["seconds"])
            if not args.no_baseline:
                whole = min((_child(path, fmt, None) for _ in range(args.repeats)),
                            key=lambda run: run["seconds"])
                _child(path, fmt, None, folder / f"{fmt}_all.npz")
                kept, every = np.load(folder / f"{fmt}_w.npz"), np.load(folder / f"{fmt}_all.npz")
                relative = every["time"] - every["stimulus"]
                inside = (relative >= WINDOW_MS[0]) & (relative <= WINDOW_MS[1])
                equal = (np.array_equal(kept["time"], every["time"][inside])
                         and np.array_equal(kept["signal"], every["signal"][inside]))
                print(f"| {fmt} | (a) every row | {whole['rows']:,} | {whole['seconds']:.2f} s "
                      f"| {whole['peak_mb']:.0f} MB | | |")
            ratios = ("| |" if args.no_baseline else
                      f"| {whole['seconds'] / run['seconds']:.0f}x "
                      f"| {whole['peak_mb'] / run['peak_mb']:.1f}x |")
            print(f"| {fmt} | (b) read_window {list(WINDOW_MS)} | {run['rows']:,} "
                  f"| {run['seconds']:.2f} s | {run['peak_mb']:.0f} MB {ratios}")
            if not args.no_baseline:
                print(f"  {fmt}: the window's samples equal the whole read's: {equal}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
