"""What a fit assumed because the spec did not say: warnings for the fit's summary and report.

Two choices are made silently by the reader unless the spec makes them:

- a varied parameter declared without ``prior`` gets a uniform prior over its bounds
  ``[min, max]`` (:func:`twitchfit.inputs.spec.load_spec`, ``prior_defaulted``);
- rates whose permutations leave every fitted signal unchanged (the model's
  :attr:`~twitchfit.model.base.TwitchModel.symmetric` sets), varied but not all named in
  ``[constraints] order``, give a posterior with one copy of every mode per distinguishable
  permutation (n! for n unordered rates).

Both are legal; this module only says them in words. The rate names come from the model, so a
second model needs no edit here.
"""
from __future__ import annotations

import json
import math

#: Numbers of permutation copies spelt out, as a physiologist reads them.
_NUMBER_WORDS = {2: "two", 6: "six", 24: "24", 120: "120"}


def defaulted_prior_warning(parameter) -> str:
    """The warning for a varied parameter declared without a prior.

    Parameters
    ----------
    parameter : twitchfit.inputs.spec_types.ParameterSpec
        Varied, with ``prior_defaulted`` True; its bounds are in its unit.

    Returns
    -------
    str
    """
    unit = f" {parameter.unit}" if parameter.unit else ""
    flat = " (flat in the value, not in its logarithm)" if parameter.log_scale else ""
    return (f"{parameter.name}: no prior was given, so a uniform prior over its bounds "
            f"[{parameter.min:g}, {parameter.max:g}]{unit} was assumed{flat}; write "
            f"[parameters.{parameter.name}] prior = {{...}} to choose another")


def unordered_warning(names, ordered) -> str:
    """The warning for interchangeable rates that the order constraint does not separate.

    Parameters
    ----------
    names : sequence of str
        The varied rates whose permutations leave every fitted signal unchanged, in the model's
        order (at least two).
    ordered : collection of str
        Those of them that ``[constraints] order`` names.

    Returns
    -------
    str
    """
    copies = math.factorial(len(names)) // math.factorial(len(set(ordered) & set(names)))
    words = _NUMBER_WORDS.get(copies, str(copies))
    listed = ", ".join(names)
    what = "are not ordered" if not ordered else "are not all in the order constraint"
    return (f"{listed} {what}: the posterior has up to {words} permutation copies of every "
            f"mode; add [constraints] order = {json.dumps(list(names))}")


def interchangeable_rates(model, varied, signals) -> tuple[str, ...]:
    """The varied parameters that every fitted signal is symmetric in.

    Parameters
    ----------
    model : twitchfit.model.base.TwitchModel
    varied : collection of str
        Names of the varied parameters.
    signals : collection of str
        The fitted signals (``"force"`` for twitch times and force traces, ``"calcium"``, ...).

    Returns
    -------
    tuple of str
        In the order of the model's parameters; empty if fewer than two.
    """
    common = None
    for signal in signals:
        symmetric = set(model.symmetric.get(signal, ()))
        common = symmetric if common is None else common & symmetric
    names = tuple(info.name for info in model.parameters
                  if info.name in (common or set()) and info.name in varied)
    return names if len(names) >= 2 else ()


def assumption_warnings(spec, problem) -> list[str]:
    """Every warning of this module for one fit.

    Parameters
    ----------
    spec : twitchfit.inputs.spec_types.FitSpec
        The spec as read (its declared parameters; nuisance parameters the pipeline adds on its
        own, such as an AR(1) coefficient, are documented there and not repeated here).
    problem : twitchfit.fit.problem.Problem
        Its problem (model, varied parameters, fitted signals, order).

    Returns
    -------
    list of str
        The defaulted priors in the spec's order, then the unordered rates, if any.
    """
    warnings = [defaulted_prior_warning(parameter) for parameter in spec.parameters.values()
                if parameter.vary and parameter.prior_defaulted]
    signals = {trace.kind for trace in problem.traces} | ({"force"} if problem.features else set())
    names = interchangeable_rates(problem.model, set(problem.varied_names), signals or {"force"})
    if names and not set(names) <= set(problem.order):
        warnings.append(unordered_warning(names, [n for n in problem.order if n in names]))
    return warnings
