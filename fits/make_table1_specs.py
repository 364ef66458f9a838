"""Write one fit spec per row of the paper's Table 1 (fits/table1_<id>.toml).

Run from the repository root: ``python fits/make_table1_specs.py``. The specs are plain TOML and are
committed; this script only documents how they were made and re-makes them identically.

What each spec assumes (written into its description):

- Targets: the row's t_c and t_half with their reported spreads. Where the paper gives no spread, 10
  % of the value is assumed, and the spec says so.
- Priors: those of the row's species/temperature class (``data/table1_prior_classes.csv``, read by
  ``twitchfit.inputs.prior_classes``; each class cites its sources). Class-level literature values
  only, never the row's own times: the class's range of contraction times sets its typical t_c (the
  geometric middle); the rate medians are the paper's rates scaled so that the cascade's exact t_c
  is that typical t_c less the latency's prior mean (``twitchfit.model.scaled``); k1, k2, k3 are
  log-normal with the class's sigma(log). The electromechanical latency ``onset`` varies with the
  class's truncated-normal prior on [0, max], the max capped at a third of the row's t_c (the
  README's limit of a plausible latency), so the reachability check allows exactly that much
  latency and no row outside the model's reach is hidden.
- Peak force is not fitted (Table 1 gives it in incomparable units), so k1_star, k2_star and p0 are
  fixed at the paper's values; the times do not depend on them.
"""
from __future__ import annotations

from pathlib import Path

from twitchfit.inputs.literature import load_literature
from twitchfit.inputs.literature_priors import (
    ASSUMED_RELATIVE_SPREAD,
    RATE_MAX,
    RATE_MIN,
    literature_priors,
)
from twitchfit.inputs.prior_classes import load_prior_classes
from twitchfit.model.parameters import PAPER_PARAMETERS

#: The [least_squares] and [mcmc] sections of every Table 1 spec.
STAGES = """[least_squares]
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
"""


def _number(value: float) -> str:
    return f"{value:.6g}"


def _wrapped(text: str, width: int = 99) -> str:
    """``text`` broken into lines of at most ``width`` characters."""
    lines, line = [], ""
    for word in text.split():
        if line and len(line) + 1 + len(word) > width:
            lines.append(line)
            line = word
        else:
            line = f"{line} {word}" if line else word
    return "\n".join(lines + [line])


def spec_text(row, classes=None) -> str:
    """The TOML text of the spec for one literature row."""
    priors = literature_priors(row, classes)
    prior_class = priors.prior_class
    rates = priors.rate_medians
    sigma = priors.rate_sigma
    onset_max = priors.onset_max_ms
    onset_mu, onset_sigma = priors.onset_mu_ms, priors.onset_sigma_ms
    temperature = float(row["temp_mid_c"])
    spreads = []
    lines_sd = []
    for quantity, sd in priors.assumed_sd.items():
        spreads.append(f"{quantity} assumed {ASSUMED_RELATIVE_SPREAD:.0%} (none reported)")
        lines_sd.append(f"{quantity}_sd = {_number(sd)}")
    spread_text = "Spreads: " + ("; ".join(spreads) if spreads else "as reported in Table 1")
    reach = "reachable" if bool(row["feasible"]) else "NOT reachable"
    latency = float(row["latency_needed_ms"])
    latency_text = ("no latency needed" if latency == 0.0 else
                    f"it needs a latency of {latency:.3g} ms, "
                    + ("which the onset prior allows" if latency <= onset_max else
                       "more than the onset prior allows"))
    name = f"table1_{row['id']}"
    low, high = float(row["temp_min_c"]), float(row["temp_max_c"])
    temperatures = f"{low:g}" if low == high else f"{low:g}-{high:g}"
    title = f"{row['muscle']}, {row['species']}, {temperatures} °C (Table 1)"
    cap = (f"capped at t_c/3 = {onset_max:.4g} ms" if onset_max < prior_class.onset_max_ms
           else f"max {onset_max:g} ms")
    description = _wrapped(
        f"Table 1 row {row['id']} (source [{int(row['source_number'])}]): t_c {row['t_c_ms']:g} "
        f"ms, t_half {row['t_half_ms']:g} ms, t_half/t_c = {row['ratio']:.4f}: {reach} by the "
        f"linear cascade (minimum 1.0780); {latency_text}. {spread_text}. "
        f"Prior class {prior_class.name} ({prior_class.description}; data/"
        f"table1_prior_classes.csv): contraction times {prior_class.t_c_low_ms:g}-"
        f"{prior_class.t_c_high_ms:g} ms, typical {prior_class.typical_t_c_ms:.4g} ms. "
        f"k1, k2, k3 log-normal, sigma(log) {sigma:g}, medians the paper's rates scaled to a "
        f"cascade t_c of {prior_class.typical_cascade_t_c_ms:.4g} ms; onset truncated normal "
        f"{onset_mu:g} +- {onset_sigma:g} ms on [0, {onset_max:.4g}] ({cap}). "
        f"Sources: {prior_class.sources}. Reasoning: {prior_class.reasoning} "
        "Peak force not fitted; k1_star, k2_star, p0 fixed at the paper's values (times do not "
        "depend on them).")
    rate_sections = "".join(f'''
[parameters.{rate}]
value = {_number(value)}
min = {RATE_MIN}
max = {RATE_MAX}
prior = {{ dist = "lognormal", median = {_number(value)}, sigma = {sigma:g} }}
''' for rate, value in rates.items())
    text = f'''# Made by fits/make_table1_specs.py from data/literature_table1.csv and \
data/table1_prior_classes.csv; edit those, not this file.
name = "{name}"
title = "{title}"
model = "biomimetic"
description = """
{description}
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
{rate_sections}
[parameters.onset]
value = {_number(priors.onset_start_ms)}
min = 0.0
max = {_number(onset_max)}
prior = {{ dist = "truncnormal", mu = {onset_mu:g}, sigma = {onset_sigma:g}, lower = 0.0, \
upper = {_number(onset_max)} }}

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

{STAGES}'''
    return text.replace("\n\n\n", "\n\n")


def main() -> None:
    here = Path(__file__).resolve().parent
    classes = load_prior_classes()
    for _, row in load_literature().iterrows():
        path = here / f"table1_{row['id']}.toml"
        path.write_text(spec_text(row, classes), encoding="utf-8")
        print(f"wrote {path.relative_to(here.parent)}")


if __name__ == "__main__":
    main()
