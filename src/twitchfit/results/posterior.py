"""``posterior.nc``: a fit's posterior as ArviZ InferenceData, with everything ArviZ's checks need.

Groups (chains are emcee walkers; values in natural units, each variable's ``units`` attribute says
which: rates 1/ms, times ms, signals in the trace's unit):

- ``posterior``: the varied parameters and the derived quantities (t_c, t_half, f_peak, ...) of
  every kept draw (after burn-in and thinning).
- ``prior``: draws from the prior the posterior uses, the product of the parameters' priors
  restricted to the bounds and the order constraint
  (:func:`twitchfit.fit.prior_draws.draws_from_prior`), with their derived quantities;
  :data:`PRIOR_DRAWS` draws in one chain.
- ``observed_data``: every data point. A trace target is one variable (its signal, coordinate
  ``time_ms``); a features target is one variable along a ``feature`` dimension (``t_c``, ``t_half``
  and ``f_peak`` where given). Named ``features``, ``force``, ``calcium``, with the target's
  position appended (``force_1``) when a spec has several of a kind.
- ``log_likelihood``: the pointwise log-likelihood of every data point
  (:meth:`twitchfit.fit.problem.Problem.pointwise_log_likelihood`, the noise model the fit used:
  independent Gaussian, or for an AR(1) trace the conditional density of each sample given the one
  before, the first sample's stationary density), same names and shapes as ``observed_data``.
  ``arviz.loo`` needs one variable (or ``var_name``): a spec with one target has one.
- ``posterior_predictive``: the model's prediction plus noise simulated from the fit's noise model
  (:meth:`twitchfit.fit.problem.Problem.simulate`: independent Gaussian, or stationary AR(1) noise
  for an AR(1) trace), same names and shapes.
- ``sample_stats``: ``lp`` (log posterior in the fitting coordinates, per kept draw) and the
  ``acceptance_fraction`` of each walker.

``log_likelihood`` and ``posterior_predictive`` use every ``thin``-th draw of the posterior group,
at most :data:`MAX_POINTWISE_DRAWS` draws in all (attributes ``thin_in_draws``, ``thin_in_steps``;
their ``draw`` coordinate is the posterior's). Prior and predictive noise come from fixed seeds
derived from the spec's mcmc seed, so the same fit writes the same file.
"""
from __future__ import annotations

import math
import warnings

import numpy as np

from ..fit.prior_draws import (
    PREDICTIVE_GROUP_STREAM,
    PRIOR_GROUP_STREAM,
    draws_from_prior,
    seeded_generator,
)

#: Draws of the prior group (one chain).
PRIOR_DRAWS = 1000
#: Largest number of draws (walkers times draws) in the log_likelihood and posterior_predictive
#: groups.
MAX_POINTWISE_DRAWS = 1000
#: Streams of the seed sequence ``[mcmc seed, stream]`` for the prior and the predictive noise.
#: Units of the features of a features target (f_peak's is the fit's force unit).
FEATURE_UNITS = {"t_c": "ms", "t_half": "ms"}


def _arviz():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        import arviz

    return arviz


