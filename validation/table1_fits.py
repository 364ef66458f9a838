"""Fit every Table 1 spec (fits/table1_*.toml) and print a Markdown table of the outcomes.

Run from the repository root: ``python validation/table1_fits.py``; ``--models`` fits the other
models' Table 1 specs (``fits/models/*.toml``, :mod:`validation.table1_models` gathers them into
the README's table), ``--all`` both, ``--csv FILE`` also writes one line per fit. For each fit: its
model, wall time, steps sampled, largest autocorrelation time and mean
acceptance fraction, its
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


def model_specs() -> list[str]:
    """The other models' Table 1 specs (fits/models/), in file-name order."""
    return sorted((ROOT / "fits" / "models").glob("table1_*.toml"))


def row_outcome(result, table, classes) -> dict:
    """What the table shows of one fit: class, status, targets, predictive quantiles, failures."""
    spec = result.spec
    (target,) = spec.targets
    row = get_literature_row(target.literature, table)
    out = {"row": row["id"], "model": spec.model, "class": class_for_row(row, classes).name,
           "status": result.status,
           "failed": [f"{c.name} {c.subject.split('.')[-1]}" for c in result.checks
                      if not c.passed]}
    posterior = result.posterior
    out["steps"] = "" if posterior is None else int(posterior.n_steps)
    out["tau_max"] = "" if posterior is None else round(float(np.max(posterior.tau)), 1)
    out["acceptance"] = ("" if posterior is None
                         else round(float(np.mean(posterior.acceptance_fraction)), 3))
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
    lines = ["| row | model | class | status | t_c target (ms) | t_c predictive | "
             "t_half target (ms) | t_half predictive | failed checks |",
             "|---|---|---|---|---|---|---|---|---|"]
    for item in outcomes:
        (t_c, t_c_sd), (t_half, t_half_sd) = item["t_c"], item["t_half"]
        lines.append(f"| {item['row']} | {item['model']} | {item['class']} | {item['status']} | "
                     f"{t_c:g} +- "
                     f"{t_c_sd:.3g} | {_cell(item, 't_c')} | {t_half:g} +- {t_half_sd:.3g} | "
                     f"{_cell(item, 't_half')} | {', '.join(item['failed']) or '-'} |")
    return "\n".join(lines)


#: The columns of ``--csv``, one line per fit.
CSV_COLUMNS = ("row", "model", "class", "status", "seconds", "steps", "tau_max", "acceptance",
               "t_c", "t_c_sd", "t_c_low",
               "t_c_median", "t_c_high", "t_c_inside", "t_half", "t_half_sd", "t_half_low",
               "t_half_median", "t_half_high", "t_half_inside", "failed")


def csv_record(outcome) -> dict:
    """One line of ``--csv``: the outcome with each quantity's target, spread and predictive 5 %,
    50 % and 95 % quantiles in separate columns (empty where no posterior was sampled)."""
    record = {key: outcome[key] for key in ("row", "model", "class", "status", "steps",
                                            "tau_max", "acceptance")}
    record["seconds"] = round(outcome["seconds"], 2)
    for quantity in QUANTITIES:
        record[quantity], record[f"{quantity}_sd"] = outcome[quantity]
        quantiles = outcome[f"{quantity}_predictive"]
        for name, value in zip(("low", "median", "high"), quantiles if quantiles is not None
                               else ("",) * 3):
            record[f"{quantity}_{name}"] = value if value == "" else round(float(value), 4)
        record[f"{quantity}_inside"] = outcome.get(f"{quantity}_inside", "")
    record["failed"] = "; ".join(outcome["failed"])
    return record


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("specs", nargs="*", type=Path, help="specs to fit (default: every "
                        "fits/table1_*.toml)")
    which = parser.add_mutually_exclusive_group()
    which.add_argument("--models", action="store_true", help="fit fits/models/*.toml instead")
    which.add_argument("--all", action="store_true", help="fit both")
    parser.add_argument("--csv", type=Path, help="also write one line per fit to this CSV")
    args = parser.parse_args(argv)
    paths = args.specs or ((table1_specs() if not args.models else [])
                           + (model_specs() if args.models or args.all else []))
    table, classes = load_literature(), load_prior_classes()
    outcomes, start = [], time.perf_counter()
    for path in paths:
        began = time.perf_counter()
        outcomes.append(row_outcome(run_fit(path, progress=False), table, classes))
        outcomes[-1]["seconds"] = time.perf_counter() - began
        print(f"{path.stem}: {outcomes[-1]['status']} ({outcomes[-1]['seconds']:.1f} s)",
              file=sys.stderr)
    elapsed = time.perf_counter() - start
    if args.csv:
        import pandas as pd

        frame = pd.DataFrame([csv_record(outcome) for outcome in outcomes], columns=CSV_COLUMNS)
        args.csv.parent.mkdir(parents=True, exist_ok=True)
        frame.to_csv(args.csv, index=False)
    print(markdown(outcomes))
    counts = {status: sum(o["status"] == status for o in outcomes)
              for status in ("ok", "check", "not_converged", "infeasible")}
    print(f"\n{len(outcomes)} fits in {elapsed:.0f} s, one after the other: "
          + ", ".join(f"{n} {status}" for status, n in counts.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
