"""Write a fit spec for each row of the paper's Table 1 and each model that reaches it
(fits/models/table1_<id>_<model>.toml).

Run from the repository root: ``python fits/make_table1_model_specs.py``. The specs are committed;
this script documents how they were made and re-makes them identically. They live in
``fits/models/`` so that ``twitchfit fit fits/*.toml`` (the cascade's Table 1 fits) keeps its
running time; fit them with ``twitchfit fit fits/models/*.toml --jobs 2``.

Which models: ``raikova`` (every row is reachable, by one power m), the shortest ``chain_n`` that
reaches the row without latency (``fits/model_reach.py``), and ``two_component`` where the
cascade reaches the row with its class's latency, and the two nonlinear models, ``cooperative``
and ``ding2003``, where the row's ratio (with a latency from 0 to the class's largest) lies in
their cone of reachable ratios. ``fuglevand`` reaches one ratio only and none of the rows lies on
it, so it gets none.

Priors as in ``fits/make_table1_specs.py`` (:mod:`twitchfit.inputs.literature_priors`), from the
model: the shape parameters log-normal with the class's sigma(log) around the model's reference
shape at the class's typical cascade t_c
(:meth:`~twitchfit.model.base.TwitchModel.reference_values`; rates within 1e-4..50 1/ms, other
shape parameters within a factor 100 of their median), but a shape parameter that is not a time
scale (the cooperative model's Hill coefficient, Ding's km) with the model's own spread and bounds
(:attr:`~twitchfit.model.base.TwitchModel.dimensionless_priors`), the latency ``onset`` with the
class's truncated-normal prior capped at t_c / 3, the force scale fixed at the value whose twitch
peaks at 1 (the times do not depend on it), the model's order constraint (for Ding's model ``tau1
>= tau_c``, :data:`TABLE1_ORDER`). The sampler settings are the cascade's but for ``max_steps``
(:data:`MAX_STEPS`): the chain of eight stages (nine varied parameters, two of their combinations
fixed by the times) and two_component on the slowest row need autocorrelation times of 420-540
steps, so 20000 steps are 37-47 of them where the convergence rule asks 50; fits that converge
earlier stop there, unchanged.
"""
from __future__ import annotations

from pathlib import Path

from make_table1_specs import STAGES, _number, _wrapped

from twitchfit.inputs.literature import load_literature
from twitchfit.inputs.literature_priors import RATE_MAX, RATE_MIN, literature_priors
from twitchfit.inputs.prior_classes import load_prior_classes
from twitchfit.model.registry import get_model

HERE = Path(__file__).resolve().parent
FOLDER = HERE / "models"
#: Factor within which a shape parameter that is not a rate is bounded around its median.
SHAPE_RANGE = 100.0
#: Order constraints beyond the models' own (``default_order``, which removes exact label
#: symmetries). Ding's model: two twitch times leave two modes, tau1 above
#: tau_c and below it (the rise follows the faster of the two, the relaxation the slower); without
#: the order the rat EDL row's chain put 31 % of its draws at tau1 / tau_c 0.1-0.4 and the rest at
#: 9-19, and crawled (28 ms a step of 32 walkers: tau1 far below tau_c makes the force stage stiff).
#: With ``tau1 >= tau_c``, the published twitch's side (50.957 against 20 ms), it converged in 12000
#: steps, tau 67.
TABLE1_ORDER = {"ding2003": ("tau1", "tau_c")}
#: The most steps sampled (the cascade's specs: 20000; see the module docstring).
MAX_STEPS = 40000
#: The [least_squares] and [mcmc] sections of every spec.
MODEL_STAGES = STAGES.replace("max_steps = 20000", f"max_steps = {MAX_STEPS}")


def models_for(row, classes=None) -> list[str]:
    """The models that get a spec for ``row`` (see the module docstring)."""
    from model_reach import NONLINEAR, cone_reaches, shortest_chain

    t_c, t_half = float(row["t_c_ms"]), float(row["t_half_ms"])
    names = ["raikova"]
    chain = shortest_chain(t_c, t_half)
    if chain != "none":
        names.append(chain)
    latency = literature_priors(row, classes).onset_max_ms
    if get_model("two_component").reachability(t_c - latency, t_half).feasible:
        names.append("two_component")
    names.extend(name for name in NONLINEAR if cone_reaches(name, t_c, t_half, latency))
    return names


