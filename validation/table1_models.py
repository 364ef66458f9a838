"""Which model reaches which row of the paper's Table 1, fitted: the README's table.

Run from the repository root, after the fits (``nice -n 10`` on a shared machine)::

    python validation/table1_fits.py --all --csv validation/table1_models_results/fits.csv
    python validation/table1_models.py

The first command fits every Table 1 spec, the cascade's (``fits/table1_*.toml``) and the other
models' (``fits/models/*.toml``, made by ``fits/make_table1_model_specs.py``), one after the other,
and writes one line per fit; this script reads that file and writes
``validation/table1_models_results/table.md`` (and prints it): one line per row, one column per
model (the cascade ``biomimetic``, the row's shortest reaching ``chain_n``, ``two_component``,
``raikova``, ``fuglevand``, ``cooperative``, ``ding2003``), each cell the fit's status, ``not
reachable`` where the model cannot reach the row with the latency the row's prior class allows
(``fits/model_reach.py``; no spec is made; for Fuglevand's twitch the row's distance from its one
ratio in target spreads), and ", off" after ``ok`` where a posterior predictive median lies more
than one target spread from its target. A row is *reached* by a model whose fit ends ``ok`` with
both predictive medians within one spread of their targets; the best of those (the smallest
distance of the two medians from their targets, in spreads, summed in quadrature) has its
predictive t_c and t_half (median and 90 % interval) shown beside the targets. A row no model
reaches gets each model's reason.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "validation" / "table1_models_results"
#: The table's model columns, in order; ``chain`` stands for the row's shortest reaching chain.
COLUMNS = ("biomimetic", "chain", "two_component", "raikova", "fuglevand", "cooperative",
           "ding2003")


def _reach_rows() -> list[dict]:
    """``fits/model_reach.py``'s rows (which model can reach which row)."""
    sys.path.insert(0, str(ROOT / "fits"))
    try:
        from model_reach import rows
    finally:
        sys.path.remove(str(ROOT / "fits"))
    return rows()


def _column(model: str) -> str:
    return "chain" if model.startswith("chain_") else model


def reached(fit) -> bool:
    """Whether a fit (one line of the fits CSV) reaches its row: ``ok`` and both predictive
    medians within one target spread."""
    return fit["status"] == "ok" and all(str(fit[f"{q}_inside"]) == "True"
                                         for q in ("t_c", "t_half"))


def distance(fit) -> float:
    """The two predictive medians' distance from their targets, in target spreads, in
    quadrature."""
    return math.hypot(*((fit[f"{q}_median"] - fit[q]) / fit[f"{q}_sd"] for q in ("t_c", "t_half")))


def cell(fit) -> str:
    """One model's cell: its status, ", off" after an ``ok`` that does not reach the row."""
    if fit["status"] == "ok" and not reached(fit):
        return "ok, off"
    return str(fit["status"])


def _interval(fit, quantity) -> str:
    return (f"{fit[f'{quantity}_median']:.1f} [{fit[f'{quantity}_low']:.1f}, "
            f"{fit[f'{quantity}_high']:.1f}] vs {fit[quantity]:g} +- {fit[f'{quantity}_sd']:.3g}")


def _failure(model: str, fit, reach: dict) -> str:
    """Why one model does not reach the row."""
    if fit is None:
        if model == "fuglevand":
            return f"fuglevand {reach['fuglevand_sd']:.1f} spreads off its ratio 1.678"
        if model in ("biomimetic", "two_component"):
            return f"{model}: ratio {reach['ratio']:.3f} < 1.078 even with the class's latency"
        if model in ("cooperative", "ding2003"):
            return f"{model}: ratio {reach['ratio']:.3f} outside its cone of ratios"
        return f"{model}: not reachable"
    if fit["status"] == "ok":
        off = [q for q in ("t_c", "t_half") if str(fit[f"{q}_inside"]) != "True"]
        return f"{fit['model']}: ok but {' and '.join(off)} off"
    failed = fit["failed"] if isinstance(fit["failed"], str) and fit["failed"] else "-"
    return f"{fit['model']}: {fit['status']} ({failed})"


def table(fits: pd.DataFrame) -> str:
    """The Markdown table (see the module docstring)."""
    lines = ["| Table 1 row | ratio | " + " | ".join(
        "shortest chain" if c == "chain" else c for c in COLUMNS)
             + " | reached by | best: t_c predictive vs target (ms) | t_half predictive vs "
               "target (ms) |", "|---" * (len(COLUMNS) + 5) + "|"]
    for reach in _reach_rows():
        row_fits = {_column(fit["model"]): fit for _, fit in fits[fits["row"] == reach["id"]]
                    .iterrows()}
        cells = []
        for column in COLUMNS:
            fit = row_fits.get(column)
            if fit is None:
                name = reach["chain"] if column == "chain" else column
                cells.append(f"{name}: not reachable" if column == "chain" else
                             f"not reachable ({reach['fuglevand_sd']:.1f} sd off)"
                             if column == "fuglevand" else "not reachable")
            else:
                prefix = f"{fit['model']}: " if column == "chain" else ""
                cells.append(prefix + cell(fit))
        reaching = [fit for fit in row_fits.values() if reached(fit)]
        if reaching:
            best = min(reaching, key=distance)
            by = ", ".join(fit["model"] for fit in reaching)
            tail = f"{by} | {best['model']}: {_interval(best, 't_c')} | {_interval(best, 't_half')}"
        else:
            reasons = "; ".join(_failure(column, row_fits.get(column), reach)
                                for column in COLUMNS)
            tail = f"none: {reasons} | - | -"
        lines.append(f"| {reach['id']} | {reach['ratio']:.3f} | " + " | ".join(cells)
                     + f" | {tail} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fits", type=Path, default=RESULTS / "fits.csv",
                        help="the fits CSV (validation/table1_fits.py --all --csv FILE)")
    parser.add_argument("--out", type=Path, default=RESULTS / "table.md")
    args = parser.parse_args(argv)
    text = table(pd.read_csv(args.fits))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text + "\n", encoding="utf-8")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
