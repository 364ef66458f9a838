"""Coverage of the trace fit's 90 % intervals over many noise realisations (a long run, not a test).

Usage (from the repository root)::

    python validation/trace_coverage.py --n 20 --jobs 2

For each seed, a synthetic trace is made exactly like the shipped one (data/make_synthetic_trace.py:
the paper's parameters, 1 kHz, peak 1.0, noise sd 0.01) but with that seed, and fitted with the
settings of fits/frog_tibialis_10C_trace.toml. A calibrated posterior puts the truth inside each
parameter's 90 % interval in about 90 % of realisations; this script prints how often it does, per
parameter, and the shipped realisation's place among them.
"""
from __future__ import annotations

import argparse
import json
import re
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "fits" / "frog_tibialis_10C_trace.toml"


def main(argv=None) -> int:
    from twitchfit.fit.batch import run_batch
    from twitchfit.inputs.traces import write_trace_csv
    from twitchfit.model.features import twitch_features
    from twitchfit.model.parameters import PAPER_PARAMETERS as P
    from twitchfit.model.synthetic import synthetic_twitch

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=20, help="number of seeds (default 20)")
    parser.add_argument("--first-seed", type=int, default=1)
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args(argv)

    scale = 1.0 / twitch_features(**P.as_dict()).f_peak
    truth = {"k1": P.k1, "k2": P.k2, "k3": P.k3,
             "amplitude": 1.0 / twitch_features(P.k1, 1.0, P.k2, 1.0, P.k3, 1.0).f_peak}
    template = SPEC.read_text(encoding="utf-8")
    with tempfile.TemporaryDirectory() as work:
        work = Path(work)
        specs = []
        for seed in range(args.first_seed, args.first_seed + args.n):
            csv = work / f"trace_{seed}.csv"
            write_trace_csv(synthetic_twitch(scale=scale, noise_sd=0.01, seed=seed), csv)
            text = re.sub(r'^name = ".*"$', f'name = "coverage_{seed}"', template,
                          flags=re.MULTILINE)
            text = re.sub(r'^path = ".*"$', f'path = "{csv.name}"', text, flags=re.MULTILINE)
            spec = work / f"coverage_{seed}.toml"
            spec.write_text(text, encoding="utf-8")
            specs.append(spec)
        items = run_batch(specs, work / "results", jobs=args.jobs, progress=True)
        inside = {name: 0 for name in truth}
        n_ok = 0
        for item in items:
            if item.status == "failed":
                print(f"{item.spec_path}: {item.error}")
                continue
            summary = json.loads((Path(item.result_dir) / "summary.json").read_text())
            n_ok += 1
            marks = []
            for name, value in truth.items():
                stats = summary["posterior"]["parameters"][name]
                hit = stats["q05"] <= value <= stats["q95"]
                inside[name] += hit
                marks.append(f"{name} {'in ' if hit else 'OUT'}")
            print(f"{summary['name']}: {summary['status']}; " + ", ".join(marks))
    print(f"\ncoverage of the 90 % intervals over {n_ok} realisations:")
    for name, count in inside.items():
        print(f"  {name:10s} {count}/{n_ok} = {count / max(n_ok, 1):.0%}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
