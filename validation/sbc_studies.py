"""Simulation-based calibration of two shipped specs (a long run, not a test; CI runs a small N).

Usage (from the repository root)::

    python validation/sbc_studies.py --n 200 --jobs 2

Runs ``twitchfit validate sbc`` for the paper's twitch from its times (fits/frog_tibialis_10C.toml)
and for the synthetic trace (fits/frog_tibialis_10C_trace.toml): truths drawn from each spec's
prior, data simulated from the spec's noise model, every replicate fitted with the full pipeline.
Writes the study folders to ``validation/sbc_results/<spec>/`` (sbc.json, sbc_ranks.png,
report.html), copies the rank histograms to ``docs/sbc_<spec>.png`` and prints a Markdown table for
the README with the wall time. The model family's trace specs
(``validation/sbc_trace_<model>.toml``) are run by ``validation/sbc_model_family.py``.
"""
from __future__ import annotations

import argparse
import shutil
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SPECS = ("frog_tibialis_10C", "frog_tibialis_10C_trace")


def _percent(entry: dict, mass: str) -> str:
    coverage = entry["coverage"][mass]
    return f"{100 * coverage['observed']:.1f} % (p {coverage['p_value']:.2f})"


def main(argv=None) -> int:
    from twitchfit.fit.calibration import run_study, sbc_summary, write_study

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=200, help="replicates per spec (200)")
    parser.add_argument("--jobs", type=int, default=2, help="worker processes (2)")
    parser.add_argument("--seed", type=int, default=1, help="study seed (1)")
    parser.add_argument("--out", type=Path, default=ROOT / "validation" / "sbc_results")
    parser.add_argument("--specs", nargs="+", default=list(SPECS), help="spec names in fits/")
    args = parser.parse_args(argv)

    rows = []
    for name in args.specs:
        spec = ROOT / "fits" / f"{name}.toml"
        start = time.perf_counter()
        replicates = run_study(spec, args.n, args.seed, jobs=args.jobs)
        summary = sbc_summary(replicates, spec.relative_to(ROOT), args.seed)
        folder = write_study(summary, args.out / name)
        seconds = time.perf_counter() - start
        shutil.copyfile(folder / "sbc_ranks.png", ROOT / "docs" / f"sbc_{name}.png")
        statuses = ", ".join(f"{n} {status}" for status, n in sorted(summary["statuses"].items()))
        print(f"\n{name}: N = {args.n}, seed {args.seed}, {seconds / 60:.1f} min with {args.jobs} "
              f"jobs; {statuses}; Bonferroni p {summary['uniformity']['bonferroni_p_value']:.3g}")
        for parameter, entry in summary["parameters"].items():
            histogram = entry["histogram"]
            rows.append(f"| {name} | {parameter} | {histogram['chi_square']:.1f} | "
                        f"{histogram['p_value']:.2f} | {_percent(entry, '50')} | "
                        f"{_percent(entry, '90')} |")
    print("\n| spec | parameter | chi-square (9 dof) | p | 50 % coverage | 90 % coverage |")
    print("|---|---|---|---|---|---|")
    print("\n".join(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
