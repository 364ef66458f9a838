"""Benchmark of ``twitchfit report --index``: prints its figures, checks nothing (not a test).

Usage (from the repository root)::

    python benchmarks/bench_report.py                       # one small fit, copied into 20 folders
    python benchmarks/bench_report.py --results /tmp/idx_results     # real fits (twitchfit fit)
    git archive 25fc53e src | tar -x -C /tmp/before          # the code before this change
    python benchmarks/bench_report.py --results /tmp/idx_results --before /tmp/before/src

Without ``--results`` the script fits ``fits/frog_tibialis_10C.toml`` once with ``--report``
(about half a minute)
and copies the result folder ``--n`` times (default 20) under different names: every copy is drawn
in full, so the timing is that of 20 fits.

Figures, all measured in this run, wall time of a fresh ``python -m twitchfit report --index`` on a
fresh copy of the results folder, best of ``--repeats`` (the copy and the first read of the files
are not timed):

(a) with ``--before SRC``: the previous code (``SRC`` first on ``PYTHONPATH``), no report there yet;
(b) this code, no report there yet (every report drawn);
(c) this code again on the folder (b) wrote: every report current, none drawn (target: under 5 s
    for 20 fits);
(d) this code after one fit's ``report.html`` was removed: one report drawn;
(e) this code with ``--jobs 2`` (two worker processes), no report there yet;
(f) without ``--results``: the copies as ``twitchfit fit --report`` left them (each with its
    report, which the index finds current; the target, under 5 s for 20 fits, for a user who
    fits with ``--report``);
with the ratios (a)/(b), (a)/(c), (b)/(c), and the cost of drawing one report, ((b) - (c)) / N.
With ``--before`` the outputs of (a) and (b) are also compared: each ``report.html`` of (b) without
its digest line must equal (a)'s byte for byte, and the ``index.html`` files must be equal (they
differ, as they should, when (a) is code from before the interactive reports). Each figure is
printed as wall time and as CPU time (user + system of the ``report`` process): on a shared
machine the wall time measures the other work too.
"""
from __future__ import annotations

import argparse
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "fits" / "frog_tibialis_10C.toml"


def _environment(source: str | None) -> dict:
    environment = dict(os.environ, MPLBACKEND="Agg")
    if source:
        environment["PYTHONPATH"] = os.pathsep.join(filter(None, (source,
                                                                   environment.get("PYTHONPATH"))))
    return environment


#: CPU seconds (user + system) of the last :func:`_report_index`: on a machine shared with other
#: work the wall time mostly measures the others, the CPU time this process.
LAST_CPU = {"seconds": 0.0}


def _report_index(folder: Path, source: str | None, *options: str) -> float:
    """Wall time of one ``report --index folder [options]``, seconds (CPU time in ``LAST_CPU``)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "twitchfit", "report", "--index", str(folder), *options],
                   check=True, stdout=subprocess.DEVNULL, env=_environment(source))
    elapsed = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    LAST_CPU["seconds"] = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return elapsed


def _fresh_copy(pristine: Path, work: Path, name: str, keep_reports: bool = False) -> Path:
    target = work / name / pristine.name  # the same folder name, so index.html compares
    if target.parent.exists():
        shutil.rmtree(target.parent)
    shutil.copytree(pristine, target, symlinks=True)
    for report in [] if keep_reports else target.glob("*/report.html"):
        report.unlink()
    for index in target.glob("index.html"):
        index.unlink()
    return target


def _made_results(work: Path, n: int) -> Path:
    """``n`` copies of one small fit's result folder, in ``work/results``."""
    fitted = work / "fitted"
    subprocess.run([sys.executable, "-m", "twitchfit", "fit", str(SPEC), "--out", str(fitted),
                    "--report"], check=True, stdout=subprocess.DEVNULL, env=_environment(None))
    (single,) = [path for path in fitted.iterdir() if (path / "summary.json").is_file()]
    results = work / "results"
    for index in range(n):
        shutil.copytree(single, results / f"{single.name}_{index:02d}")
    return results