def spec_text(row, model_name: str, classes=None) -> str:
    """The TOML text of the spec for one literature row and model."""
    model = get_model(model_name)
    priors = literature_priors(row, classes, model=model)
    prior_class = priors.prior_class
    medians = priors.rate_medians
    sigma = priors.rate_sigma
    onset_max = priors.onset_max_ms
    name = f"table1_{row['id']}_{model_name}"
    reach = model.reachability(float(row["t_c_ms"]), float(row["t_half_ms"]))
    own = "".join(f" ({parameter} {spread:g}: not a time scale)"
                  for parameter, (spread, _, _) in model.dimensionless_priors.items())
    description = _wrapped(
        f"Table 1 row {row['id']} fitted with the {model.short_title} ({model_name}): t_c "
        f"{row['t_c_ms']:g} ms, t_half {row['t_half_ms']:g} ms, t_half/t_c = {row['ratio']:.4f}; "
        f"{reach.description}. Prior class {prior_class.name} ({prior_class.description}); "
        f"shape parameters log-normal, sigma(log) {sigma:g}{own}, around "
        f"{model.reference_words} to "
        f"the class's typical cascade t_c {prior_class.typical_cascade_t_c_ms:.4g} ms; onset "
        f"truncated normal {priors.onset_mu_ms:g} +- {priors.onset_sigma_ms:g} ms on [0, "
        f"{onset_max:.4g}]; the force scale fixed (times do not depend on it). Made by "
        "fits/make_table1_model_specs.py.")
    shape = ""
    for parameter, value in medians.items():
        unit = model.info(parameter).unit
        low, high = ((RATE_MIN, RATE_MAX) if unit == "1/ms"
                     else (value / SHAPE_RANGE, value * SHAPE_RANGE))
        spread = sigma
        if parameter in model.dimensionless_priors:
            spread, low, high = model.dimensionless_priors[parameter]
        shape += (f"\n[parameters.{parameter}]\nvalue = {_number(value)}\nmin = {_number(low)}\n"
                  f"max = {_number(high)}\nprior = {{ dist = \"lognormal\", median = "
                  f"{_number(value)}, sigma = {spread:g} }}\n")
    gains = "".join(f"\n[parameters.{parameter}]\nvalue = {_number(value)}\nvary = false\n"
                    for parameter, value in model.gain_for_peak(medians, 1.0).items())
    spreads = "".join(f"{quantity}_sd = {_number(sd)}\n"
                      for quantity, sd in priors.assumed_sd.items())
    order = TABLE1_ORDER.get(model_name, model.default_order)
    constraints = ("" if len(order) < 2 else "\n[constraints]\norder = ["
                   + ", ".join(f'"{item}"' for item in order) + "]\n")
    return f'''# Made by fits/make_table1_model_specs.py; edit that, not this file.
name = "{name}"
title = "{row['muscle']}, {row['species']} (Table 1), {model.short_title}"
model = "{model_name}"
description = """
{description}
"""

[condition]
muscle = "{row['muscle']}"
species = "{row['species']}"
temperature_c = {float(row['temp_mid_c']):g}
literature = "{row['id']}"

[[targets]]
kind = "features"
literature = "{row['id']}"
{spreads}{shape}
[parameters.onset]
value = {_number(priors.onset_start_ms)}
min = 0.0
max = {_number(onset_max)}
prior = {{ dist = "truncnormal", mu = {priors.onset_mu_ms:g}, sigma = \
{priors.onset_sigma_ms:g}, lower = 0.0, upper = {_number(onset_max)} }}
{gains}{constraints}
{MODEL_STAGES}'''


def specs(classes=None) -> dict[str, str]:
    """Every spec's file name and text."""
    classes = classes or load_prior_classes()
    out = {}
    for _, row in load_literature().iterrows():
        for model_name in models_for(row, classes):
            out[f"table1_{row['id']}_{model_name}.toml"] = spec_text(row, model_name, classes)
    return out


def main() -> None:
    FOLDER.mkdir(exist_ok=True)
    for file_name, text in specs().items():
        path = FOLDER / file_name
        path.write_text(text, encoding="utf-8")
        print(f"wrote {path.relative_to(HERE.parent)}")


if __name__ == "__main__":
    main()
