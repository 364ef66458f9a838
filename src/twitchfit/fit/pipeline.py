"""One fit from spec to result: build the problem, check reachability, least squares, posterior.

:func:`build_problem` turns a checked :class:`~twitchfit.inputs.spec.FitSpec` into an
:class:`~twitchfit.fit.problem.Problem` (reading and preprocessing traces, recording provenance);
:func:`run_fit` runs both stages and returns a :class:`~twitchfit.results.folder.FitResult`. Writing
the result folder is :func:`twitchfit.results.folder.write_result`.

Status. ``infeasible`` when a features target lies outside the reach of the model (for the cascade,
``t_half / t_c`` below its minimum): the closest reachable twitch is named in the warnings, and the
least-squares fit is reported as the closest the model gets. Where the target is within
:data:`FEASIBILITY_TOLERANCE_SD` reported spreads of the reachable region, the posterior is still
sampled (it then describes the reachable twitches the spreads allow, pressed against the boundary),
with the status still ``infeasible``; further out no posterior is sampled. ``not_converged`` when
the chain reached ``max_steps`` before emcee's convergence rule was met (the posterior is reported,
flagged). ``check`` when the fit would be ``ok`` but one of its checks failed: a features target
outside its posterior or prior predictive distribution (:mod:`twitchfit.fit.predictive`), a
least-squares optimum on a bound, trace residuals far above the noise, or a record whose length or
sampling interval is implausible for a twitch in the stated units
(:mod:`twitchfit.fit.plausibility`); ``infeasible`` and ``not_converged`` take precedence.
``ok`` otherwise. Every check, passed or not, is in :attr:`FitResult.checks` and the summary.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from functools import cached_property
from pathlib import Path

import numpy as np

from ..errors import DataError, FitError, SpecError
from ..inputs.spec import (
    FeaturesTarget,
    FitSpec,
    ParameterSpec,
    load_spec,
    parameter_vocabulary,  # noqa: F401
)
from ..model.registry import get_model
from ..results.summary import (  # noqa: F401
    FROM_PRIOR_WIDTH_RATIO,
    build_summary,
    inputs_fingerprint,
    target_data_items,
)
from ..version import __version__
from .assumptions import assumption_warnings
from .heterogeneity import HETEROGENEITY, total_spreads
from .least_squares import fit_least_squares
from .noise import AUTO_MIN_SAMPLES, choose_noise_model, pre_stimulus_segment
from .plausibility import bound_checks, record_checks, trace_residual_checks
from .predictive import posterior_predictive_checks, prior_predictive_checks
from .problem import Problem, TraceData
from .sampling import sample_posterior
from .trace_predictive import trace_predictive_checks

#: A features target outside the reachable cone by more than this many spreads makes a fit
#: infeasible.
FEASIBILITY_TOLERANCE_SD = 2.0


@dataclass(frozen=True)
class PreparedProblem:
    """A problem with what was done to get it: provenance of each target.

    ``parameters`` is the parameter set the problem uses where it differs from the spec's (a
    defaulted ``noise_ar1`` added for an AR(1) trace, or an unused one left out), else None.
    """

    problem: Problem
    targets: tuple  # plain-JSON description of each target, incl. data file hashes and
                    # preprocessing
    prepared_traces: tuple  # PreparedTrace objects, for figures
    parameters: dict | None = None


def _noise_ar1_default(start: float):
    """The ``noise_ar1`` parameter of an AR(1) trace whose spec does not declare one.

    Uniform on (-0.99, 0.99), flat over (nearly) the whole stationary region, so the data decide;
    the start is the pre-stimulus lag-1 autocorrelation, clipped to +-0.9.
    """
    from ..inputs.priors import UniformPrior
    from ..model.vocabulary import nuisance_info
    from .noise import AR1_DEFAULT_BOUNDS

    low, high = AR1_DEFAULT_BOUNDS
    return ParameterSpec(name="noise_ar1", value=float(np.clip(start, -0.9, 0.9)), min=low,
                         max=high, vary=True, prior=UniformPrior(low, high), prior_defaulted=True,
                         unit=nuisance_info("noise_ar1").unit, log_scale=False)


def build_problem(spec: FitSpec) -> PreparedProblem:
    """Read the spec's data and assemble the :class:`Problem`.

    Raises
    ------
    DataError
        If a trace cannot be read or preprocessed.
    SpecError
        If the parameters do not make a well-posed model (e.g. amplitude and k1_star both varied).
    """
    from ..inputs.traces import preprocess, read_trace
    from ..inputs.traces.normalise import to_stress
    from ..inputs.traces.preprocess import BASELINE_NONE_HINT
    from ..inputs.traces.stimuli import train_times

    features = []
    traces = []
    prepared = []
    described = []
    for index, target in enumerate(spec.targets):
        if isinstance(target, FeaturesTarget):
            features.append(replace(target, label=f"targets[{index}]"))
            described.append(target.summary())
            continue
        options = {"signal": target.signal}
        if target.format == "csv":
            options.update(time_column=target.time_column, signal_column=target.signal_column,
                           stimulus_column=target.stimulus_column, time_unit=target.time_unit,
                           unit=target.signal_unit)
        else:
            options.update(channel=target.channel)
        trace = read_trace(target.path, target.format, read_window=target.read_window, **options)
        if target.normalise == "stress":
            trace = to_stress(trace, target.reference_area_mm2)
        try:
            ready = preprocess(trace, stimulus_time=target.stimulus_time, window=target.window,
                               downsample=target.downsample if target.downsample > 1 else None)
        except DataError as error:
            if error.field != "baseline":
                raise
            key = ("stimulus_time" if target.stimulus_time is not None else
                   "stimulus_column" if target.stimulus_column is not None else "path")
            raise DataError(f"{error.message.removesuffix(BASELINE_NONE_HINT)} in "
                            f"{str(target.path)!r}: the fit subtracts the mean before the "
                            f"stimulus; check targets[{index}].{key}", file=str(spec.path),
                            field=f"targets[{index}].{key}", value=error.value) from None
        keep = (ready.time_ms >= 0.0 if target.window is None
                else np.ones(ready.n_samples, dtype=bool))
        try:
            choice = choose_noise_model(pre_stimulus_segment(ready), target.noise,
                                        target.noise_order)
        except ValueError as error:
            raise SpecError(str(error), file=str(spec.path), field=f"targets[{index}].noise",
                            value=target.noise) from None
        stimuli = train_times(ready, target.stimuli, field=f"targets[{index}].stimuli")
        traces.append(TraceData(ready.time_ms[keep], ready.signal[keep], target.noise_sd,
                                kind=target.signal, label=f"targets[{index}]",
                                noise=choice["model"],
                                ar_coefficients=tuple(choice.get("coefficients", ())),
                                stimuli=stimuli if len(stimuli) > 1 else ()))
        prepared.append(ready)
        entry = target.summary()
        entry["noise"] = choice
        entry["data"] = ready.summary()
        if len(stimuli) > 1:
            entry["data"]["stimuli_ms"] = list(stimuli)
        if trace.metadata.get("format") == "ddf":
            entry["data"]["calibration"] = {
                "formula": trace.metadata.get("calibration_formula"),
                "scale_units_per_volt": trace.metadata.get("scale"),
                "offset_volts": trace.metadata.get("offset_volts"), "unit": trace.unit}
            entry["data"]["reference"] = trace.metadata.get("reference")
        if "normalisation" in trace.metadata:
            entry["data"]["normalisation"] = trace.metadata["normalisation"]
        if target.window is None:
            entry["data"]["steps"] = list(entry["data"]["steps"]) + [
                {"step": "fit_samples",
                 "rule": "samples at or after the stimulus (no window given)",
                 "n_samples": int(keep.sum())}]
        described.append(entry)
    model = get_model(spec.model)
    effective = _noise_parameters(spec.parameters, traces, described)
    parameters = list((effective or spec.parameters).values())
    mechanics = None if spec.mechanics is None else {
        "stiffness": spec.mechanics.stiffness, "dforce_dcalcium": spec.mechanics.dforce_dcalcium}
    conditions, kind = {}, Problem
    if spec.temperature is not None:  # a multi-condition spec: each target at its temperature
        from .conditions import TemperatureProblem

        kind = TemperatureProblem
        conditions = {"temperature": spec.temperature, "target_temperatures": {
            f"targets[{index}]": value
            for index, value in enumerate(spec.temperature.target_temperatures)}}
    if spec.pooling is not None:  # several recordings: each target with its recording's rates
        from .pooling import PooledProblem, pooled_parameters

        kind, conditions = PooledProblem, {"pooling": spec.pooling, "target_recordings": {
            f"targets[{index}]": value
            for index, value in enumerate(spec.pooling.target_recordings)}}
        try:
            effective = pooled_parameters(effective or spec.parameters, spec.pooling)
            parameters = list(effective.values())
        except SpecError as error:
            raise SpecError(error.message, file=str(spec.path), field=error.field,
                            value=error.value) from None
    if spec.per_condition is not None:  # parameters with a copy per target, temperature, ...
        from .per_condition import per_condition_kind, per_condition_parameters

        kind, conditions = per_condition_kind(kind), {**conditions,
                                                      "per_condition": spec.per_condition}
        effective = per_condition_parameters(effective or spec.parameters, spec.per_condition)
        parameters = list(effective.values())
    try:
        problem = kind(
            tuple(parameters), tuple(features), tuple(traces), tuple(spec.constraints), mechanics,
            model, **conditions)
    except SpecError as error:
        raise SpecError(error.message, file=str(spec.path), field=error.field,
                        value=error.value) from None
    return PreparedProblem(problem, tuple(described), tuple(prepared), effective)


def _noise_parameters(parameters: dict, traces: list, described: list) -> dict | None:
    """The parameter set with ``noise_ar1`` as the traces' noise models need it, or None when the
    spec's is right.

    An AR(1) trace without a declared ``noise_ar1`` gets :func:`_noise_ar1_default`; a declared one
    is left out where every trace has white noise (``auto`` chose it), and each trace's recorded
    choice says so.
    """
    needs = [trace for trace in traces if trace.noise == "ar1"]
    entries = [entry for entry in described if isinstance(entry.get("noise"), dict)]
    if needs and "noise_ar1" not in parameters:
        starts = [entry["noise"]["pre_stimulus_lag1"] for entry in entries
                  if entry["noise"]["model"] == "ar1"
                  and entry["noise"]["pre_stimulus_lag1"] is not None]
        for entry in entries:
            if entry["noise"]["model"] == "ar1":
                entry["noise"]["reason"] += ("; noise_ar1 not declared: uniform(-0.99, 0.99) "
                                             "prior")
        return {**parameters, "noise_ar1": _noise_ar1_default(starts[0] if starts else 0.0)}
    if not needs and "noise_ar1" in parameters:
        for entry in entries:
            entry["noise"]["reason"] += "; the declared noise_ar1 is not used"
        return {name: p for name, p in parameters.items() if name != "noise_ar1"}
    return None


@dataclass(frozen=True)
class FitResult:
    """Everything a fit produced, as returned by :func:`run_fit`.

    ``summary()`` is the plain-JSON summary, ``idata`` the posterior as ArviZ InferenceData,
    ``plot()`` the fit figure and ``write(out_dir)`` writes the result folder.

    Attributes
    ----------
    spec : FitSpec
    prepared : PreparedProblem
    status : str
        ``ok``, ``check``, ``not_converged`` or ``infeasible``
        (:data:`twitchfit.model.vocabulary.STATUSES`).
    feasible : bool
    feasibility : list of dict
        Per features target: the :func:`twitchfit.model.feasibility.feasibility` summary and its
        description.
    least_squares : LeastSquaresResult
    posterior : PosteriorResult or None
        None where the posterior was not sampled (infeasible targets).
    warnings : tuple of str
    timings : dict
        Seconds spent in each stage.
    checks : tuple of twitchfit.results.summary.CheckResult
        Every check of the finished fit, passed or not (see the module docstring).
    """

    spec: FitSpec
    prepared: PreparedProblem
    status: str
    feasible: bool
    feasibility: list
    least_squares: object
    posterior: object
    warnings: tuple
    timings: dict
    checks: tuple = ()

    def summary(self) -> dict:
        """The plain-JSON summary written as ``summary.json``
        (:func:`twitchfit.results.summary.build_summary`)."""
        return self.typed_summary.to_json()

    @cached_property
    def typed_summary(self):
        """The fit's :class:`~twitchfit.results.summary.Summary`, built once: what the result
        folder, the command line and a batch all use."""
        return build_summary(self)

    def write(self, out_dir) -> Path:
        """Write the result folder ``out_dir/<name>/`` (see
        :func:`twitchfit.results.folder.write_result`).

        Parameters
        ----------
        out_dir : path
            The parent folder, created if missing.

        Returns
        -------
        pathlib.Path
            The result folder: ``summary.json``, ``posterior.nc`` and the figures.
        """
        from ..results.folder import write_result

        return write_result(self, out_dir)

    @property
    def idata(self):
        """The posterior as ArviZ InferenceData (chains are emcee walkers; rates in 1/ms, times in
        ms).

        None where no posterior was sampled (an infeasible target). Built on each access.
        """
        from ..results.posterior import inference_data

        return inference_data(self)

    def plot(self, n_draws: int = 200, seed: int = 0):
        """The fit figure written as ``fit.png``: data or targets with the posterior predictive
        band.

        Parameters
        ----------
        n_draws : int
            Posterior draws behind the 5-95 % band.
        seed : int
            Seed of the choice of draws.

        Returns
        -------
        matplotlib.figure.Figure
            Not attached to pyplot; show it in a notebook or save it with ``figure.savefig(path)``.
        """
        from ..plots import fit_figure

        return fit_figure(self.prepared.problem, self.prepared.prepared_traces,
                          self.least_squares.values,
                          self.posterior, title=f"{self.spec.title} [{self.status}]",
                          n_draws=n_draws, seed=seed)


def _check_feasibility(problem: Problem):
    """Reachability of each features target by the model (t_c measured from the model's start).

    A features target's t_c runs from the stimulus; the cascade starts ``onset`` later. With a fixed
    onset the check uses ``t_c - onset``; with a varied one, ``t_c`` minus the onset's upper bound,
    the most favourable case (so a fit is only called infeasible when no allowed onset could rescue
    it).
    """
    onset = next((p for p in problem.parameters if p.name == "onset"), None)
    shift = 0.0 if onset is None else (onset.max if onset.vary else onset.value)
    checks = []
    for target in problem.features:
        cascade_t_c = target.t_c - shift
        if cascade_t_c <= 0.0:
            checks.append({"target": target.label, "feasible": True, "within_tolerance": True,
                           "ratio": None, "minimum_ratio": problem.model.reachable_boundary()[0],
                           "ratio_shortfall": 0.0,
                           "closest_t_c": None, "closest_t_half": None, "closest_rate": None,
                           "distance_sd": 0.0, "onset_ms": shift,
                           "description": f"t_c {target.t_c:g} ms is within the allowed onset "
                           f"latency ({shift:g} ms): any twitch shape can be placed there"})
            continue
        result = problem.model.reachability(cascade_t_c, target.t_half, target.t_c_sd,
                                            target.t_half_sd)
        entry = dict(result.summary)
        entry["description"] = result.description
        entry["target"] = target.label
        entry["onset_ms"] = shift
        distance = result.distance_sd
        entry["within_tolerance"] = bool(result.feasible or (
            math.isfinite(distance) and distance <= FEASIBILITY_TOLERANCE_SD))
        checks.append(entry)
    return checks


def run_fit(spec, progress: bool | None = None, progress_callback=None, checkpoint_dir=None,
            resume: bool = False) -> FitResult:
    """Run the least-squares and posterior stages of one spec.

    Parameters
    ----------
    spec : FitSpec or path
        A checked spec, or the path of a spec file.
    progress : bool or "always", optional
        Show the sampler's progress bar (True: only when stderr is a terminal, see
        :func:`twitchfit.fit.progress.show_progress`); default: the spec's ``mcmc.progress``.
    progress_callback : callable, optional
        ``callback(step, max_steps)`` during sampling.
    checkpoint_dir : path, optional
        Keep the chain in ``checkpoint_dir/<name>.chain.h5`` while sampling (see
        :mod:`twitchfit.fit.checkpoint`), so an interrupted run can be continued.
    resume : bool
        Continue the chain found there, after checking that the spec, the data and the version are
        the ones it was made with.

    Returns
    -------
    FitResult
        ``.summary()``, ``.idata`` (ArviZ), ``.plot()`` (the fit figure) and ``.write(out_dir)``
        (the result folder).

    Raises
    ------
    SpecError, DataError
        Bad spec or data, or a checkpoint made from other inputs.
    FitError
        A stage could not be carried out; the message names the spec file.
    KeyboardInterrupt
        After saving the chain so far (with ``checkpoint_dir``).
    """
    if not isinstance(spec, FitSpec):
        spec = load_spec(spec)
    try:
        return _run_fit(spec, progress, progress_callback, checkpoint_dir, resume)
    except FitError as error:
        if error.file is not None:
            raise
        raise FitError(error.message, file=str(spec.path), field=error.field,
                       value=error.value) from None


def _run_fit(spec: FitSpec, progress, progress_callback, checkpoint_dir, resume) -> FitResult:
    """:func:`run_fit` for a checked spec."""
    from .checkpoint import Checkpoint, checkpoint_path

    start = time.perf_counter()
    prepared = build_problem(spec)
    checkpoint = None if checkpoint_dir is None else Checkpoint(
        checkpoint_path(checkpoint_dir, spec.name), chain_fingerprint(spec, prepared))
    return fit_prepared(spec, prepared, progress, progress_callback,
                        prepare_s=time.perf_counter() - start, checkpoint=checkpoint, resume=resume)


def input_hashes(spec: FitSpec, prepared: PreparedProblem) -> dict:
    """What a fit was made from (:func:`twitchfit.results.summary.inputs_fingerprint` of the spec,
    its prepared targets' data and this twitchfit version)."""
    return inputs_fingerprint(spec.sha256, target_data_items(prepared.targets), __version__)


def chain_fingerprint(spec: FitSpec, prepared: PreparedProblem) -> dict:
    """The inputs a saved chain belongs to: :func:`input_hashes`, the varied parameters and the
    sampler settings (walkers, seed, steps, convergence rule)."""
    settings = {key: value for key, value in spec.mcmc.summary().items() if key != "progress"}
    return {**input_hashes(spec, prepared), "varied": list(prepared.problem.varied_names),
            "mcmc": settings}


def fit_prepared(spec: FitSpec, prepared: PreparedProblem, progress=None, progress_callback=None, *,
                 prepare_s: float = 0.0, sample_outside_tolerance: bool = False, checkpoint=None,
                 resume: bool = False) -> FitResult:
    """Both stages for an assembled problem (the spec supplies the settings and seeds).

    Parameters
    ----------
    spec : FitSpec
    prepared : PreparedProblem
        From :func:`build_problem`, or with simulated data (:mod:`twitchfit.fit.calibration`).
    progress, progress_callback
        As for :func:`run_fit`.
    prepare_s : float
        Seconds already spent preparing, for ``timings``.
    sample_outside_tolerance : bool
        Sample the posterior even where a features target lies further outside the reachable region
        than :data:`FEASIBILITY_TOLERANCE_SD` spreads (the status stays ``infeasible``). Calibration
        studies need the posterior of every simulated data set; a user's fit does not get one there.
    checkpoint : twitchfit.fit.checkpoint.Checkpoint, optional
    resume : bool
        As for :func:`twitchfit.fit.sampling.sample_posterior`.

    Returns
    -------
    FitResult
    """
    timings = {}
    start = time.perf_counter()
    problem = prepared.problem
    # What the spec left unsaid, from the parameters it declares (before the pipeline's own).
    warnings = assumption_warnings(spec, problem)
    if prepared.parameters is not None:
        spec = replace(spec, parameters=dict(prepared.parameters))
    checks = _check_feasibility(problem)
    point_feasible = all(bool(check["feasible"]) for check in checks)
    within = all(check["within_tolerance"] for check in checks)
    for check in checks:
        if not check["feasible"]:
            warnings.append(f"{check['target']}: {check['description']}")
    for ready, trace in zip(prepared.prepared_traces, problem.traces):
        # Preprocessing steps that dropped samples or changed what was asked for say so.
        warnings.extend(f"{trace.label}: {step['warning']}" for step in ready.steps
                        if step.get("warning"))
    timings["prepare_s"] = prepare_s + time.perf_counter() - start

    start = time.perf_counter()
    settings = spec.least_squares
    least = fit_least_squares(problem, method=settings.method, n_starts=settings.n_starts,
                              seed=settings.seed)
    timings["least_squares_s"] = time.perf_counter() - start
    if not least.success:
        warnings.append(f"least squares reported: {least.message}")
    # Parameters the data do not see (a pooled fit's population values and spreads) at values
    # that mean something, before anything reports the least-squares column or starts there.
    centre = problem.sampling_centre(least.coordinates)
    centre_note = problem.sampling_centre_note()
    if centre_note is not None:
        least = least.moved_to(centre, problem.to_natural(centre))
        warnings.append(centre_note)
    log_scale = {parameter.name: parameter.log_scale for parameter in problem.varied}
    warnings.extend(undetermined_warning(direction, log_scale)
                    for direction in least.identifiability["undetermined"])
    warnings.extend(_noise_checks(prepared, least))
    warnings.extend(_features_checks(problem, least))
    warnings.extend(problem.model.notes(problem.full_parameters(least.values[None, :]),
                                        problem.varied_names, problem.mechanics))

    posterior = None
    status = "ok" if point_feasible else "infeasible"
    model_name = problem.model.short_title
    if not within and not sample_outside_tolerance:
        warnings.insert(0, f"infeasible: the targets lie outside what the {model_name} can "
                        f"produce, by more than {FEASIBILITY_TOLERANCE_SD:g} reported spreads; the "
                        "least-squares result is the closest it gets, and no posterior was sampled")
    else:
        if not point_feasible:
            warnings.insert(0, "infeasible: the reported values lie outside what the "
                            f"{model_name} can produce, but within {FEASIBILITY_TOLERANCE_SD:g} "
                            "reported spreads; the posterior describes the reachable twitches "
                            "closest to them, not the reported values")
        mcmc = spec.mcmc
        start = time.perf_counter()
        posterior = sample_posterior(problem, centre, mcmc, progress, progress_callback,
                                     checkpoint=checkpoint, resume=resume)
        timings["sampling_s"] = time.perf_counter() - start
        if not posterior.converged:
            status = "not_converged" if status == "ok" else status
            warnings.insert(0, f"not converged: after {posterior.n_steps} steps (max_steps) the "
                            f"chain is {posterior.n_steps / float(np.max(posterior.tau)):.1f} "
                            f"autocorrelation times long; {mcmc.min_tau_multiple:g} and a settled "
                            "estimate are required")
        if posterior.ball_widened:
            warnings.append("some walkers could not start near the least-squares optimum (it lies "
                            "where the posterior is zero or at a constraint); the start ball was "
                            "widened")
        acceptance = float(np.mean(posterior.acceptance_fraction))
        if not 0.1 <= acceptance <= 0.9:
            warnings.append(f"mean acceptance fraction {acceptance:.2f} is outside 0.1-0.9")
    start = time.perf_counter()
    fit_checks = run_checks(spec, prepared, least, posterior)
    timings["checks_s"] = time.perf_counter() - start
    if status == "ok" and any(not entry.passed for entry in fit_checks):
        status = "check"
    return FitResult(spec, prepared, status, bool(point_feasible), checks, least, posterior,
                     tuple(warnings), timings, tuple(fit_checks))


def undetermined_warning(direction: dict, log_scale: dict) -> str:
    """The warning for a direction of parameter space the data leave to the prior.

    Parameters
    ----------
    direction : dict
        One of ``identifiability["undetermined"]`` (:func:`~.least_squares.identifiability`):
        ``weights`` per parameter (a unit vector) and ``sd_log`` (None: not determined at all).
    log_scale : dict of str to bool
        Whether each parameter is fitted in its logarithm; the others are measured in their prior
        sd, and the warning names them.

    Returns
    -------
    str
        E.g. ``the data do not determine the combination -0.72 log k2 + 0.69 log k3 at all: there
        the answer comes from the prior``, or ``... the parameter onset at all: ...``.
    """
    terms = [(name, weight) for name, weight in direction["weights"].items()
             if abs(weight) >= 0.1]
    combination = " ".join(f"{'-' if weight < 0 else '+'} {abs(weight):.2f} "
                           f"{'log ' if log_scale.get(name, True) else ''}{name}"
                           for name, weight in terms).lstrip("+ ")
    if combination.startswith("- "):
        combination = "-" + combination[2:]
    linear = [name for name, _ in terms if not log_scale.get(name, True)]
    units = []
    if len(linear) < len(terms):
        units.append("log units")
    if linear:
        units.append(f"{' and '.join(linear)} in units of {'its' if len(linear) == 1 else 'their'}"
                     " prior sd")
    sd = direction["sd_log"]
    if len(terms) == 1:
        what = f"the parameter {terms[0][0]}"
        how = "at all" if sd is None else f"better than +-{sd:.3g} ({'in ' if linear else ''}" \
            f"{'units of its prior sd' if linear else 'log units'})"
    else:
        what = f"the combination {combination}"
        how = ("at all" + (f" ({units[-1]})" if linear else "") if sd is None
               else f"better than +-{sd:.3g} ({'; '.join(units)})")
    return f"the data do not determine {what} {how}: there the answer comes from the prior"


def run_checks(spec: FitSpec, prepared: PreparedProblem, least, posterior) -> list:
    """Every check of a finished fit (see the module docstring), in a fixed order: data (record
    length, sampling interval), least squares (bounds, trace residuals), posterior predictive
    (features targets, then traces), prior predictive.

    Returns
    -------
    list of twitchfit.results.summary.CheckResult
    """
    problem = prepared.problem
    return [*record_checks(prepared), *bound_checks(problem, least),
            *trace_residual_checks(prepared, least),
            *posterior_predictive_checks(problem, posterior),
            *trace_predictive_checks(problem, posterior, spec.mcmc.seed),
            *prior_predictive_checks(problem, spec.mcmc.seed)]


#: A least-squares prediction further than this many spreads from a features target is reported.
MISFIT_SD = 3.0


def _features_checks(problem: Problem, least) -> list[str]:
    """Warnings where the least-squares fit misses a features target by more than MISFIT_SD
    spreads."""
    if not problem.features:
        return []
    full = problem.full_parameters(least.values[None, :])
    out = []
    for target, predicted in zip(problem.features, problem.features_per_target(full)):
        quantities = [("t_c", target.t_c, target.t_c_sd),
                      ("t_half", target.t_half, target.t_half_sd)]
        if target.f_peak is not None:
            quantities.append(("f_peak", target.f_peak, target.f_peak_sd))
        for name, value, spread in quantities:
            model = float(np.ravel(predicted[name])[0])
            if HETEROGENEITY in full:  # the spread widened by the between-study sd
                spread = float(total_spreads([spread], [[model]], full[HETEROGENEITY])[0, 0])
            z = (model - value) / spread
            if abs(z) > MISFIT_SD:
                out.append(f"{target.label}: the fit misses {name} by {z:+.1f} spreads (predicted "
                           f"{model:.4g}, target {value:.4g} +- {spread:.3g}): the targets are not "
                           "consistent with each other or with the model")
    return out


def _noise_checks(prepared: PreparedProblem, least) -> list[str]:
    """Warnings about the noise model: untested choices and residual correlation it misses."""
    out = []
    for entry, trace in zip([e for e in prepared.targets if isinstance(e.get("noise"), dict)],
                            prepared.problem.traces):
        choice = entry["noise"]
        if choice["requested"] == "auto" and (choice["pre_stimulus_lag1"] is None
                                              or choice["n"] < AUTO_MIN_SAMPLES):
            out.append(f"{trace.label}: {choice['reason']}")
    problem = prepared.problem
    if "noise_ar1" in problem.varied_names:
        j = problem.varied_names.index("noise_ar1")
        parameter, value = problem.varied[j], float(least.values[j])
        if min(value - parameter.min, parameter.max - value) <= 1e-3:
            bounds = f"[{parameter.min:g}, {parameter.max:g}]"
            out.append(f"noise_ar1 = {value:.4f} at least squares is at its bound {bounds}: the "
                       "residuals are more strongly correlated than this AR(1) noise allows (a "
                       "misfit of the twitch, or slow drift); widen the bounds or down-sample the "
                       "trace")
    for check in least.residual_diagnostics:
        test = check["ljung_box"]
        if not check["passed"]:
            out.append(f"{check['target']}: the {check['noise_model']} noise model leaves "
                       f"correlated residuals (Ljung-Box Q {test['statistic']:.1f} on "
                       f"{test['dof']} dof, p {test['p_value']:.2g}; lag-1 autocorrelation of "
                       f"the {check['residuals']} {test['autocorrelation'][0]:.2f}): the "
                       "intervals are likely too narrow")
    return out