def _without_digest(text: bytes) -> bytes:
    first, _, rest = text.partition(b"\n")
    if rest.startswith(b"<!-- twitchfit report inputs sha256:"):
        rest = rest.partition(b"\n")[2]
    return first + b"\n" + rest


def _compare(before: Path, after: Path, strip: bool = True) -> str:
    """Whether the reports and index in ``after`` equal those in ``before`` (with ``strip``: once
    the digest line of ``after``'s reports is removed)."""
    different = []
    for report in sorted(before.glob("*/report.html")):
        mine = (after / report.parent.name / "report.html").read_bytes()
        if (_without_digest(mine) if strip else mine) != report.read_bytes():
            different.append(report.parent.name)
    if (before / "index.html").read_bytes() != (after / "index.html").read_bytes():
        different.append("index.html")
    count = len(list(before.glob("*/report.html")))
    return ("outputs: every report.html (but its digest line) and index.html byte-identical "
            f"({count} reports)" if not different else f"outputs DIFFER: {', '.join(different)}")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", type=Path, help="a results folder (twitchfit fit --out)")
    parser.add_argument("--n", type=int, default=20, help="copies of the small fit (default 20)")
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--before", metavar="SRC", help="also time the code in SRC")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench_report_") as temporary:
        work = Path(temporary)
        pristine = args.results if args.results else _made_results(work, args.n)
        n = sum(1 for path in pristine.iterdir() if (path / "summary.json").is_file())
        print(f"report --index of {n} result folders in {pristine}; wall time of a fresh process, "
              f"best of {args.repeats}")
        times = {}
        cpu = {}

        def timed(key, folder, source, *options):
            seconds = _report_index(folder, source, *options)
            if seconds < times.get(key, float("inf")):
                times[key] = seconds
            cpu[key] = min(cpu.get(key, float("inf")), LAST_CPU["seconds"])

        cases = ([("a", args.before)] if args.before else []) + [("b", None)]
        for key, source in cases:
            for _ in range(args.repeats):
                timed(key, _fresh_copy(pristine, work, key), source)
        drawn = work / "b" / pristine.name
        for _ in range(args.repeats):
            timed("c", drawn, None)
        first = sorted(drawn.glob("*/report.html"))[0]
        for _ in range(args.repeats):
            first.unlink()
            timed("d", drawn, None)
        for _ in range(args.repeats):
            timed("e", _fresh_copy(pristine, work, "e"), None, "--jobs", "2")
        with_reports = list(pristine.glob("*/report.html"))
        if with_reports:
            for _ in range(args.repeats):
                timed("f", _fresh_copy(pristine, work, "f", keep_reports=True), None)
        labels = {"a": "(a) previous code, no reports yet",
                  "b": "(b) this code, no reports yet (all drawn)",
                  "c": "(c) this code, all reports current (none drawn)",
                  "d": "(d) this code, one report to draw",
                  "e": "(e) this code, --jobs 2, no reports yet",
                  "f": f"(f) folders of fit --report ({len(with_reports)} reports)"}
        for key, seconds in times.items():
            print(f"{labels[key]:<50s} {seconds:8.2f} s wall, {cpu[key]:8.2f} s CPU")
        if "a" in times:
            print(f"(a)/(b) {times['a'] / times['b']:.2f}   (a)/(c) {times['a'] / times['c']:.2f}"
                  f"   CPU (a)/(b) {cpu['a'] / cpu['b']:.2f}")
        print(f"(b)/(c) {times['b'] / times['c']:.2f}   one report drawn: "
              f"{(times['b'] - times['c']) / n:.2f} s   (b)/(e) {times['b'] / times['e']:.2f}"
              + (f"   (b)/(f) {times['b'] / times['f']:.2f}" if "f" in times else ""))
        print("(e) against (b): " + _compare(drawn, work / "e" / pristine.name, strip=False)
              .replace(" (but its digest line)", ""))
        if args.before:
            print(_compare(work / "a" / pristine.name, drawn))


if __name__ == "__main__":
    main()
