"""Benchmark of ``twitchfit report --index``: prints its figures, checks nothing (not a test).

Usage (from the repository root)::

    python benchmarks/bench_report.py                       # one small fit, copied into 20 folders
    python benchmarks/bench_report.py --results /tmp/idx_results     # real fits (twitchfit fit)
    git archive 25fc53e src | tar -x -C /tmp/before          # the code before this change
    python benchmarks/bench_report.py --results /tmp/idx_results --before /tmp/before/src

Without ``--results`` the script fits ``fits/frog_tibialis_10C.toml`` once with ``--report`` (the
default of ``twitchfit fit`` now; a few seconds)
and copies the result folder ``--n`` times (default 20) under different names: every copy is drawn
in full, so the timing is that of 20 fits.

Figures, all measured in this run, wall time of a fresh ``python -m twitchfit report --index`` on a
fresh copy of the results folder, best of ``--repeats`` (the copy and the first read of the files
are not timed):

(a) with ``--before SRC``: the previous code (``SRC`` first on ``PYTHONPATH``), no report there yet,
    ``--jobs 1``;
(a2) with ``--before SRC``: the previous code with ``--jobs 2``, no report there yet;
(b) this code, no report there yet (every report drawn), ``--jobs 1``;
(c) this code again on the folder (b) wrote: every report current, none drawn (target: under 5 s
    for 20 fits);
(d) this code after one fit's ``report.html`` was removed: one report drawn;
(e) this code with ``--jobs 2`` (two worker processes), no report there yet;
(g) this code without ``--jobs`` (one worker per core), no report there yet;
(f) without ``--results``: the copies as ``twitchfit fit`` leaves them (each with its report,
    which the index finds current; the target, under 5 s for 20 fits, as a user meets it);
with the ratios (a)/(b), (a)/(c), (a2)/(e), (b)/(c), and the cost of drawing one report,
((b) - (c)) / N. ``--cases`` picks some of them (e.g. ``--cases a2,e`` for the two-worker runs).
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
        theirs = report.read_bytes()
        if strip:  # the digest covers the code, which differs between two checkouts
            mine, theirs = _without_digest(mine), _without_digest(theirs)
        if mine != theirs:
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
    parser.add_argument("--cases", default="a,a2,b,c,d,e,f,g",
                        help="the cases to run, comma-separated (default all; (c) and (d) "
                        "need (b))")
    args = parser.parse_args(argv)
    wanted = set(args.cases.split(","))
    if wanted & {"c", "d"}:
        wanted.add("b")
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

        cases = ([("a", args.before, "1"), ("a2", args.before, "2")] if args.before else []) + [
            ("b", None, "1"), ("e", None, "2"), ("g", None, None)]
        for key, source, jobs in cases:
            if key not in wanted:
                continue
            for _ in range(args.repeats):
                timed(key, _fresh_copy(pristine, work, key), source,
                      *(("--jobs", jobs) if jobs else ()))
        drawn = work / "b" / pristine.name
        if "b" in wanted:
            for _ in range(args.repeats):
                timed("c", drawn, None)
            first = sorted(drawn.glob("*/report.html"))[0]
            for _ in range(args.repeats):
                first.unlink()
                timed("d", drawn, None, "--jobs", "1")
        with_reports = list(pristine.glob("*/report.html"))
        if with_reports and "f" in wanted:
            for _ in range(args.repeats):
                timed("f", _fresh_copy(pristine, work, "f", keep_reports=True), None)
        labels = {"a": "(a) previous code, no reports yet, --jobs 1",
                  "a2": "(a2) previous code, no reports yet, --jobs 2",
                  "b": "(b) this code, no reports yet (all drawn), --jobs 1",
                  "c": "(c) this code, all reports current (none drawn)",
                  "d": "(d) this code, one report to draw",
                  "e": "(e) this code, --jobs 2, no reports yet",
                  "g": "(g) this code, default --jobs, no reports yet",
                  "f": f"(f) folders of fit --report ({len(with_reports)} reports)"}
        for key, seconds in times.items():
            print(f"{labels[key]:<50s} {seconds:8.2f} s wall, {cpu[key]:8.2f} s CPU")
        def ratio(top, bottom, what=times):
            if top in what and bottom in what:
                print(f"  ({top})/({bottom}) {what[top] / what[bottom]:.2f}", end="")

        for top, bottom in (("a", "b"), ("a", "c"), ("a2", "e"), ("a2", "g"), ("b", "c"),
                            ("b", "e"), ("b", "f")):
            ratio(top, bottom)
        print("   CPU:", end="")
        for top, bottom in (("a", "b"), ("a2", "e")):
            ratio(top, bottom, cpu)
        print()
        if "b" in times and "c" in times:
            print(f"one report drawn: {(times['b'] - times['c']) / n:.2f} s")
        for key in ("e", "g"):
            if "b" in wanted and key in times:
                print(f"({key}) against (b): " + _compare(drawn, work / key / pristine.name,
                                                        strip=False)
                      .replace(" (but its digest line)", ""))
        for key, mine in (("a", drawn), ("a2", work / "e" / pristine.name)):
            if key in times and mine.exists():
                print(f"({key}) against ({'b' if key == 'a' else 'e'}): "
                      + _compare(work / key / pristine.name, mine))


if __name__ == "__main__":
    main()
