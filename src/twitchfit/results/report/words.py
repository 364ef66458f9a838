"""What the report says in words: the statuses, and the meaning of each parameter and quantity.

Parameter names, meanings, units and display order come from the fit's model
(:func:`twitchfit.model.registry.get_model`) and the fit's own vocabulary
(:mod:`twitchfit.model.vocabulary`); nothing here names a model parameter. A summary of a model this
twitchfit does not know still renders, with the names found in the summary, in summary order.
"""
from __future__ import annotations

from ...model.vocabulary import FEATURE_MEANINGS, nuisance_info

#: The statuses a fit can have, with the words the report shows beside the badge.
STATUS_TEXT = {
    "ok": "The fit ran to completion: least squares, then a posterior sample that met the "
          "convergence rule.",
    "infeasible": "The targets lie outside what the model can produce. The least-squares result "
                  "below is the closest twitch the model can make; no posterior was sampled.",
    "infeasible_with_posterior": "The targets lie outside what the model can produce, but within "
                                 "the tolerance of their stated spreads. The least-squares result "
                                 "and the posterior below describe the closest twitches the model "
                                 "can make, not the reported values.",
    "check": "The fit ran to completion, but at least one check failed (listed first below): "
             "the answer may not mean what it seems to. Read the failed checks before using the "
             "numbers.",
    "not_converged": "The sampler stopped at its step limit before its convergence rule was met. "
                     "The posterior numbers below are shown but are not reliable.",
}
#: Where a target's spread came from, in words.
SPREAD_ORIGIN = {"spec": "spread written in the spec",
                 "literature": "spread from the literature table"}


def model_of(summary):
    """The registered :class:`~twitchfit.model.base.TwitchModel` a summary names, or None."""
    from ...model.registry import get_model

    try:
        return get_model(summary.model)
    except KeyError:
        return None


def parameter_meaning(summary, name: str) -> str:
    """What a parameter means, from the model (or the nuisance vocabulary); empty if unknown."""
    model = model_of(summary)
    info = (model.info(name) if model is not None else None) or nuisance_info(name)
    return info.meaning if info is not None else ""


def derived_meaning(summary, name: str) -> str:
    """A twitch feature or derived quantity in words (its name where the model does not say)."""
    if name in FEATURE_MEANINGS:
        return FEATURE_MEANINGS[name]
    model = model_of(summary)
    meanings = getattr(model, "derived_meanings", None) or {}
    return meanings.get(name, name)


def model_description(summary) -> str:
    """The model's title and equations (plain text), or its name alone where it is not
    registered."""
    model = model_of(summary)
    if model is None:
        return summary.model
    text = summary.model
    if model.title:
        text += f" \u2014 {model.title}"
    if model.equations:
        text += f": {model.equations}"
    return text
