"""Benchmark of one calibration-study replicate against another checkout: prints its figures,
checks nothing (not a test).

Usage (from the repository root)::

    git archive main src | tar -x -C /tmp/before       # the code before
    python benchmarks/bench_replicate.py --before /tmp/before/src
    python benchmarks/bench_replicate.py --before /tmp/before/src \
        --spec fits/frog_tibialis_10C_trace.toml

Each round runs, in a fresh interpreter per checkout (this one's ``src`` and ``--before``, in
turns, each taking each place in turn), SBC replicates ``--first`` ... ``--first + --replicates -
1`` of the spec (study seed 1, what ``twitchfit validate sbc`` runs for them, in one process: the
spec is read once), after one warm-up replicate. Figures: the CPU seconds per replicate of each
checkout (median over rounds; CPU time, so the other engineers' load matters less than for wall
time), where they went (least squares, sampling, the rest), the ratio, the projected wall time of
N = 200 with ``--jobs 2`` on two otherwise idle cores (200 x CPU / 2), and whether both checkouts'
replicates are equal (statuses, ranks, posterior medians to 1e-9).
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
from checkouts import comparison_parser, in_turns, run_child

ROOT = Path(__file__).resolve().parents[1]

_CHILD = r"""
import json, sys, time
import twitchfit.fit.pipeline as pipeline
from twitchfit.fit.calibration import run_replicate
spec, first, count = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
stages = {"least_squares_s": 0.0, "sampling_s": 0.0}
fit_prepared = pipeline.fit_prepared
def timed(*args, **options):
    result = fit_prepared(*args, **options)
    for key in stages:
        stages[key] += result.timings.get(key, 0.0)
    return result
import twitchfit.fit.calibration as calibration
calibration.fit_prepared = timed
run_replicate(spec, 1, first + count)  # warm-up (JIT caches, the spec read once)
for key in stages:
    stages[key] = 0.0
replicates = []
begin, cpu = time.perf_counter(), time.process_time()
for index in range(first, first + count):
    replicates.append(run_replicate(spec, 1, index))
cpu, wall = time.process_time() - cpu, time.perf_counter() - begin
print(json.dumps({"cpu_s": cpu / count, "wall_s": wall / count,
                  "least_squares_s": stages["least_squares_s"] / count,
                  "sampling_s": stages["sampling_s"] / count,
                  "replicates": [{"status": r.status, "ranks": r.ranks, "medians": {
                      name: entry["median"] for name, entry in (r.posterior or {}).items()}}
                      for r in replicates]}))
"""


def _same(a: list, b: list) -> bool:
    for x, y in zip(a, b):
        if x["status"] != y["status"] or x["ranks"] != y["ranks"]:
            return False
        for name, value in x["medians"].items():
            if abs(value - y["medians"][name]) > 1e-9 * max(abs(value), 1e-300):
                return False
    return len(a) == len(b)


def main(argv=None) -> int:
    parser = comparison_parser(__doc__.splitlines()[0], rounds=2)
    parser.add_argument("--spec", default=str(ROOT / "fits" / "frog_tibialis_10C.toml"))
    parser.add_argument("--replicates", type=int, default=8)
    parser.add_argument("--first", type=int, default=0)
    args = parser.parse_args(argv)
    checkouts = {"before": args.before, "now": str(ROOT / "src")}
    print(f"{Path(args.spec).name}: SBC replicates {args.first}-{args.first + args.replicates - 1} "
          f"(study seed 1), {args.rounds} rounds, load average {os.getloadavg()[0]:.1f}")
    results = in_turns(checkouts, args.rounds, lambda src: run_child(
        src, _CHILD, args.spec, args.first, args.replicates))
    keys = ("cpu_s", "wall_s", "least_squares_s", "sampling_s")
    median = {name: {key: float(np.median([r[key] for r in rows])) for key in keys}
              for name, rows in results.items()}
    for name in checkouts:
        m = median[name]
        print(f"{name:6s}: {m['cpu_s']:.2f} s CPU a replicate ({m['wall_s']:.2f} s wall: least "
              f"squares {m['least_squares_s']:.2f} s, sampling {m['sampling_s']:.2f} s); N = 200 "
              f"with --jobs 2 on two idle cores: {200 * m['cpu_s'] / 2 / 60:.1f} min")
    same = all(_same(results["before"][0]["replicates"], r["replicates"])
               for rows in results.values() for r in rows)
    print(f"ratio before/now: CPU {median['before']['cpu_s'] / median['now']['cpu_s']:.2f}x, "
          f"sampling {median['before']['sampling_s'] / median['now']['sampling_s']:.2f}x; "
          f"replicates equal (statuses, ranks, medians to 1e-9): {same}; load average "
          f"{os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
