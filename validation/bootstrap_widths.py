"""Posterior 90 % intervals (white and AR(1) noise) against the block bootstrap: a run, not a test.

Usage (from the repository root)::

    python validation/bootstrap_widths.py --n 200 --jobs 1 [--out DIR]

The shipped trace with AR(1) noise (fits/frog_tibialis_10C_trace_ar1.toml: the paper's twitch at
2 kHz, AR(1) noise with coefficient 0.9 per sample) is fitted twice with ``twitchfit validate
bootstrap``: once with its noise model forced to white (a temporary copy of the spec with
``noise = "white"``) and once as shipped (``auto``, which chooses AR(1)). Each run fits the spec
(least squares and posterior) and then refits ``--n`` circular block bootstrap replicates of its
least-squares residuals. Printed: a Markdown table of the 90 % widths of k1, k2, k3, t_c, t_half,
f_peak for the white posterior, the AR(1) posterior and the bootstrap of each fit, the ratio of
each fit's bootstrap width to its posterior width, and whether each interval holds the true value
(the AR(1) fit's bootstrap interval in the last column).
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "fits" / "frog_tibialis_10C_trace_ar1.toml"
QUANTITIES = ("k1", "k2", "k3", "t_c", "t_half", "f_peak")


def _truth() -> dict:
    """The values that made the trace (the paper's twitch, peak normalised to 1.0)."""
    from twitchfit.model.features import twitch_features
    from twitchfit.model.parameters import PAPER_PARAMETERS as P

    features = twitch_features(**P.as_dict())
    return {"k1": P.k1, "k2": P.k2, "k3": P.k3, "t_c": features.t_c,
            "t_half": features.t_half, "f_peak": 1.0}


def _white_copy(folder: Path) -> Path:
    text = SPEC.read_text(encoding="utf-8")
    for old, new in (('"../data/', f'"{ROOT / "data"}/'), ('noise = "auto"', 'noise = "white"'),
                     ('name = "frog_tibialis_10C_trace_ar1"',
                      'name = "frog_tibialis_10C_trace_ar1_white"')):
        if old not in text:
            raise SystemExit(f"{SPEC}: expected {old!r} in the spec")
        text = text.replace(old, new)
    path = folder / "frog_tibialis_10C_trace_ar1_white.toml"
    path.write_text(text, encoding="utf-8")
    return path


def _run(spec: Path, out: Path, args) -> dict:
    from twitchfit.cli.main import main

    argv = ["validate", "bootstrap", str(spec), "--out", str(out), "--n", str(args.n),
            "--seed", str(args.seed), "--jobs", str(args.jobs), "--no-progress"]
    if main(argv) != 0:
        raise SystemExit(f"twitchfit {' '.join(argv)} failed")
    name = spec.stem
    return json.loads((out / name / "bootstrap.json").read_text(encoding="utf-8"))


def _inside(interval, value) -> str:
    return "yes" if interval["q05"] <= value <= interval["q95"] else "no"


def table(white: dict, ar1: dict, truth: dict) -> str:
    """The Markdown table of the widths, their ratios and whether each interval holds the truth."""
    lines = ["| quantity | truth | white posterior | AR(1) posterior | bootstrap (white fit) | "
             "bootstrap (AR(1) fit) | white: bootstrap / posterior | "
             "AR(1): bootstrap / posterior | truth inside (white, AR(1), bootstrap) |",
             "|---" * 9 + "|"]
    for name in QUANTITIES:
        w, a = white["quantities"][name], ar1["quantities"][name]
        inside = ", ".join(_inside(entry, truth[name])
                           for entry in (w["posterior"], a["posterior"], a["bootstrap"]))
        lines.append(f"| {name} | {truth[name]:.4g} | {w['posterior_width_90']:.3g} | "
                     f"{a['posterior_width_90']:.3g} | {w['bootstrap_width_90']:.3g} | "
                     f"{a['bootstrap_width_90']:.3g} | "
                     f"{w['width_ratio']:.2f} | {a['width_ratio']:.2f} | {inside} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=200, help="bootstrap replicates (200)")
    parser.add_argument("--seed", type=int, default=1, help="bootstrap seed (1)")
    parser.add_argument("--jobs", type=int, default=1, help="worker processes (1)")
    parser.add_argument("--out", type=Path, default=None,
                        help="keep the two bootstrap folders here (default: a temporary folder)")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as work:
        work = Path(work)
        out = args.out or work / "results"
        white = _run(_white_copy(work), out, args)
        ar1 = _run(SPEC, out, args)
    blocks = [(summary["fit"]["noise"][0]["model"], summary["block_length"]["targets"][0])
              for summary in (white, ar1)]
    print()
    print(f"{SPEC.name}, block bootstrap n = {args.n}, seed {args.seed}; status: white fit "
          f"{white['fit']['status']}, AR(1) fit {ar1['fit']['status']}; failed refits "
          f"{white['n_failed']} and {ar1['n_failed']}")
    for model, block in blocks:
        print(f"block length ({model} fit): {block['samples']} samples = {block['ms']:.4g} ms "
              f"({block['chosen_by']})")
    print()
    print(table(white, ar1, _truth()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
