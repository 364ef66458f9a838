"""The checked contents of a fit specification: frozen dataclasses, one per part of the spec file.

:func:`twitchfit.inputs.spec.load_spec` builds them; the schema with units is in that module's
docstring. Each has a plain-JSON ``summary()``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np

from ..model.base import ParameterInfo, TwitchModel
from ..model.vocabulary import NUISANCE_PARAMETERS
from .priors import Prior


def default_log_scale(info: ParameterInfo, lower: float) -> bool:
    """Whether a parameter is fitted in its logarithm: those its vocabulary entry marks so, and any
    whose lower bound is positive."""
    if not info.log_scale:
        return False
    return lower > 0.0 or info.positive


def parameter_vocabulary(model: TwitchModel) -> dict[str, ParameterInfo]:
    """Every parameter a spec of ``model`` may declare: the model's, then the fit's nuisance
    parameters."""
    return {info.name: info for info in (*model.parameters, *NUISANCE_PARAMETERS)}



def _json_float(value: float | None) -> float | None:
    """A float for JSON: ``None`` for None and for infinite bounds."""
    if value is None or not math.isfinite(value):
        return None
    return float(value)


# --------------------------------------------------------------------------------------------------
# Result types
# --------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Condition:
    """The experimental condition a spec describes (all optional).

    Attributes
    ----------
    muscle, species : str or None
        Free text.
    temperature_c : float or None
        Muscle temperature, degrees C.
    literature : str or None
        Id of a literature row (checked to exist) describing the same condition.
    """

    muscle: str | None = None
    species: str | None = None
    temperature_c: float | None = None
    literature: str | None = None

    def summary(self) -> dict:
        """Plain-JSON summary."""
        return {"muscle": self.muscle, "species": self.species, "temperature_c": self.temperature_c,
                "literature": self.literature}


@dataclass(frozen=True)
class FeaturesTarget:
    """Twitch times (and optionally the peak force) to fit.

    Attributes
    ----------
    t_c, t_c_sd : float, ms
        Contraction time (stimulus to peak) and its spread.
    t_half, t_half_sd : float, ms
        Half-relaxation time (peak to half peak on the decay) and its spread.
    f_peak, f_peak_sd : float or None
        Peak force and its spread, in the model's force unit; both or neither.
    literature : str or None
        The literature row id the times came from, if any.
    source : str or None
        That row's reference text.
    t_c_sd_origin, t_half_sd_origin : str
        ``"spec"`` when the spread was written in the spec, ``"literature"`` when it came from the
        table.
    label : str
        Where the target is in the spec (``targets[0]``), for messages.
    """

    t_c: float
    t_c_sd: float
    t_half: float
    t_half_sd: float
    f_peak: float | None = None
    f_peak_sd: float | None = None
    literature: str | None = None
    source: str | None = None
    t_c_sd_origin: str = "spec"
    t_half_sd_origin: str = "spec"
    label: str = "features"
    kind: ClassVar[str] = "features"

    def values(self) -> np.ndarray:
        """Observed values, in the order t_c, t_half[, f_peak]."""
        out = [self.t_c, self.t_half] + ([self.f_peak] if self.f_peak is not None else [])
        return np.asarray(out, dtype=float)

    def spreads(self) -> np.ndarray:
        """Spreads in the same order as :meth:`values`."""
        out = [self.t_c_sd, self.t_half_sd] + ([self.f_peak_sd] if self.f_peak is not None else [])
        return np.asarray(out, dtype=float)

    def summary(self) -> dict:
        """Plain-JSON summary (times in ms)."""
        return {"kind": self.kind, "t_c": self.t_c, "t_c_sd": self.t_c_sd, "t_half": self.t_half,
                "t_half_sd": self.t_half_sd, "f_peak": self.f_peak, "f_peak_sd": self.f_peak_sd,
                "literature": self.literature, "source": self.source,
                "t_c_sd_origin": self.t_c_sd_origin, "t_half_sd_origin": self.t_half_sd_origin}


@dataclass(frozen=True)
class TraceTarget:
    """A recorded force or calcium time course to fit.

    Attributes
    ----------
    path : pathlib.Path
        The record, absolute (resolved against the spec file's folder); it exists.
    path_text : str
        The path as written in the spec.
    format : str
        ``"csv"`` or ``"ddf"``.
    time_column, signal_column : str or None
        CSV columns of time and signal (None for DDF).
    stimulus_column : str or None
        CSV column marking the stimulus, if any.
    channel : str or None
        DDF channel name, if given.
    time_unit : str
        Unit of the record's time, ``"ms"`` or ``"s"``.
    signal : str
        ``"force"`` or ``"calcium"``.
    stimulus_time : float or None
        Stimulus time, ms on the record's clock.
    window : (float, float) or None
        Fitted span, ms after the stimulus, ``start < end``.
    read_window : (float, float) or None
        The rows read from the file, ms after its first stimulus, ``start < 0 < end``, holding
        ``window``; None reads every row.
    downsample : int
        Keep every ``downsample``-th sample (>= 1).
    noise_sd : float or None
        Known noise standard deviation, signal units; None to fit the ``noise_sd`` parameter. For
        AR(1) noise, the standard deviation of the innovations.
    signal_unit : str or None
        Physical unit of a CSV signal column (one of the signal kind's units); None to take it from
        the column name's ``(unit)`` suffix, else ``"unspecified"``. Always None for DDF, whose
        calibration table gives the unit.
    noise : str
        The noise model: ``"white"``, ``"ar1"``, ``"ar"`` or ``"auto"`` (chosen from the
        pre-stimulus segment when the data are read, see :mod:`twitchfit.fit.noise`).
    noise_order : int or None
        The order p of AR(p) noise (``noise = "ar"`` or ``"auto"``); None: chosen by AIC.
    normalise : str or None
        ``"stress"``: fit the force over the cross-sectional area, kPa
        (:func:`twitchfit.inputs.traces.normalise.to_stress`); None: the force as recorded.
    reference_area_mm2 : float or None, mm^2
        The cross-sectional area of a CSV target with ``normalise = "stress"`` (a ``.ddf`` file's
        header gives its own).
    stimuli : tuple of float or None, ms
        Stimulus times after the first (0 first): a pulse train fitted as the model's response to
        all of them; None: the file's stimulus markers.
    """

    path: Path
    path_text: str
    format: str
    time_unit: str
    signal: str
    time_column: str | None = None
    signal_column: str | None = None
    stimulus_column: str | None = None
    channel: str | None = None
    stimulus_time: float | None = None
    window: tuple[float, float] | None = None
    read_window: tuple[float, float] | None = None
    downsample: int = 1
    noise_sd: float | None = None
    signal_unit: str | None = None
    noise: str = "auto"
    noise_order: int | None = None
    normalise: str | None = None
    reference_area_mm2: float | None = None
    stimuli: tuple | None = None
    kind: ClassVar[str] = "trace"

    @property
    def fits_noise(self) -> bool:
        """True when the noise sd is a fitted parameter (``noise_sd`` omitted)."""
        return self.noise_sd is None

    def summary(self) -> dict:
        """Plain-JSON summary (``noise_order`` only where given)."""
        out = {"kind": self.kind, "path": str(self.path), "path_text": self.path_text,
                "format": self.format, "time_column": self.time_column,
                "signal_column": self.signal_column, "stimulus_column": self.stimulus_column,
                "channel": self.channel, "time_unit": self.time_unit, "signal": self.signal,
                "stimulus_time": self.stimulus_time,
                "window": None if self.window is None else list(self.window),
                "downsample": self.downsample, "noise_sd": self.noise_sd,
                "signal_unit": self.signal_unit, "noise": self.noise,
                # Only where set, so the summaries of targets without them are as before.
                **({} if self.read_window is None else {"read_window": list(self.read_window)}),
                **({} if self.normalise is None else {
                    "normalise": self.normalise, "reference_area_mm2": self.reference_area_mm2})}
        if self.noise_order is not None:
            out["noise_order"] = self.noise_order
        if self.stimuli is not None:
            out["stimuli"] = list(self.stimuli)
        return out


@dataclass(frozen=True)
class ParameterSpec:
    """One parameter's initial value, bounds, whether it varies, and its prior.

    Attributes
    ----------
    name : str
        One of :func:`parameter_vocabulary`.
    value : float
        Initial value (the fixed value when ``vary`` is False), in ``unit``.
    min, max : float
        Bounds, ``min < max``; ``-inf``/``inf`` for a fixed parameter declared without bounds.
    vary : bool
        Whether the fit adjusts it.
    prior : Prior or None
        Its prior; None only for a fixed parameter declared without one.
    prior_defaulted : bool
        True when no prior was written and the uniform prior over ``[min, max]`` was used.
    unit : str
        The parameter's unit.
    log_scale : bool
        Whether the fit works in its logarithm (:func:`default_log_scale`).
    """

    name: str
    value: float
    min: float
    max: float
    vary: bool
    prior: Prior | None = None
    prior_defaulted: bool = False
    unit: str = ""
    log_scale: bool = True

    @property
    def coordinate_bounds(self) -> tuple[float, float]:
        """Bounds in the fitting coordinate (``log`` of the bounds where ``log_scale``)."""
        if self.log_scale:
            return (math.log(self.min) if self.min > 0 else -math.inf,
                    math.log(self.max) if math.isfinite(self.max) else math.inf)
        return self.min, self.max

    def summary(self) -> dict:
        """Plain-JSON summary (infinite bounds as None)."""
        return {"name": self.name, "value": self.value, "min": _json_float(self.min),
                "max": _json_float(self.max), "vary": self.vary, "unit": self.unit,
                "prior": None if self.prior is None else self.prior.summary(),
                "prior_defaulted": self.prior_defaulted}


@dataclass(frozen=True)
class Mechanics:
    """Constants for the viscoelastic reading of the fitted rates
    (:mod:`twitchfit.model.mechanics`).

    Attributes
    ----------
    stiffness : float
        Series stiffness ``k``, force per length.
    dforce_dcalcium : float
        ``dF/dC``, force per calcium unit.
    """

    stiffness: float
    dforce_dcalcium: float

    def summary(self) -> dict:
        """Plain-JSON summary."""
        return {"stiffness": self.stiffness, "dforce_dcalcium": self.dforce_dcalcium}


@dataclass(frozen=True)
class LeastSquaresSettings:
    """Settings of the least-squares stage.

    Attributes
    ----------
    method : str
        An lmfit method name (:data:`LEAST_SQUARES_METHODS`).
    n_starts : int
        Number of seeded starts inside the bounds (>= 1).
    seed : int
        Seed of the start points (>= 0).
    """

    method: str = "least_squares"
    n_starts: int = 8
    seed: int = 1

    def summary(self) -> dict:
        """Plain-JSON summary."""
        return {"method": self.method, "n_starts": self.n_starts, "seed": self.seed}


@dataclass(frozen=True)
class McmcSettings:
    """Settings of the emcee sampling stage.

    Attributes
    ----------
    nwalkers : int
        Number of walkers; even and at least twice the number of varied parameters.
    max_steps : int
        Largest number of steps per walker.
    seed : int
        Seed of the sampler (>= 0).
    min_tau_multiple : float
        Converged when the chain is longer than this many integrated autocorrelation times ...
    tau_rtol : float
        ... and the autocorrelation time estimate changed by less than this fraction since the last
        check.
    check_every : int
        Steps between convergence checks (<= max_steps).
    progress : bool
        Whether to show a progress bar.
    moves : str
        emcee's moves, a set of :data:`twitchfit.fit.moves.MOVE_SETS`: ``"stretch"`` or
        ``"de_snooker"``.
    """

    nwalkers: int = 32
    max_steps: int = 20000
    seed: int = 1234
    min_tau_multiple: float = 50.0
    tau_rtol: float = 0.01
    check_every: int = 500
    progress: bool = True
    moves: str = "stretch"

    def summary(self) -> dict:
        """Plain-JSON summary."""
        return {"nwalkers": self.nwalkers, "max_steps": self.max_steps, "seed": self.seed,
                "min_tau_multiple": self.min_tau_multiple, "tau_rtol": self.tau_rtol,
                "check_every": self.check_every, "progress": self.progress,
                "moves": self.moves}


@dataclass(frozen=True)
class FitSpec:
    """A checked fit specification (see the module docstring for the file format).

    Attributes
    ----------
    name : str
        Short name, safe as a folder name.
    title : str
        Human-readable title.
    model : str
        The model (``"biomimetic"``).
    description : str or None
        Free text.
    condition : Condition
        The experimental condition (all fields None if the spec has no ``[condition]``).
    targets : tuple of FeaturesTarget or TraceTarget
        What to fit, in file order (at least one).
    parameters : dict of str to ParameterSpec
        The declared parameters, in file order.
    constraints : tuple of str
        Order constraint: ``constraints[0] >= constraints[1] >= ...`` (empty when none).
    mechanics : Mechanics or None
        Constants for the viscoelastic reading, if given.
    least_squares : LeastSquaresSettings
    mcmc : McmcSettings
    path : pathlib.Path
        The spec file, absolute.
    sha256 : str
        SHA-256 of the spec file's bytes, hex.
    temperature : twitchfit.inputs.spec_conditions.TemperatureSpec or None
        The temperature model of a multi-condition spec (``[temperature]``), else None.
    pooling : twitchfit.inputs.spec_pooling.PoolingSpec or None
        How the rates are pooled across recordings (``[pooling]``), else None.
    per_condition : twitchfit.inputs.spec_per_condition.PerConditionSpec or None
        The parameters with a copy per target, temperature or recording (``per``), else None.
    """

    name: str
    title: str
    model: str
    description: str | None
    condition: Condition
    targets: tuple
    parameters: dict
    constraints: tuple[str, ...]
    mechanics: Mechanics | None
    least_squares: LeastSquaresSettings
    mcmc: McmcSettings
    path: Path
    sha256: str
    temperature: object = None
    pooling: object = None
    per_condition: object = None

    @property
    def varied(self) -> tuple[str, ...]:
        """Names of the varied parameters, in file order."""
        return tuple(name for name, parameter in self.parameters.items() if parameter.vary)

    @property
    def n_varied(self) -> int:
        """Number of varied parameters."""
        return len(self.varied)

    @property
    def features_targets(self) -> tuple[FeaturesTarget, ...]:
        """The features targets, in file order."""
        return tuple(target for target in self.targets if isinstance(target, FeaturesTarget))

    @property
    def trace_targets(self) -> tuple[TraceTarget, ...]:
        """The trace targets, in file order."""
        return tuple(target for target in self.targets if isinstance(target, TraceTarget))

    def summary(self) -> dict:
        """Plain-JSON summary of the whole spec."""
        return {
            "name": self.name, "title": self.title, "model": self.model,
            "description": self.description, "condition": self.condition.summary(),
            "targets": [target.summary() for target in self.targets],
            "parameters": {name: parameter.summary()
                           for name, parameter in self.parameters.items()},
            "varied": list(self.varied), "constraints": {"order": list(self.constraints)},
            "mechanics": None if self.mechanics is None else self.mechanics.summary(),
            "least_squares": self.least_squares.summary(), "mcmc": self.mcmc.summary(),
            "path": str(self.path), "sha256": self.sha256,
            # Only in multi-condition specs, so every other summary is as before.
            **({} if self.temperature is None else {"temperature": self.temperature.summary()}),
            **({} if self.pooling is None else {"pooling": self.pooling.summary()}),
            **({} if self.per_condition is None
               else {"per_condition": self.per_condition.summary()}),
        }