def inference_data(result, units=None):
    """The fit's InferenceData (see the module docstring), or None without a posterior.

    Parameters
    ----------
    result : twitchfit.fit.pipeline.FitResult
    units : dict, optional
        The ``units`` entry of the fit's summary (``{"parameters": {...}, "derived": {...}}``);
        computed from ``result`` when not given.

    Returns
    -------
    arviz.InferenceData or None
    """
    post = result.posterior
    if post is None:
        return None
    az = _arviz()
    if units is None:
        units = result.summary()["units"]
    unit_of = {**units.get("derived", {}), **units.get("parameters", {})}
    problem = result.prepared.problem
    seed = int(post.seed)
    n_draws, nwalkers, ndim = post.samples.shape
    base_attrs = {"twitchfit_fit": result.spec.name, "spec_sha256": result.spec.sha256,
                  "seed": seed}
    chains = np.arange(nwalkers)

    posterior = {name: np.swapaxes(post.samples[..., j], 0, 1) for j, name in enumerate(post.names)}
    posterior.update({name: np.swapaxes(values, 0, 1) for name, values in post.derived.items()})
    groups = {"posterior": _dataset(az, posterior, unit_of, {
        **base_attrs, "burn": post.burn, "thin": post.thin, "converged": int(post.converged),
        "note": "chains are emcee walkers; values in natural units (rates 1/ms, times ms)"},
        coords={"chain": chains})}

    prior_theta = draws_from_prior(problem, seeded_generator(seed, PRIOR_GROUP_STREAM), PRIOR_DRAWS)
    prior = {name: prior_theta[None, :, j] for j, name in enumerate(problem.varied_names)}
    prior.update({name: values[None, :] for name, values in problem.derived(prior_theta).items()})
    groups["prior"] = _dataset(az, prior, unit_of, {
        **base_attrs, "prior_seed": [seed, PRIOR_GROUP_STREAM],
        "note": "the product of the parameters' priors restricted to the bounds and the order "
                "constraint (rejection), one chain; seed sequence [mcmc seed, 1]"})

    stride = max(1, math.ceil(n_draws * nwalkers / MAX_POINTWISE_DRAWS))
    kept = np.arange(0, n_draws, stride)
    theta = np.swapaxes(post.samples[kept], 0, 1).reshape(-1, ndim)  # walker-major: (chain, draw)
    names, observed, dims, coords, data_units = _observed(result, unit_of)
    shape = (nwalkers, kept.size)
    # The problem's pointwise results come per target in the order of _observed's names.
    pointwise = problem.pointwise_log_likelihood(theta).values()
    log_likelihood = {name: values.reshape(*shape, -1) for name, values in zip(names, pointwise)}
    rng = seeded_generator(seed, PREDICTIVE_GROUP_STREAM)
    predictive = {name: values.reshape(*shape, -1)
                  for name, values in zip(names, problem.simulate(theta, rng).values())}
    ar1 = any(trace.noise == "ar1" for trace in problem.traces)
    ar1_note = ("; AR(1) traces: conditional density of each sample given the one before, the "
                "first sample's stationary density" if ar1 else "")
    ar1_noise = "; AR(1) noise for AR(1) traces" if ar1 else ""
    if any(trace.noise == "ar" for trace in problem.traces):
        ar1_note += ("; AR(p) traces: conditional density of each sample given all before it "
                     "(the first p from the stationary distribution)")
        ar1_noise += "; AR(p) noise with the fixed coefficients for AR(p) traces"
    thinning = {"thin_in_draws": int(stride), "thin_in_steps": int(stride * post.thin),
                "n_pointwise_draws": int(kept.size * nwalkers)}
    pointwise_coords = {**coords, "chain": chains, "draw": kept}
    groups["log_likelihood"] = _dataset(az, log_likelihood, {}, {
        **base_attrs, **thinning,
        "note": "pointwise Gaussian log-likelihood of every data point (natural log), every "
                f"thin_in_draws-th posterior draw{ar1_note}"}, coords=pointwise_coords,
        dims=dims)
    groups["posterior_predictive"] = _dataset(az, predictive, data_units, {
        **base_attrs, **thinning, "predictive_seed": [seed, PREDICTIVE_GROUP_STREAM],
        "note": "model prediction plus simulated Gaussian noise of the likelihood, every "
                f"thin_in_draws-th posterior draw; seed sequence [mcmc seed, 2]{ar1_noise}"},
        coords=pointwise_coords, dims=dims)
    groups["observed_data"] = _dataset(az, observed, data_units, {
        **base_attrs, "note": "every data point fitted (traces: after preprocessing, time from the "
                              "stimulus)"}, coords=coords, dims=dims, default_dims=[])

    sample_stats = _dataset(az, {"lp": np.swapaxes(post.log_prob, 0, 1)}, {}, {
        **base_attrs, "note": "lp: log posterior in the fitting coordinates (log of positive "
                              "parameters); acceptance_fraction: per walker over the whole chain"},
        coords={"chain": chains})
    sample_stats["acceptance_fraction"] = ("chain", np.asarray(post.acceptance_fraction,
                                                               dtype=float))
    groups["sample_stats"] = sample_stats
    file_attrs = {**base_attrs, "burn": post.burn, "thin": post.thin,
                  "converged": int(post.converged), **thinning,
                  "note": "chains are emcee walkers; values in natural units (rates 1/ms, times "
                          "ms); see each variable's units attribute"}
    return az.InferenceData(attrs=file_attrs, **groups)


def _observed(result, unit_of):
    """Names, values, dimensions, coordinates and units of every target's data points.

    Returns
    -------
    names : list of str
        Variable names, one per target: features targets first, then traces (the order of
        ``Problem.pointwise_log_likelihood``).
    observed : dict of str to ndarray
    dims : dict of str to list of str
    coords : dict of str to array
    units : dict of str to str
    """
    problem = result.prepared.problem
    targets = [("features", target) for target in problem.features]
    targets += [(trace.kind, trace) for trace in problem.traces]
    trace_units = [getattr(ready.trace, "unit", None) for ready in result.prepared.prepared_traces]
    kinds = [kind for kind, _ in targets]
    names, observed, dims, coords, units = [], {}, {}, {}, {}
    for position, (kind, target) in enumerate(targets):
        single = kinds.count(kind) == 1
        name = kind if single else f"{kind}_{position}"
        names.append(name)
        if kind == "features":
            dimension = "feature" if single else f"{name}_feature"
            features = ["t_c", "t_half"] + (["f_peak"] if target.f_peak is not None else [])
            observed[name] = target.values()
            coords[dimension] = np.array(features)
            feature_units = {**FEATURE_UNITS, "f_peak": unit_of.get("f_peak", "")}
            units[name] = ", ".join(f"{feature}: {feature_units[feature]}" for feature in features)
        else:
            dimension = "time_ms" if single else f"{name}_time_ms"
            observed[name] = np.asarray(target.signal, dtype=float)
            coords[dimension] = np.asarray(target.time_ms, dtype=float)
            trace_index = position - len(problem.features)
            unit = trace_units[trace_index] if trace_index < len(trace_units) else None
            units[name] = unit or "signal units"
        dims[name] = [dimension]
    return names, observed, dims, coords, units


def _dataset(az, data, units, attrs, coords=None, dims=None, default_dims=None):
    """An ArviZ dataset of ``data`` with a ``units`` attribute on every variable that has one."""
    with warnings.catch_warnings():
        # Many walkers and few kept draws are normal for emcee; ArviZ suspects swapped axes.
        warnings.filterwarnings("ignore", message="More chains", category=UserWarning)
        dataset = az.dict_to_dataset(data, attrs=attrs, coords=coords, dims=dims,
                                     default_dims=default_dims)
    for name in dataset.data_vars:
        if units.get(name):
            dataset[name].attrs["units"] = units[name]
    for coordinate in dataset.coords:
        if str(coordinate).endswith("time_ms"):
            dataset[coordinate].attrs["units"] = "ms"
    return dataset
