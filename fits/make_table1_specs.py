"""Write one fit spec per row of the paper's Table 1 (fits/table1_<id>.toml).

Run from the repository root: ``python fits/make_table1_specs.py``. The specs are plain TOML and are
committed; this script only documents how they were made and re-makes them identically.

What each spec assumes (written into its description):

- Targets: the row's t_c and t_half with their reported spreads. Where the paper gives no spread, 10
  % of the value is assumed, and the spec says so.
- Priors: the paper's rates (frog anterior tibialis, 10 degrees C) scaled to the row's mid
  temperature with Q10 = 2.0 for every rate, k(T) = k(10 C) * 2.0 ** ((T - 10) / 10). Q10 = 2.0 is
  the seed paper's own figure (its Fig. 6, after Carlson & Wilkie 1974: cooling frog sartorius from
  10 to 0 C doubles the twitch time course) and the review value of Bennett (1985, J Exp Biol
  115:333; 2.0-2.5 in Bennett 1984, Am J Physiol 247:R217). Species and muscle differ from the frog,
  so k1 and k2 get a wide log-normal spread, sigma(log) = 0.7 (a factor of 2 at one sd); k3 a
  log-uniform prior over four decades, so that its posterior is the data's answer given the calcium
  kinetics.
- Peak force is not fitted (Table 1 gives it in incomparable units), so k1_star, k2_star and p0 are
  fixed at the paper's values; the times do not depend on them.
"""
from __future__ import annotations

import math
from pathlib import Path

from twitchfit.inputs.literature import load_literature
from twitchfit.model.parameters import PAPER_PARAMETERS

Q10 = 2.0
REFERENCE_TEMPERATURE_C = 10.0
PRIOR_SIGMA_LOG = 0.7
ASSUMED_RELATIVE_SPREAD = 0.10


def _number(value: float) -> str:
    return f"{value:.6g}"


def spec_text(row) -> str:
    """The TOML text of the spec for one literature row."""
    temperature = float(row["temp_mid_c"])
    factor = Q10 ** ((temperature - REFERENCE_TEMPERATURE_C) / 10.0)
    k1 = PAPER_PARAMETERS.k1 * factor
    k2 = PAPER_PARAMETERS.k2 * factor
    k3 = PAPER_PARAMETERS.k3 * factor
    spreads = []
    lines_sd = []
    for quantity in ("t_c", "t_half"):
        sd = row[f"{quantity}_sd_ms"]
        if sd is None or (isinstance(sd, float) and (math.isnan(sd) or sd <= 0)):
            sd = ASSUMED_RELATIVE_SPREAD * float(row[f"{quantity}_ms"])
            spreads.append(f"{quantity} spread assumed {ASSUMED_RELATIVE_SPREAD:.0%} (none "
                           "reported)")
            lines_sd.append(f"{quantity}_sd = {_number(sd)}")
    spread_text = "; ".join(spreads) if spreads else "spreads as reported in Table 1"
    reach = "reachable" if bool(row["feasible"]) else "NOT reachable"
    name = f"table1_{row['id']}"
    low, high = float(row["temp_min_c"]), float(row["temp_max_c"])
    temperatures = f"{low:g}" if low == high else f"{low:g}-{high:g}"
    title = f"{row['muscle']}, {row['species']}, {temperatures} °C (Table 1)"
    prior_k1 = f'{{ dist = "lognormal", median = {_number(k1)}, sigma = {PRIOR_SIGMA_LOG} }}'
    prior_k2 = f'{{ dist = "lognormal", median = {_number(k2)}, sigma = {PRIOR_SIGMA_LOG} }}'
    text = f'''# Made by fits/make_table1_specs.py from data/literature_table1.csv; edit that \
script, not this file.
name = "{name}"
title = "{title}"
model = "biomimetic"
description = """
Table 1 row {row['id']} (source [{int(row['source_number'])}]): t_c {row['t_c_ms']:g} ms, \
t_half {row['t_half_ms']:g} ms,
t_half/t_c = {row['ratio']:.4f}: {reach} by the linear cascade (minimum 1.0780). \
{spread_text}.
Priors: the paper's rates scaled from 10 to {temperature:g} °C with Q10 = {Q10} \
(seed paper Fig. 6; Bennett 1985),
factor {factor:.4g}; k1, k2 log-normal with sigma(log) {PRIOR_SIGMA_LOG}; k3 log-uniform \
1e-4..50 1/ms.
Peak force not fitted; k1_star, k2_star, p0 fixed at the paper's values \
(times do not depend on them).
"""

[condition]
muscle = "{row['muscle']}"
species = "{row['species']}"
temperature_c = {temperature:g}
literature = "{row['id']}"

[[targets]]
kind = "features"
literature = "{row['id']}"
{chr(10).join(lines_sd)}

[parameters.k1]
value = {_number(k1)}
min = 0.0001
max = 50.0
prior = {prior_k1}

[parameters.k2]
value = {_number(k2)}
min = 0.0001
max = 50.0
prior = {prior_k2}

[parameters.k3]
value = {_number(min(k3, 0.99 * k2))}
min = 0.0001
max = 50.0
prior = {{ dist = "loguniform", lower = 0.0001, upper = 50.0 }}

[parameters.k1_star]
value = {PAPER_PARAMETERS.k1_star}
vary = false

[parameters.k2_star]
value = {PAPER_PARAMETERS.k2_star}
vary = false

[parameters.p0]
value = {PAPER_PARAMETERS.p0}
vary = false

[constraints]
order = ["k1", "k2", "k3"]

[least_squares]
method = "least_squares"
n_starts = 8
seed = 1

[mcmc]
nwalkers = 32
max_steps = 20000
seed = 1234
min_tau_multiple = 50
tau_rtol = 0.01
check_every = 500
'''
    return text.replace("\n\n\n", "\n\n")


def main() -> None:
    here = Path(__file__).resolve().parent
    for _, row in load_literature().iterrows():
        path = here / f"table1_{row['id']}.toml"
        path.write_text(spec_text(row), encoding="utf-8")
        print(f"wrote {path.relative_to(here.parent)}")


if __name__ == "__main__":
    main()
