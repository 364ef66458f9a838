"""Fit every Table 1 spec (fits/table1_*.toml) and print a Markdown table of the outcomes.

Run from the repository root: ``python validation/table1_fits.py``. For each row: its
prior class (``data/table1_prior_classes.csv``), the fit's status, the target t_c and t_half with
their spreads, the posterior predictive median and 90 % interval of each (posterior draws of the
fitted twitch plus Gaussian noise of the target's spread, the distribution the pipeline's
posterior predictive check uses; quantiles computed exactly by
:func:`twitchfit.fit.predictive.predictive_quantiles`), whether the predictive median lies within
one target spread of the target, and the checks that failed. Rows outside the model's reach end
``infeasible``; where they are within 2 spreads of it, the posterior is still sampled and shown.
The fits are those of ``twitchfit fit fits/table1_*.toml`` (same specs, same seeds), run one after
the other in this process (as ``--jobs 1``).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from twitchfit.fit.pipeline import run_fit
from twitchfit.fit.predictive import predictive_quantiles
from twitchfit.inputs.literature import get_literature_row, load_literature
from twitchfit.inputs.prior_classes import class_for_row, load_prior_classes

ROOT = Path(__file__).resolve().parents[1]
QUANTITIES = ("t_c", "t_half")


def table1_specs() -> list[Path]:
    """The Table 1 specs, in file-name order."""
    return sorted((ROOT / "fits").glob("table1_*.toml"))


def row_outcome(result, table, classes) -> dict:
    """What the table shows of one fit: class, status, targets, predictive quantiles, failures."""
    spec = result.spec
    (target,) = spec.targets
    row = get_literature_row(target.literature, table)
    out = {"row": row["id"], "class": class_for_row(row, classes).name, "status": result.status,
           "failed": [f"{c.name} {c.subject.split('.')[-1]}" for c in result.checks
                      if not c.passed]}
    for quantity in QUANTITIES:
        value = getattr(target, quantity)
        spread = getattr(target, f"{quantity}_sd")
        out[quantity] = (value, spread)
        if result.posterior is None:
            out[f"{quantity}_predictive"] = None
            continue
        draws = np.asarray(result.posterior.derived[quantity])
        quantiles = predictive_quantiles(draws, spread)
        out[f"{quantity}_predictive"] = quantiles
        out[f"{quantity}_inside"] = bool(abs(quantiles[1] - value) <= spread)
    return out


def _cell(outcome, quantity) -> str:
    quantiles = outcome[f"{quantity}_predictive"]
    if quantiles is None:
        return "(no posterior)"
    mark = "" if outcome[f"{quantity}_inside"] else " (off)"
    return f"{quantiles[1]:.1f} [{quantiles[0]:.1f}, {quantiles[2]:.1f}]{mark}"


def markdown(outcomes) -> str:
    """The Markdown table of the outcomes."""
    lines = ["| row | class | status | t_c target (ms) | t_c predictive | t_half target (ms) | "
             "t_half predictive | failed checks |", "|---|---|---|---|---|---|---|---|"]
    for item in outcomes:
        (t_c, t_c_sd), (t_half, t_half_sd) = item["t_c"], item["t_half"]
        lines.append(f"| {item['row']} | {item['class']} | {item['status']} | {t_c:g} +- "
                     f"{t_c_sd:.3g} | {_cell(item, 't_c')} | {t_half:g} +- {t_half_sd:.3g} | "
                     f"{_cell(item, 't_half')} | {', '.join(item['failed']) or '-'} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("specs", nargs="*", type=Path, help="specs to fit (default: every "
                        "fits/table1_*.toml)")
    args = parser.parse_args(argv)
    paths = args.specs or table1_specs()
    table, classes = load_literature(), load_prior_classes()
    outcomes, start = [], time.perf_counter()
    for path in paths:
        began = time.perf_counter()
        outcomes.append(row_outcome(run_fit(path, progress=False), table, classes))
        print(f"{path.stem}: {outcomes[-1]['status']} ({time.perf_counter() - began:.1f} s)",
              file=sys.stderr)
    elapsed = time.perf_counter() - start
    print(markdown(outcomes))
    counts = {status: sum(o["status"] == status for o in outcomes)
              for status in ("ok", "check", "not_converged", "infeasible")}
    print(f"\n{len(outcomes)} fits in {elapsed:.0f} s, one after the other: "
          + ", ".join(f"{n} {status}" for status, n in counts.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
