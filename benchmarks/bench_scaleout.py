"""Benchmark of calibration studies scaled out: prints its figures, checks nothing (not a test).

Usage (from the repository root)::

    python benchmarks/bench_scaleout.py                      # 8 SBC replicates per configuration
    python benchmarks/bench_scaleout.py --n 100                 # the throughput table
    python benchmarks/bench_scaleout.py --n 1000 --workers 2 --no-local   # 1,000 on one cluster
    python benchmarks/bench_scaleout.py --spec fits/frog_tibialis_10C_trace.toml --n 4

Runs ``--n`` replicates of the SBC study of ``--spec`` (``twitchfit.fit.calibration.run_study``,
the code behind ``twitchfit validate sbc``) in each configuration, all in this run:

(a) the baseline: one process (``--jobs 1``);
(b) local worker processes (``--jobs 2``, :class:`twitchfit.fit.workers.WorkerPool`);
(c) a Dask ``LocalCluster`` of 1, 2 and more worker processes (``--workers``; one thread each),
    through ``--dask-scheduler``, the same ``run_all`` path with the same tasks; more workers than
    cores simulate a larger cluster by processes.

For each: wall time (cluster start-up not counted, shown apart), replicates per minute, the
speed-up over (a), and the hours 1,000 replicates would take at that rate. It also checks that
every configuration gave the same replicates as (a) (the numbers come from the seed and the index,
wherever a replicate runs). With ``--no-local`` only the clusters run, the first the reference.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _numbers(replicates) -> list:
    return [{key: value for key, value in replicate.summary().items() if key != "seconds"}
            for replicate in replicates]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spec", default=str(ROOT / "fits" / "frog_tibialis_10C.toml"))
    parser.add_argument("--n", type=int, default=8, help="replicates per configuration (8)")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2, 4],
                        help="Dask worker processes per cluster (1 2 4)")
    parser.add_argument("--no-local", action="store_true",
                        help="skip (a) and (b): only the Dask clusters, the first of them the "
                        "reference (a long study on a cluster alone)")
    args = parser.parse_args(argv)

    import distributed

    from twitchfit.fit.calibration import prepared_spec, run_study

    prepared_spec(args.spec)  # numba caches and the spec, before anything is timed
    print(f"SBC of {Path(args.spec).name}, {args.n} replicates per configuration, "
          f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at the start")
    rows = []

    def timed(label, **options):
        start = time.perf_counter()
        replicates = run_study(args.spec, args.n, args.seed, progress=False, **options)
        rows.append((label, time.perf_counter() - start, replicates))
        print(f"  {label}: {rows[-1][1]:.1f} s", flush=True)  # as it goes; the table follows
        return rows[-1]

    if not args.no_local:
        timed("(a) one process, --jobs 1")
        timed("(b) local workers, --jobs 2", jobs=2)
    startups = {}
    for workers in args.workers:
        start = time.perf_counter()
        with distributed.LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                      dashboard_address=":0") as cluster:
            startups[workers] = time.perf_counter() - start
            timed(f"(c) Dask LocalCluster, {workers} worker process{'es' * (workers > 1)}",
                  dask_scheduler=cluster.scheduler_address)
    baseline = rows[0]
    print(f"| configuration | wall time | replicates/min | speed-up over {baseline[0][:3]} "
          f"| 1,000 replicates | same replicates as {baseline[0][:3]} |")
    print("|---|---|---|---|---|---|")
    for label, seconds, replicates in rows:
        rate = args.n / seconds * 60.0
        same = _numbers(replicates) == _numbers(baseline[2])
        print(f"| {label} | {seconds:.1f} s | {rate:.1f} | {baseline[1] / seconds:.2f}x "
              f"| {1000 / rate / 60.0:.1f} h | {same} |")
    print("cluster start-up (not counted above): " + ", ".join(
        f"{workers} workers {seconds:.1f} s" for workers, seconds in startups.items()))
    print(f"load average {os.getloadavg()[0]:.1f} at the end")
    return 0


if __name__ == "__main__":
    sys.exit(main())
