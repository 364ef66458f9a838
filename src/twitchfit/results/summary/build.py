"""Building the :class:`~twitchfit.results.summary.core.Summary` of a finished fit."""
from __future__ import annotations

from .core import Summary
from .file import FORMAT_VERSION

#: A posterior 90 % interval wider than this fraction of the prior's says the answer came from the
#: prior.
FROM_PRIOR_WIDTH_RATIO = 0.5


def _prior_entry(parameter) -> dict | None:
    """The summary's entry of a spec parameter's prior (:meth:`Prior.summary` and ``defaulted``)."""
    prior = parameter.prior
    if prior is None:
        return None
    return {**prior.summary(), "defaulted": bool(getattr(parameter, "prior_defaulted", False))}


def _derived_units(prepared) -> dict:
    """Units of the derived quantities: force in the trace's unit where a force trace was fitted."""
    from ...fit.problem import DERIVED_UNITS

    units = {**DERIVED_UNITS, **prepared.problem.model.derived_units,
             **prepared.problem.extra_derived_units}
    trace_units = {ready.trace.unit for ready, trace in zip(prepared.prepared_traces,
                                                            prepared.problem.traces)
                   if trace.kind == "force"}
    force_unit = trace_units.pop() if len(trace_units) == 1 else "model force units"
    units["f_peak"] = force_unit
    units["impulse"] = f"{force_unit} x ms"
    return units


def build_summary(result) -> Summary:
    """The :class:`Summary` of a fit (the single source for reports and the database).

    Parameters
    ----------
    result : twitchfit.fit.pipeline.FitResult

    Returns
    -------
    Summary
        Equal to the summary read back from the ``summary.json`` it is written as (non-finite
        numbers are None, as JSON has them).
    """
    import numpy as np

    from ...files import json_ready
    from ...fit.sampling import describe_distribution
    from ...version import __version__

    spec = result.spec
    problem = result.prepared.problem
    least = result.least_squares
    theta = least.values
    ls_derived = {name: float(np.asarray(values)[0])
                  for name, values in problem.derived(theta[None, :]).items()}
    posterior_block = None
    diagnostics = None
    widths = {}
    if result.posterior is not None:
        post = result.posterior
        posterior_block = {"parameters": {}, "derived": {}}
        for j, name in enumerate(post.names):
            stats = describe_distribution(post.samples[..., j])
            posterior_block["parameters"][name] = stats
            prior = _prior_entry(spec.parameters[name])
            if (prior and prior["q05"] is not None and prior["q95"] is not None
                    and stats["q95"] is not None):
                ratio = (stats["q95"] - stats["q05"]) / (prior["q95"] - prior["q05"])
                widths[name] = {"prior_q05": prior["q05"], "prior_q95": prior["q95"],
                                "prior_sd": prior["sd"], "posterior_q05": stats["q05"],
                                "posterior_q95": stats["q95"], "posterior_sd": stats["sd"],
                                "width_ratio": ratio,
                                "from_prior": bool(ratio > FROM_PRIOR_WIDTH_RATIO)}
        for name, values in post.derived.items():
            posterior_block["derived"][name] = describe_distribution(values)
        diagnostics = post.diagnostics()
    parameters = {}
    for name, parameter in spec.parameters.items():
        parameters[name] = {"value": parameter.value, "min": parameter.min, "max": parameter.max,
                            "vary": parameter.vary, "unit": parameter.unit,
                            "prior": _prior_entry(parameter)}
    data_files = []
    preprocessing = []
    for target in result.prepared.targets:
        if "data" in target:
            data_files.append({"path": target["data"]["source"],
                               "sha256": target["data"]["sha256"]})
            preprocessing.append({"target": target.get("path", ""),
                                  "steps": target["data"]["steps"]})
    data = {
        "format_version": FORMAT_VERSION,
        "name": spec.name,
        "title": spec.title,
        "description": spec.description,
        "model": spec.model,
        "status": result.status,
        "feasible": result.feasible,
        "feasibility": result.feasibility,
        "condition": spec.condition.summary(),
        "targets": list(result.prepared.targets),
        "parameters": parameters,
        "constraints": {"order": list(spec.constraints)},
        "least_squares": least.summary(),
        "least_squares_derived": ls_derived,
        "posterior": posterior_block,
        "prior_vs_posterior": widths,
        "diagnostics": diagnostics,
        "identifiability": least.identifiability,
        "warnings": list(result.warnings),
        "checks": [entry.to_json() for entry in getattr(result, "checks", ())],
        "units": {"parameters": {name: parameter.unit
                                 for name, parameter in spec.parameters.items()},
                  "derived": _derived_units(result.prepared)},
        "provenance": {
            "twitchfit_version": __version__,
            "spec_path": str(spec.path),
            "spec_sha256": spec.sha256,
            "data_files": data_files,
            "preprocessing": preprocessing,
            "least_squares_seed": spec.least_squares.seed,
            "mcmc_seed": spec.mcmc.seed,
            "spec": spec.summary(),
        },
    }
    return Summary.from_json(json_ready(data))
