"""Leave-one-row-out check of the shipped temperature fit: a run, not a test.

Usage (from the repository root)::

    nice -n 10 python validation/leave_one_row_out.py [--spec SPEC] [--out DIR]

The spec is ``fits/frog_anterior_tibialis_temperature.toml`` unless given.

For each features target (a Table 1 row) of the spec, the spec is fitted without it (least squares
and a converged posterior, the spec's own settings), and the left-out row is predicted at its own
temperature from the others (:mod:`twitchfit.results.prediction`): the posterior predictive of the
row's measurement, i.e. each posterior draw's t_c and t_half plus Gaussian noise with the row's
reported spreads (seeded), widened by the draw's between-study ``heterogeneity`` where the spec
declares it (:mod:`twitchfit.fit.heterogeneity`). Printed: a Markdown table of each row's
values, the 90 % predictive interval and whether it covers the row; written:
``leave_one_row_out.json`` in ``--out``. With
``--in-sample RESULT_DIR`` (a result folder of the whole spec) the same table from the fit of every
row, without fitting.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "fits" / "frog_anterior_tibialis_temperature.toml"
SEED = 20261215


def _without(spec, index: int):
    """The spec without its target ``index`` (and that target's temperature)."""
    keep = [i for i in range(len(spec.targets)) if i != index]
    temperature = dataclasses.replace(
        spec.temperature,
        target_temperatures=tuple(spec.temperature.target_temperatures[i] for i in keep))
    return dataclasses.replace(spec, targets=tuple(spec.targets[i] for i in keep),
                               temperature=temperature, name=f"{spec.name}_without_{index}")


def _predicted_row(folder: Path, index: int, target, temperature_c: float, rng) -> dict:
    """The posterior predictive of one row's measurement from the fit in ``folder``."""
    from twitchfit.fit.heterogeneity import HETEROGENEITY, total_spreads
    from twitchfit.results.prediction import read_temperature_draws

    draws = read_temperature_draws(folder)
    with np.errstate(all="ignore"):
        features = draws.features(temperature_c)
    heterogeneity = draws.values.get(HETEROGENEITY)
    row = {"target": f"targets[{index}]", "literature": target.literature,
           "temperature_c": temperature_c}
    for name, value, spread in (("t_c", target.t_c, target.t_c_sd),
                                ("t_half", target.t_half, target.t_half_sd)):
        model = np.asarray(features[name], dtype=float)
        finite = np.isfinite(model)
        model = model[finite]
        if heterogeneity is not None:  # a row of another study: the between-study sd too
            h = np.broadcast_to(np.asarray(heterogeneity, dtype=float), finite.shape)[finite]
            noise = total_spreads([spread], model[:, None], h)[:, 0]
        else:
            noise = spread
        predictive = model + noise * rng.standard_normal(model.size)
        low, median, high = np.quantile(predictive, [0.05, 0.5, 0.95])
        row[name] = {"value": value, "sd": spread, "median": float(median),
                     "q05": float(low), "q95": float(high),
                     "covered": bool(low <= value <= high),
                     "z": float((value - np.mean(predictive)) / np.std(predictive))}
    return row


def leave_one_out(spec_path: Path, out: Path) -> list[dict]:
    from twitchfit.fit.pipeline import run_fit
    from twitchfit.inputs.spec import load_spec

    spec = load_spec(spec_path)
    rng = np.random.default_rng(SEED)
    rows = []
    for index, target in enumerate(spec.targets):
        result = run_fit(_without(spec, index), progress=False)
        row = _predicted_row(result.write(out), index, target,
                             spec.temperature.target_temperatures[index], rng)
        row.update(status=result.status,
                   converged=bool(result.posterior is not None and result.posterior.converged))
        rows.append(row)
    return rows


def in_sample(spec_path: Path, folder: Path) -> list[dict]:
    """Each row predicted by the fit of all rows (its result folder), for comparison."""
    from twitchfit.inputs.spec import load_spec

    spec = load_spec(spec_path)
    rng = np.random.default_rng(SEED)
    return [_predicted_row(folder, index, target, spec.temperature.target_temperatures[index], rng)
            for index, target in enumerate(spec.targets)]


def table(rows: list[dict], first: str = "left out") -> str:
    lines = [f"| {first} | T (°C) | t_c (ms) | predicted t_c, 90 % | covered | t_1/2 (ms) | "
             "predicted t_1/2, 90 % | covered |", "|---|---|---|---|---|---|---|---|"]
    for row in rows:
        cells = [row["literature"] or row["target"], f"{row['temperature_c']:g}"]
        for name in ("t_c", "t_half"):
            entry = row[name]
            cells += [f"{entry['value']:g} ± {entry['sd']:g}",
                      f"{entry['median']:.1f} [{entry['q05']:.1f}, {entry['q95']:.1f}]",
                      "yes" if entry["covered"] else f"no (z {entry['z']:+.1f})"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spec", type=Path, default=SPEC)
    parser.add_argument("--out", type=Path, default=None, help="folder for the fits and the JSON")
    parser.add_argument("--in-sample", type=Path, default=None, metavar="RESULT_DIR",
                        help="instead: predict every row from this fit of all rows (no fitting)")
    args = parser.parse_args()
    if args.in_sample is not None:
        print(table(in_sample(args.spec, args.in_sample), first="row (fitted)"))
        return
    with tempfile.TemporaryDirectory() as scratch:
        out = args.out or Path(scratch)
        rows = leave_one_out(args.spec, out)
        (out / "leave_one_row_out.json").write_text(json.dumps(rows, indent=2), encoding="utf-8")
    print(table(rows))


if __name__ == "__main__":
    main()
