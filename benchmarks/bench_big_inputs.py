"""Benchmark of reading a long recording: prints its figures, checks nothing (not a test).

Usage (from the repository root)::

    python benchmarks/bench_big_inputs.py                 # 10 minutes at 10 kHz: 6 million rows
    python benchmarks/bench_big_inputs.py --minutes 2 --baseline-minutes 0.5   # quicker

It writes a CSV and a ``.ddf`` record of ``--minutes`` minutes at 10 kHz (a twitch every second on a
noisy baseline; neither is shipped), and a shorter one of ``--baseline-minutes`` (1), to a
temporary folder, and then reads each in a fresh interpreter:

(a) the baseline, on the shorter record only: ``read_trace(path)``, every row (the reader's checks
    on every cell; about 50 us a row on this machine, so minutes and gigabytes for 6 million);
(b) ``read_trace(path, read_window=(-50, 300))``: the rows within 50 ms before and 300 ms after the
    first stimulus (:mod:`twitchfit.inputs.traces.windowed`), on both records;

each with its wall time after the imports (best of ``--repeats``) and the child's peak resident
memory (``resource.getrusage(RUSAGE_SELF).ru_maxrss``, imports included: compare with the child
that only imports the readers), and the ratios (a)/(b) on the shorter record. It also checks that
(b)'s samples equal (a)'s in the window.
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
# ru_maxrss survives fork and exec on Linux (a child starts at its parent's peak), so the files are
# written in another child; VmHWM, the peak of this process's own memory map, says the same here
high_water = next((int(line.split()[1]) / 1024.0 for line in open("/proc/self/status")
                   if line.startswith("VmHWM:")), None)
print(json.dumps({"seconds": done - imported, "rows": rows, "vmhwm_mb": high_water,
                  "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0}))
"""

_WRITER = r"""
import sys
sys.path.insert(0, sys.argv[1])
from pathlib import Path
from bench_big_inputs import _write
_write(Path(sys.argv[2]), float(sys.argv[3]), int(sys.argv[4]))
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


def _best(path, fmt, window, repeats) -> dict:
    """The quickest of ``repeats`` children reading ``path``."""
    return min((_child(path, fmt, window) for _ in range(repeats)), key=lambda run: run["seconds"])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=10.0, help="the long record (10)")
    parser.add_argument("--baseline-minutes", type=float, default=1.0,
                        help="the record the whole-file read is timed on (1); 0 skips it")
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--seed", type=int, default=7)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="twitchfit-bench-big-") as work:
        folder = Path(work)
        records = [("long", args.minutes)]
        if args.baseline_minutes > 0:
            records.insert(0, ("short", args.baseline_minutes))
        files = {}
        for name, minutes in records:
            start = time.perf_counter()
            (folder / name).mkdir()
            # in a child, so that this process (whose peak RSS its children inherit) stays small
            subprocess.run([sys.executable, "-c", _WRITER, str(Path(__file__).parent),
                            str(folder / name), repr(minutes), str(args.seed)], check=True)
            files[name] = {"csv": folder / name / "long.csv", "ddf": folder / name / "long.ddf"}
            rows = int(round(minutes * 60.0 * RATE_HZ))
            print(f"{name}: {minutes:g} min, {rows:,} rows at 10 kHz, written in "
                  f"{time.perf_counter() - start:.0f} s: " + ", ".join(
                      f"{fmt} {path.stat().st_size / 1e6:.0f} MB"
                      for fmt, path in files[name].items()))
        imported = _child(files["long"]["csv"], "csv", "none")
        print(f"a child that only imports the readers: peak RSS {imported['peak_mb']:.0f} MB "
              f"(VmHWM {imported['vmhwm_mb']:.0f} MB)")
        print("| record | format | read | rows kept | time | peak RSS | whole / window |")
        print("|---|---|---|---|---|---|---|")
        for name, minutes in records:
            for fmt, path in files[name].items():
                run = _best(path, fmt, list(WINDOW_MS), args.repeats)
                label = f"{minutes:g} min"
                if name == "short":
                    whole = _best(path, fmt, None, args.repeats)
                    _child(path, fmt, list(WINDOW_MS), folder / f"{fmt}_w.npz")
                    _child(path, fmt, None, folder / f"{fmt}_all.npz")
                    kept = np.load(folder / f"{fmt}_w.npz")
                    every = np.load(folder / f"{fmt}_all.npz")
                    relative = every["time"] - every["stimulus"]
                    inside = (relative >= WINDOW_MS[0]) & (relative <= WINDOW_MS[1])
                    equal = (np.array_equal(kept["time"], every["time"][inside])
                             and np.array_equal(kept["signal"], every["signal"][inside]))
                    print(f"| {label} | {fmt} | (a) every row | {whole['rows']:,} "
                          f"| {whole['seconds']:.2f} s | {whole['peak_mb']:.0f} MB | |")
                    ratio = (f"{whole['seconds'] / run['seconds']:.0f}x time, "
                             f"{whole['peak_mb'] / run['peak_mb']:.2f}x memory; equal: {equal}")
                else:
                    ratio = ""
                print(f"| {label} | {fmt} | (b) read_window {list(WINDOW_MS)} | {run['rows']:,} "
                      f"| {run['seconds']:.2f} s | {run['peak_mb']:.0f} MB | {ratio} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
