"""Simulation-based calibration of the model family (issue 12): one trace spec per model.

Usage (from the repository root; a long run, not a test)::

    nice -n 19 python validation/sbc_model_family.py --n 100 --jobs 2 --models cooperative chain_4
    python validation/sbc_model_family.py --tabulate          # the README table from the folders

Each model's spec is ``validation/sbc_trace_<model>.toml`` (:data:`MODELS`): a force trace on the
shipped synthetic trace's time grid, log-normal priors around a frog-like twitch of that model,
white noise of known sd. The replicates are those of ``twitchfit validate sbc SPEC --n N --seed 1``
(every replicate's random numbers come from the study seed and its index, so the numbers do not
depend on how they are split), run in chunks of ``--chunk`` replicates per model, the models in
turn, each finished chunk appended to ``<work>/<spec>.jsonl``: a stopped run keeps its chunks, and
a rerun continues from them. Whenever a model's replicates are complete its study folder
``validation/sbc_results/<spec>/`` (sbc.json, sbc_ranks.png, report.html, as ``validate sbc``
writes them) is written, with the CPU time of its worker processes and the load average in
its study summary (``timing``), and the table row printed; ``--finish`` writes the folders from
the replicates finished so far (a run stopped by a deadline).
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: The models whose SBC specs ship (``validation/sbc_trace_<model>.toml``), in the order run.
MODELS = ("cooperative", "chain_4", "two_component", "fuglevand", "raikova", "ding2003")
STUDY_SEED = 1
RESULTS = ROOT / "validation" / "sbc_results"


def spec_path(model: str) -> Path:
    """The SBC spec of ``model``."""
    return ROOT / "validation" / f"sbc_trace_{model}.toml"


def _cpu_seconds() -> float:
    """User plus system CPU seconds of this process and its finished children."""
    total = 0.0
    for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN):
        usage = resource.getrusage(who)
        total += usage.ru_utime + usage.ru_stime
    return total


def _load(path: Path) -> list:
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines() if line]


def run_chunk(model: str, indices: list, jobs: int, work: Path) -> None:
    """Run the replicates ``indices`` of ``model``'s study and append them, with their CPU and
    wall seconds and the load average, to the work files."""
    from twitchfit.fit.calibration import run_replicate
    from twitchfit.fit.workers import run_all

    spec = spec_path(model)
    cpu, wall, load = _cpu_seconds(), time.perf_counter(), os.getloadavg()[0]
    replicates = run_all(run_replicate, [(str(spec), STUDY_SEED, i, None) for i in indices],
                         jobs, f"SBC {model}", progress=False)
    with (work / f"{spec.stem}.jsonl").open("a", encoding="utf-8") as out:
        for replicate in replicates:
            out.write(json.dumps(replicate.summary()) + "\n")
    with (work / f"{spec.stem}.chunks.jsonl").open("a", encoding="utf-8") as out:
        out.write(json.dumps({"indices": [indices[0], indices[-1]],
                              "cpu_s": _cpu_seconds() - cpu,
                              "wall_s": time.perf_counter() - wall,
                              "load_start": load, "load_end": os.getloadavg()[0]}) + "\n")


def finish(model: str, n: int, work: Path) -> dict:
    """Write ``model``'s study folder from its first ``n`` replicates and return the summary."""
    from twitchfit.fit.calibration import Replicate, sbc_summary, write_study

    spec = spec_path(model)
    rows = sorted(_load(work / f"{spec.stem}.jsonl"), key=lambda row: row["index"])[:n]
    replicates = [Replicate(**row) for row in rows]
    summary = sbc_summary(replicates, spec.relative_to(ROOT).as_posix(), STUDY_SEED)
    chunks = _load(work / f"{spec.stem}.chunks.jsonl")
    summary["timing"] = {"cpu_s": sum(c["cpu_s"] for c in chunks),
                         "wall_s": sum(c["wall_s"] for c in chunks),
                         "load": [min(c["load_start"] for c in chunks),
                                  max(c["load_end"] for c in chunks)]}
    write_study(summary, RESULTS / spec.stem)
    return summary


def _percent(entry: dict, mass: str) -> str:
    coverage = entry["coverage"][mass]
    return f"{100 * coverage['observed']:.0f} % ({coverage['p_value']:.2f})"


def table(models) -> str:
    """The README table from the shipped study folders of ``models``."""
    lines = ["| model | parameter | chi-square p | 50 % coverage (p) | 90 % coverage (p) |",
             "|---|---|---|---|---|"]
    notes = []
    for model in models:
        path = RESULTS / spec_path(model).stem / "sbc.json"
        if not path.exists():
            continue
        summary = json.loads(path.read_text(encoding="utf-8"))
        first = True
        for name, entry in summary["parameters"].items():
            label = f"{model} (N {summary['n']})" if first else ""
            lines.append(f"| {label} | {name} | {entry['histogram']['p_value']:.2f} | "
                         f"{_percent(entry, '50')} | {_percent(entry, '90')} |")
            first = False
        statuses = ", ".join(f"{count} {status}"
                             for status, count in sorted(summary["statuses"].items()))
        timing = summary["timing"]
        notes.append(f"- {model}: N = {summary['n']}, {statuses}; Bonferroni p "
                     f"{summary['uniformity']['bonferroni_p_value']:.2g}; "
                     f"{timing['cpu_s'] / 60:.1f} CPU min, {timing['wall_s'] / 60:.1f} min wall, "
                     f"load {timing['load'][0]:.1f}-{timing['load'][1]:.1f}")
    return "\n".join(lines + [""] + notes)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=100, help="replicates per model (100)")
    parser.add_argument("--jobs", type=int, default=2, help="worker processes (2)")
    parser.add_argument("--chunk", type=int, default=10, help="replicates per chunk (10)")
    parser.add_argument("--models", nargs="+", default=list(MODELS), choices=MODELS)
    parser.add_argument("--work", type=Path, default=RESULTS / "model_family_work",
                        help="where finished chunks are kept")
    parser.add_argument("--tabulate", action="store_true", help="only print the table")
    parser.add_argument("--finish", action="store_true",
                        help="write the study folders from the replicates finished so far")
    args = parser.parse_args(argv)
    if args.finish:
        for model in args.models:
            done = _load(args.work / f"{spec_path(model).stem}.jsonl")
            if done:
                finish(model, len(done), args.work)
    if args.tabulate or args.finish:
        print(table(args.models))
        return 0
    args.work.mkdir(parents=True, exist_ok=True)
    pending = list(args.models)
    while pending:
        for model in list(pending):
            done = {row["index"] for row in _load(args.work / f"{spec_path(model).stem}.jsonl")}
            todo = [i for i in range(args.n) if i not in done][:args.chunk]
            if todo:
                run_chunk(model, todo, args.jobs, args.work)
                print(f"{time.strftime('%H:%M:%S')} {model}: {len(done) + len(todo)} of "
                      f"{args.n}", flush=True)
            if len(done) + len(todo) >= args.n:
                summary = finish(model, args.n, args.work)
                print(f"{model} done: statuses {summary['statuses']}, Bonferroni p "
                      f"{summary['uniformity']['bonferroni_p_value']:.3g}", flush=True)
                pending.remove(model)
    print(table(args.models))
    return 0


if __name__ == "__main__":
    sys.exit(main())
