"""Fit specifications: one TOML file per fit, read and checked into frozen dataclasses.

:func:`load_spec` reads a spec file, checks every part of it and returns a :class:`FitSpec`. Nothing
is repaired or guessed: unknown keys, wrong types, missing required keys and inconsistent values
raise :class:`~twitchfit.errors.SpecError` naming the spec file, the key (e.g.
``parameters.k1.min``) and the value. The keys each table accepts are those of
:data:`twitchfit.inputs.spec_schema.SPEC_KEYS`, which also makes the reference ``docs/spec.md``
(:mod:`twitchfit.inputs.spec_reference`). The schema, with units (time in ms, rates in 1/ms)::

    name = "frog_tibialis_10C"            # required, [A-Za-z0-9_.-]+ (the output folder's name)
    title = "Frog anterior tibialis, 10 C" # required
    model = "biomimetic"                  # required; a registered model (twitchfit.model.registry)
    description = "..."                   # optional

    [condition]                           # optional, all keys optional
    muscle = "anterior tibialis"          # text
    species = "frog"                      # text
    temperature_c = 10.0                  # degrees C
    literature = "<id>"                   # a literature row id (checked)

    [[targets]]                           # one or more targets
    kind = "features"                     # twitch times, ms (and optionally the peak force)
    t_c = 36.2                            # with t_c_sd, t_half, t_half_sd: all required ...
    t_c_sd = 0.5
    t_half = 58.4
    t_half_sd = 0.5
    f_peak = 1.0                          # optional, with f_peak_sd (both or neither)
    f_peak_sd = 0.05
    # ... or literature = "<id>" instead of t_c and t_half: the times and spreads come from the
    # literature table; t_c_sd / t_half_sd, if given, override or fill in the table's spreads.

    [[targets]]
    kind = "trace"                        # a recorded force or calcium time course
    path = "../data/trace.csv"            # required; relative to the spec file's folder
    format = "csv"                        # required: "csv" or "ddf"
    time_column = "time_ms"               # csv: required; not allowed for ddf
    signal_column = "force"               # csv: required; not allowed for ddf
    stimulus_column = "stimulus"          # csv: optional; not allowed for ddf
    channel = "AI1"                       # ddf: optional; not allowed for csv
    time_unit = "ms"                      # csv: required, "ms" or "s"; not allowed for ddf (its
                                          # header Sample Frequency sets the clock)
    signal_unit = "mN"                    # csv: optional, a unit of the signal kind (FORCE_UNITS
                                          # or CALCIUM_UNITS); by default the "(unit)" or "[unit]"
                                          # suffix of signal_column ("force (mN)"), else
                                          # unspecified; both given must agree. Not for ddf (its
                                          # calibration table has the unit)
    signal = "force"                      # required: "force" or "calcium"
    stimulus_time = 20.0                  # optional, ms on the record's clock
    window = [0.0, 400.0]                 # optional, ms after the stimulus, start < end; a window
                                          # past the record is clipped to it (with a warning)
    downsample = 1                        # optional, positive integer (default 1)
    noise_sd = 0.01                       # optional, > 0, signal units; omit to fit the noise
                                          # (then a noise_sd parameter must be declared); for
                                          # AR(1) and AR(p) noise the sd of the innovations
    noise = "auto"                        # optional, "white" | "ar1" | "ar" | "auto" (default
                                          # "auto")
    noise_order = 12                      # optional, 1..40, with noise "ar" or "auto": the AR(p)
                                          # order (default: by AIC)
    normalise = "stress"                  # optional, force only: fit force / cross-sectional area
                                          # in kPa (1 mN/mm^2); the area is a ddf header's
                                          # Reference Area (NaN there is an error) or, for csv,
    reference_area_mm2 = 1.5              # csv only, mm^2, > 0, required with normalise; noise_sd,
                                          # baseline and amplitude are then in kPa too

    [parameters.k1]                       # one table per parameter
    value = 0.1578                        # required; initial (or fixed) value
    min = 0.001                           # required when varied; optional when vary = false
    max = 10.0                            # required when varied; optional when vary = false
    vary = true                           # optional, default true
    prior = { dist = "lognormal", median = 0.1578, sigma = 0.5 }   # optional, see
                                                                   # twitchfit.inputs.priors

    [constraints]                         # optional
    order = ["k1", "k2", "k3"]            # k1 >= k2 >= k3; varied rates only, no repeats

    [temperature]                         # optional: a multi-condition fit (spec_conditions)
    reference_c = 10.0                    # required, degrees C: the declared rates are at T_ref
    form = "q10"                          # optional, "q10" | "arrhenius" (default "q10")
    rates = ["k1", "k2", "k3"]            # optional, default every varied rate (unit 1/ms)
    shared = false                        # optional: one coefficient (q10) for every rate
    # each rate's coefficient is a parameter, [parameters.q10_k1] ... (activation_energy_k1 ...,
    # kJ/mol, for "arrhenius"); each target gives temperature_c (a literature target defaults to
    # the middle of its row's range)

    [pooling]                             # optional: several recordings (spec_pooling)
    mode = "partial"                      # required, "partial" | "none" | "complete"
    rates = ["k1", "k2", "k3"]            # optional, default every varied rate (unit 1/ms)
    spread_prior_sd = 0.3                 # optional, log units: half-normal scale of each spread
    # each target gives recording = "twitch_1" (an id)

    [mechanics]                           # optional; both keys required when present
    stiffness = 1.0                       # series stiffness k, force per length, > 0
    dforce_dcalcium = 2.0                 # dF/dC, force per calcium unit, > 0

    [least_squares]                       # optional, defaults shown
    method = "least_squares"              # an lmfit method (LEAST_SQUARES_METHODS)
    n_starts = 8                          # seeded multi-start inside the bounds, >= 1
    seed = 1

    [mcmc]                                # optional, defaults shown
    nwalkers = 32                         # even and >= 2 x the number of varied parameters
    max_steps = 20000
    seed = 1234
    min_tau_multiple = 50                 # chain longer than this many autocorrelation times ...
    tau_rtol = 0.01                       # ... and tau changed by less than this fraction
    check_every = 500                     # steps between convergence checks, <= max_steps
    progress = true
    moves = "stretch"                     # emcee's moves: "stretch" or "de_snooker"

Ranges. Every numeric setting lies in a range, checked when the spec is read (:data:`RANGES`, by
key; far wider than any experiment needs, so that only a slip of the keyboard reaches an end):
``t_c``, ``t_half`` 1e-3..1e6 ms and their spreads 1e-6..1e6 ms; ``f_peak``, ``f_peak_sd``,
``noise_sd``, ``stiffness``, ``dforce_dcalcium`` 1e-12..1e12 (their units); ``temperature_c``
-50..100 degrees C; ``stimulus_time`` -1e9..1e9 ms; ``window`` -1e6..1e6 ms; ``downsample``
1..10**6; ``reference_area_mm2`` 1e-6..1e6 mm^2; a parameter's ``value``, ``min`` and ``max`` and a
prior's arguments -1e12..1e12, and for a positive parameter (sampled in its logarithm), ``sigma``,
``median`` and a log-uniform ``lower`` at least 1e-12 (:data:`SMALLEST_POSITIVE`); a log-normal
``sigma`` at most 20; ``n_starts`` 1..1000; ``seed`` 0..2**32 - 1 (numpy's range); ``nwalkers``
2..1024; ``max_steps`` and ``check_every`` 1..10**7 and ``nwalkers * max_steps`` at most 10**8 (the
chain is held in memory); ``min_tau_multiple`` 1..10**4; ``tau_rtol`` 1e-6..1; ``title``,
``condition.muscle`` and ``condition.species`` at most 200 characters, ``description`` at most
10,000.

Parameters (:func:`parameter_vocabulary`: the model's, then the nuisance parameters). For the
``biomimetic`` model: ``k1 k1_star k2 k2_star k3`` (1/ms) and ``p0``
(dimensionless); ``amplitude = p0 k1_star k2_star`` (1/ms**2 times the unit of p0, the only
combination of the three that the force identifies); the nuisance parameters ``onset`` (ms),
``baseline``, ``scale`` and ``noise_sd`` (signal units). Rules checked besides the per-key ones:

- The model's own rules (:meth:`twitchfit.model.base.TwitchModel.check_declared`); for the cascade:
  ``k1``, ``k2`` and ``k3`` must be declared; so must ``k1_star``, ``k2_star`` and ``p0`` unless
  ``amplitude`` is declared, in which case none of the three may vary (they would be unidentifiable)
  and only a calcium trace target still needs ``p0`` and ``k1_star``.
- Rates, ``p0``, ``amplitude``, ``scale`` and ``noise_sd`` are positive (the fit works in their
  logarithm): their ``min`` (or, for a fixed parameter without bounds, their value) must be > 0.
  ``min < max`` and ``min <= value <= max``.
- A varied parameter without a prior gets ``uniform`` over ``[min, max]``, recorded with
  ``prior_defaulted = True``; the fit says so in its warnings (:mod:`twitchfit.fit.assumptions`,
  as it does for interchangeable rates left out of ``[constraints] order``). A prior's support
  must contain the value and overlap the bounds.
- At least one parameter varies; ``baseline`` and ``scale`` may only vary when there is a trace
  target, and ``noise_sd`` only when some trace target omits ``noise_sd``. ``onset`` may vary with
  features targets alone: their t_c counts from the stimulus, so it includes the electromechanical
  latency, and the reachability check allows for it (:mod:`twitchfit.fit.pipeline`).
- The order constraint holds at the initial values.

Noise of a trace target (:mod:`twitchfit.fit.noise`). ``noise = "white"``: independent Gaussian
noise of sd ``noise_sd``. ``noise = "ar1"``: stationary AR(1) noise ``e_t = noise_ar1 e_{t-1} +
noise_sd eps_t``; ``noise_sd`` is then the sd of the *innovations* (the noise's own sd is
``noise_sd / sqrt(1 - noise_ar1^2)``) and ``noise_ar1`` (dimensionless, per sample of the fitted
trace, after any down-sampling) is a nuisance parameter shared by every AR(1) trace. ``noise =
"auto"`` (the default) chooses when the data are read: white only when the pre-stimulus segment's
lag-1 autocorrelation ``r1`` is consistent with zero (``|r1| < 2.5 / sqrt(n)``, n pre-stimulus
samples at the fit's resolution), AR(1) otherwise, and AR(p) where the segment has at least 200
samples and AR(1) leaves it correlated (Ljung-Box, :func:`twitchfit.fit.noise.choose_noise_model`);
with fewer than 10 pre-stimulus samples it assumes white noise and says so. ``noise = "ar"``:
stationary AR(p) noise whose coefficients are estimated from the pre-stimulus segment (Burg, the
order by AIC or ``noise_order = p``, 1..40) and held fixed; ``noise_sd`` is its innovation sd.
The choice and its reason are recorded per target in ``summary.json`` (``targets[i].noise``).
``[parameters.noise_ar1]`` may be declared (bounds within
(-1, 1); ``vary = false`` fixes the coefficient); where an AR(1) trace needs it and it is not
declared, it is added with a uniform(-0.99, 0.99) prior (flat on the stationary region: no
preference for any correlation) and the pre-stimulus r1 as its starting value, recorded in the
summary's parameters with ``prior_defaulted = true``. Where ``auto`` chose white noise for every
trace, a declared ``noise_ar1`` is not fitted (the choice's reason says so). A varied ``noise_ar1``
with every trace target ``noise = "white"`` (or none) is an error.
"""
from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
import stat
import tomllib
from pathlib import Path

from ..checks import check_integer, check_number
from ..errors import DataError, SpecError, SpecErrors, TwitchfitError
from ..files import reserved_name_reason, resolve_path
from ..model.base import ModelDefinitionError, ParameterInfo, TwitchModel
from ..model.registry import get_model, model_names
from ..model.vocabulary import AR_MAX_ORDER, HETEROGENEITY_PRIOR_SCALE, NOISE_MODELS
from .priors import TruncNormalPrior, UniformPrior, make_prior
from .spec_conditions import check_coefficients, read_temperature
from .spec_per_condition import read_per_condition
from .spec_pooling import read_pooling
from .spec_schema import section_keys
from .spec_types import (
    Condition,
    FeaturesTarget,
    FitSpec,
    LeastSquaresSettings,
    McmcSettings,
    Mechanics,
    ParameterSpec,
    TraceTarget,
    default_log_scale,
    parameter_vocabulary,
)

__all__ = ["Condition", "FeaturesTarget", "FitSpec", "LeastSquaresSettings", "McmcSettings",
           "Mechanics", "ParameterSpec", "TraceTarget", "default_log_scale", "load_spec",
           "parameter_vocabulary"]


#: lmfit minimisation methods a spec may name (those that need no user-supplied Jacobian or Hessian;
#: ``emcee`` is excluded, sampling is configured in ``[mcmc]``).
LEAST_SQUARES_METHODS = (
    "least_squares", "leastsq", "nelder", "powell", "lbfgsb", "cg", "bfgs", "tnc", "cobyla",
    "slsqp", "trust-constr", "differential_evolution", "basinhopping", "ampgo", "shgo",
    "dual_annealing",
)

#: emcee's move sets a spec may name (``[mcmc] moves``; built by :mod:`twitchfit.fit.moves`).
MCMC_MOVES = ("stretch", "de_snooker")

#: Allowed spec file name / output folder name characters.
NAME_PATTERN = re.compile(r"[A-Za-z0-9_.-]+")

_TOP_KEYS = section_keys("")
_CONDITION_KEYS = section_keys("condition")
_FEATURES_KEYS = section_keys("targets.features")
_TRACE_KEYS = section_keys("targets.trace")
_CSV_ONLY_KEYS = ("time_column", "signal_column", "stimulus_column", "time_unit", "signal_unit",
                  "reference_area_mm2")
#: What ``normalise`` may ask for (:mod:`twitchfit.inputs.traces.normalise`).
_NORMALISATIONS = ("stress",)
_DDF_ONLY_KEYS = ("channel",)
_PARAMETER_KEYS = section_keys("parameters.NAME")
_CONSTRAINT_KEYS = section_keys("constraints")
_MECHANICS_KEYS = section_keys("mechanics")
_LEAST_SQUARES_KEYS = section_keys("least_squares")
_MCMC_KEYS = section_keys("mcmc")
_TARGET_KINDS = ("features", "trace")
_TRACE_FORMATS = ("csv", "ddf")
_TIME_UNITS = ("ms", "s")
_SIGNALS = ("force", "calcium")
_MISSING = object()


#: The range of every numeric spec setting, by key (the last part of the dotted key; ``value``,
#: ``min`` and ``max`` are a parameter's): ``(lowest, highest, unit, why)``, both ends allowed.
#: Checked when the spec is read, so that a typing slip (a missing decimal point, an exponent too
#: many) is one line naming the key instead of an overflow, a seed numpy refuses, an array too large
#: to allocate or a run without end. Every range is far wider than any muscle experiment needs.
RANGES = {
    "t_c": (1e-3, 1e6, "ms", "a twitch time from 1 us to 1000 s"),
    "t_half": (1e-3, 1e6, "ms", "a twitch time from 1 us to 1000 s"),
    "t_c_sd": (1e-6, 1e6, "ms", "a spread of a twitch time, > 0 and at most 1000 s"),
    "t_half_sd": (1e-6, 1e6, "ms", "a spread of a twitch time, > 0 and at most 1000 s"),
    "f_peak": (1e-12, 1e12, "force units", "a peak force in any unit from pN to GN"),
    "f_peak_sd": (1e-12, 1e12, "force units", "a spread of the peak force"),
    "temperature_c": (-50.0, 100.0, "degrees C", "beyond where any muscle works"),
    "stimulus_time": (-1e9, 1e9, "ms", "a time on the record's clock, within 11 days"),
    "window": (-1e6, 1e6, "ms", "a time after the stimulus, within 1000 s"),
    "read_window": (-1e6, 1e6, "ms", "a time after the stimulus, within 1000 s"),
    "downsample": (1, 1_000_000, "", "a factor of the sample spacing"),
    "noise_sd": (1e-12, 1e12, "signal units", "a noise level in any unit"),
    "reference_area_mm2": (1e-6, 1e6, "mm^2", "a cross-sectional area from 1 um^2 to 1 m^2"),
    "value": (-1e12, 1e12, "", "a parameter value in its unit (1/ms for rates)"),
    "min": (-1e12, 1e12, "", "a parameter bound in its unit (1/ms for rates)"),
    "max": (-1e12, 1e12, "", "a parameter bound in its unit (1/ms for rates)"),
    "stiffness": (1e-12, 1e12, "force per length", "a series stiffness in any unit"),
    "dforce_dcalcium": (1e-12, 1e12, "force per calcium unit", "a gain in any unit"),
    "n_starts": (1, 1000, "", "each start is a whole least-squares fit"),
    "seed": (0, 2**32 - 1, "", "numpy's seed range"),
    "nwalkers": (2, 1024, "", "a few times the number of varied parameters is enough"),
    "max_steps": (1, 10_000_000, "", "steps per walker; convergence takes thousands"),
    "check_every": (1, 10_000_000, "", "steps between convergence checks"),
    "min_tau_multiple": (1.0, 10_000.0, "", "autocorrelation times; 50 is usual"),
    "tau_rtol": (1e-6, 1.0, "", "a relative change of the autocorrelation time"),
}
#: The smallest magnitude of a positive parameter's value and bounds, and of a prior's positive
#: arguments (``sigma``, ``median``, a log-uniform ``lower``): their logarithm is sampled.
SMALLEST_POSITIVE = 1e-12
#: The largest ``sigma`` of a log-normal prior (of log x): e^20 is a factor of 5e8 per sd.
LOGNORMAL_SIGMA_MAX = 20.0
#: The largest chain, walkers x steps (1e8 x 8 bytes per parameter: about 0.8 GB per parameter).
MAX_WALKER_STEPS = 100_000_000
#: The longest title, muscle and species text, and description, characters.
MAX_TITLE_CHARS = 200
MAX_DESCRIPTION_CHARS = 10_000


# --------------------------------------------------------------------------------------------------
# Reading helpers: each names the file and the dotted key on failure
# --------------------------------------------------------------------------------------------------
def _type_name(value) -> str:
    if isinstance(value, dict):
        return "table"
    if isinstance(value, list):
        return "array"
    return type(value).__name__


class _Reader:
    """Checks values of one spec file; every failure raises SpecError naming the file, and
    :meth:`attempt` keeps failures so that :func:`load_spec` reports all of them at once."""

    def __init__(self, file: str):
        self.file = file
        self.literature = None  # the literature table, read on first use
        self.kept = []  # errors found by attempt(), raised together by raise_kept()

    def fail(self, message: str, where: str, value=None):
        raise SpecError(message, file=self.file, field=where, value=value)

    @staticmethod
    def key(where: str, name: str) -> str:
        return name if not where else f"{where}.{name}"

    def check_keys(self, table: dict, allowed, where: str, what: str) -> None:
        """Fail naming every key of ``table`` not in ``allowed`` (all of them, in one error)."""
        unknown = [SpecError(f"unknown key {name!r} (= {value!r}) in {what}; allowed keys: "
                             f"{', '.join(allowed)}", file=self.file,
                             field=self.key(where, name), value=value)
                   for name, value in table.items() if name not in allowed]
        if unknown:
            raise unknown[0] if len(unknown) == 1 else SpecErrors(unknown)

    def attempt(self, read, *arguments):
        """``read(*arguments)``, or :data:`_FAILED` with its error kept for :meth:`raise_kept`,
        so that one reading reports every problem of the sections that do not depend on each
        other."""
        try:
            return read(*arguments)
        except TwitchfitError as error:
            self.kept.append(error)
            return _FAILED

    def raise_kept(self) -> None:
        """Raise the errors :meth:`attempt` kept: the one as it is, several as
        :class:`~twitchfit.errors.SpecErrors`."""
        if len(self.kept) == 1:
            raise self.kept[0]
        if self.kept:
            raise SpecErrors(self.kept)

    def table(self, parent: dict, name: str, where: str, *, required: bool = False):
        """A sub-table, or None when absent and not required."""
        key = self.key(where, name)
        if name not in parent:
            if required:
                self.fail(f"missing required table [{key}]", key)
            return None
        value = parent[name]
        if not isinstance(value, dict):
            self.fail(f"must be a table, got {value!r} ({_type_name(value)})", key, value)
        return value

    def get(self, table: dict, name: str, where: str, required: bool, default):
        if name in table:
            return table[name]
        if required:
            self.fail(f"missing required key {name!r}", self.key(where, name))
        return default

    def number(self, table: dict, name: str, where: str, *, required: bool = True, default=None,
               positive: bool = False) -> float | None:
        """A finite number (int or float, not bool), converted to float."""
        value = self.get(table, name, where, required, _MISSING)
        if value is _MISSING:
            return default
        return self.as_number(value, self.key(where, name), positive=positive)

    def as_number(self, value, key: str, *, positive: bool = False) -> float:
        """A finite number at ``key`` (:func:`twitchfit.checks.check_number`), as a float, within
        its :data:`RANGES` entry."""
        number = check_number(value, key, positive=positive, file=self.file, error=SpecError)
        self.within(number, key)
        return number

    def within(self, value, key: str) -> None:
        """Fail unless ``value`` lies in the :data:`RANGES` entry of the last part of ``key``."""
        entry = RANGES.get(re.sub(r"\[\d+\]$", "", key).rsplit(".", 1)[-1])
        if entry is not None and not entry[0] <= value <= entry[1]:
            low, high, unit, why = (f"{bound:g}" if isinstance(bound, float) else bound
                                    for bound in entry)
            self.fail(f"must be between {low} and {high}{' ' + unit if unit else ''} ({why}), "
                      f"got {value!r}", key, value)

    def text(self, value: str, key: str, limit: int) -> str:
        """Fail if the text ``value`` is longer than ``limit`` characters."""
        if len(value) > limit:
            self.fail(f"must be at most {limit} characters, got {len(value)}", key,
                      value[:40] + "...")
        return value

    def integer(self, table: dict, name: str, where: str, *, default: int,
                minimum: int | None = None) -> int:
        """An integer (not bool, not float), optionally at least ``minimum``."""
        value = self.get(table, name, where, False, default)
        number = check_integer(value, self.key(where, name), minimum=minimum, file=self.file,
                               error=SpecError)
        self.within(number, self.key(where, name))
        return number

    def boolean(self, table: dict, name: str, where: str, *, default: bool) -> bool:
        key = self.key(where, name)
        value = self.get(table, name, where, False, default)
        if not isinstance(value, bool):
            self.fail(f"must be true or false, got {value!r} ({_type_name(value)})", key, value)
        return value

    def string(self, table: dict, name: str, where: str, *, required: bool = True, default=None,
               choices=None) -> str | None:
        """A non-empty string, optionally one of ``choices``."""
        key = self.key(where, name)
        value = self.get(table, name, where, required, _MISSING)
        if value is _MISSING:
            return default
        if not isinstance(value, str):
            self.fail(f"must be a string, got {value!r} ({_type_name(value)})", key, value)
        if choices is not None and value not in choices:
            allowed = ", ".join(repr(choice) for choice in choices)
            self.fail(f"must be one of {allowed}, got {value!r}", key, value)
        if not value.strip():
            self.fail(f"must not be empty, got {value!r}", key, value)
        return value


# --------------------------------------------------------------------------------------------------
# Sections
# --------------------------------------------------------------------------------------------------
def _literature_row(reader: _Reader, row_id, where: str):
    """The literature row ``row_id``; SpecError naming the spec file and ``where`` if unknown."""
    from .literature import get_literature_row, load_literature  # lazy: pandas only when needed

    if not isinstance(row_id, str):
        reader.fail(f"must be a literature row id (a string), got {row_id!r} "
                    f"({_type_name(row_id)})",
                    where, row_id)
    try:
        if reader.literature is None:  # read the table once per spec
            reader.literature = load_literature()
        return get_literature_row(row_id, reader.literature)
    except DataError as error:
        reader.fail(f"literature id {row_id!r} cannot be used: {error.one_line()}", where, row_id)


def _read_condition(reader: _Reader, data: dict) -> Condition:
    table = reader.table(data, "condition", "")
    if table is None:
        return Condition()
    reader.check_keys(table, _CONDITION_KEYS, "condition", "[condition]")
    literature = None
    if "literature" in table:
        literature = table["literature"]
        _literature_row(reader, literature, "condition.literature")
    for name in ("muscle", "species"):
        if isinstance(table.get(name), str):
            reader.text(table[name], f"condition.{name}", MAX_TITLE_CHARS)
    return Condition(
        muscle=reader.string(table, "muscle", "condition", required=False),
        species=reader.string(table, "species", "condition", required=False),
        temperature_c=reader.number(table, "temperature_c", "condition", required=False),
        literature=literature,
    )


def _literature_value(row, column: str) -> float | None:
    """A numeric cell of a literature row as a float, None when empty (NaN)."""
    value = row[column]
    try:
        number = float(value)
    except (TypeError, ValueError):
        return None
    return number if math.isfinite(number) else None


def _cell_text(value: float | None) -> str:
    """A literature cell for a message: ``empty`` or the number."""
    return "empty" if value is None else repr(value)


def _read_features(reader: _Reader, table: dict, where: str) -> FeaturesTarget:
    reader.check_keys(table, _FEATURES_KEYS, where, "a features target")
    f_peak = reader.number(table, "f_peak", where, required=False, positive=True)
    f_peak_sd = reader.number(table, "f_peak_sd", where, required=False, positive=True)
    if (f_peak is None) != (f_peak_sd is None):
        given, missing = ("f_peak", "f_peak_sd") if f_peak is not None else ("f_peak_sd", "f_peak")
        reader.fail(f"{given} = {table[given]!r} is given without {missing}; give both or neither",
                    reader.key(where, missing), table[given])
    if "literature" not in table:
        return FeaturesTarget(
            t_c=reader.number(table, "t_c", where, positive=True),
            t_c_sd=reader.number(table, "t_c_sd", where, positive=True),
            t_half=reader.number(table, "t_half", where, positive=True),
            t_half_sd=reader.number(table, "t_half_sd", where, positive=True),
            f_peak=f_peak, f_peak_sd=f_peak_sd,
        )
    literature_key = reader.key(where, "literature")
    row_id = table["literature"]
    for name in ("t_c", "t_half"):
        if name in table:
            reader.fail(f"give either literature = {row_id!r} or the numbers t_c and t_half, not "
                        f"both (got {name} = {table[name]!r})", reader.key(where, name),
                        table[name])
    row = _literature_row(reader, row_id, literature_key)
    values = {}
    origins = {}
    for name, column, spread_column in (("t_c", "t_c_ms", "t_c_sd_ms"),
                                        ("t_half", "t_half_ms", "t_half_sd_ms")):
        value = _literature_value(row, column)
        if value is None or not value > 0.0:
            reader.fail(f"literature row {row_id!r} has no positive {column} "
                        f"({_cell_text(value)})",
                        literature_key, row_id)
        values[name] = value
        spread = reader.number(table, f"{name}_sd", where, required=False, positive=True)
        origins[name] = "spec"
        if spread is None:
            spread = _literature_value(row, spread_column)
            origins[name] = "literature"
            if spread is None or not spread > 0.0:
                reader.fail(f"literature row {row_id!r} reports no positive spread for {name} "
                            f"({spread_column} is {_cell_text(spread)}); give "
                            f"{name}_sd in the target", reader.key(where, f"{name}_sd"), row_id)
        values[f"{name}_sd"] = spread
    source = row["source"] if "source" in row.index else None
    return FeaturesTarget(**values, f_peak=f_peak, f_peak_sd=f_peak_sd, literature=row_id,
                          source=None if source is None else str(source),
                          t_c_sd_origin=origins["t_c"], t_half_sd_origin=origins["t_half"])


def _read_trace(reader: _Reader, table: dict, where: str, base: Path) -> TraceTarget:
    reader.check_keys(table, _TRACE_KEYS, where, "a trace target")
    path_text = reader.string(table, "path", where)
    file_format = reader.string(table, "format", where, choices=_TRACE_FORMATS)
    not_allowed = _DDF_ONLY_KEYS if file_format == "csv" else _CSV_ONLY_KEYS
    for name in not_allowed:
        if name in table:
            other = "ddf" if file_format == "csv" else "csv"
            reader.fail(f"{name} = {table[name]!r} is only for format = {other!r}, this target has "
                        f"format = {file_format!r}", reader.key(where, name), table[name])
    path = Path(path_text)
    if not (path.is_absolute() or path_text.startswith("~")):
        path = base / path
    try:
        path = resolve_path(path)
    except DataError as error:
        reader.fail(f"{error.message}: {path_text!r}", reader.key(where, "path"), path_text)
    if path == Path(reader.file):
        reader.fail(f"the trace path {path_text!r} names this spec file itself, not a data file",
                    reader.key(where, "path"), path_text)
    if not path.is_file():
        state = "is not a file" if path.exists() else "not found"
        reader.fail(f"trace file {state}: {str(path)!r} (written {path_text!r}, relative to the "
                    "spec file's folder)", reader.key(where, "path"), path_text)
    csv = file_format == "csv"
    window = _ms_pair(reader, table, where, "window")
    read_window = _ms_pair(reader, table, where, "read_window")
    if read_window is not None:
        key = reader.key(where, "read_window")
        if not read_window[0] < 0.0 < read_window[1]:
            reader.fail(f"read_window = {table['read_window']!r} must hold the stimulus (start < 0 "
                        "< end): the samples before it give the baseline", key,
                        table["read_window"])
        if csv and "stimulus_column" not in table:
            reader.fail("read_window counts from the file's first stimulus: give the csv's "
                        "stimulus_column", key, table["read_window"])
        if window is not None and not read_window[0] <= window[0] < window[1] <= read_window[1]:
            reader.fail(f"window = {table['window']!r} must lie within read_window = "
                        f"{table['read_window']!r}, the rows read", reader.key(where, "window"),
                        table["window"])
    stimuli = _stimuli(reader, table, where)
    signal = reader.string(table, "signal", where, choices=_SIGNALS)
    normalise = reader.string(table, "normalise", where, required=False, choices=_NORMALISATIONS)
    area = reader.number(table, "reference_area_mm2", where, required=False, positive=True)
    if normalise is not None and signal != "force":
        reader.fail(f"normalise = {normalise!r} divides a force by an area; this target has "
                    f"signal = {signal!r}", reader.key(where, "normalise"), normalise)
    if normalise is None and area is not None:
        reader.fail("reference_area_mm2 is only used with normalise = 'stress'; add that or drop "
                    "it", reader.key(where, "reference_area_mm2"), area)
    if normalise is not None and csv and area is None:
        reader.fail("normalise = 'stress' on a csv target needs the muscle's cross-sectional area "
                    "as reference_area_mm2 (mm^2)", reader.key(where, "normalise"), normalise)
    signal_unit = None
    noise = reader.string(table, "noise", where, required=False, choices=NOISE_MODELS) or "auto"
    if "signal_unit" in table:
        from .traces.types import SIGNAL_UNITS  # lazy: the traces package loads pandas

        signal_unit = reader.string(table, "signal_unit", where, choices=SIGNAL_UNITS[signal])
    return TraceTarget(
        path=path, path_text=path_text, format=file_format, signal_unit=signal_unit,
        # A .ddf file's clock comes from its Sample Frequency header; time_unit is for CSV columns.
        time_unit=reader.string(table, "time_unit", where, choices=_TIME_UNITS) if csv else "ms",
        signal=signal,
        time_column=reader.string(table, "time_column", where) if csv else None,
        signal_column=reader.string(table, "signal_column", where) if csv else None,
        stimulus_column=reader.string(table, "stimulus_column", where, required=False),
        channel=reader.string(table, "channel", where, required=False),
        stimulus_time=reader.number(table, "stimulus_time", where, required=False),
        window=window, read_window=read_window,
        downsample=reader.integer(table, "downsample", where, default=1, minimum=1),
        noise_sd=reader.number(table, "noise_sd", where, required=False, positive=True),
        noise=noise,
        noise_order=_noise_order(reader, table, where, noise),
        normalise=normalise, reference_area_mm2=area, stimuli=stimuli,
    )


def _stimuli(reader, table: dict, where: str) -> tuple | None:
    """The optional ``stimuli`` of a trace target: 0 first, strictly increasing, ms."""
    if "stimuli" not in table:
        return None
    key = reader.key(where, "stimuli")
    raw = table["stimuli"]
    if not isinstance(raw, list) or not raw:
        reader.fail("must be a non-empty array of stimulus times (ms after the first, which is 0),"
                    f" got {raw!r}", key, raw)
    times = [reader.as_number(item, key) for item in raw]
    if times[0] != 0.0:
        reader.fail(f"the first stimulus is time zero: stimuli must start with 0, got {raw!r}",
                    key, raw)
    if any(later <= earlier for earlier, later in zip(times, times[1:])):
        reader.fail(f"stimulus times must increase strictly, got {raw!r}", key, raw)
    return tuple(times)


def _ms_pair(reader, table: dict, where: str, name: str) -> tuple[float, float] | None:
    """The optional ``[start, end]`` at ``name`` (ms after the stimulus, ``start < end``)."""
    if name not in table:
        return None
    key = reader.key(where, name)
    raw = table[name]
    if not isinstance(raw, list) or len(raw) != 2:
        reader.fail("must be an array [start, end] of two numbers (ms after the stimulus), "
                    f"got {raw!r}", key, raw)
    start, end = (reader.as_number(item, key) for item in raw)
    if not start < end:
        reader.fail(f"{name} = {raw!r}: start must be less than end", key, raw)
    return start, end


def _noise_order(reader, table: dict, where: str, noise: str) -> int | None:
    """The optional ``noise_order`` of a trace target: AR(p) noise only, 1..AR_MAX_ORDER."""
    if "noise_order" not in table:
        return None
    key = reader.key(where, "noise_order")
    if noise not in ("ar", "auto"):
        reader.fail(f"noise_order is the order of AR(p) noise: it needs noise = 'ar' or 'auto', "
                    f"not {noise!r} (got noise_order = {table['noise_order']!r})", key,
                    table["noise_order"])
    order = reader.integer(table, "noise_order", where, default=None, minimum=1)
    if order > AR_MAX_ORDER:
        reader.fail(f"noise_order must be between 1 and {AR_MAX_ORDER}, got {order}", key, order)
    return order


def _read_targets(reader: _Reader, data: dict, base: Path) -> tuple:
    if "targets" not in data:
        reader.fail("missing required [[targets]]; give at least one target", "targets")
    raw = data["targets"]
    if not isinstance(raw, list):
        reader.fail(f"must be an array of tables (write [[targets]]), got {_type_name(raw)} "
                    f"{raw!r}",
                    "targets", raw)
    if not raw:
        reader.fail(f"targets = {raw!r}: give at least one target", "targets", raw)
    targets = []
    kept = len(reader.kept)
    for index, table in enumerate(raw):
        targets.append(reader.attempt(_read_target, reader, table, f"targets[{index}]", base))
    # every target's problems are kept; what needs all targets is then skipped
    return _FAILED if len(reader.kept) > kept else tuple(targets)


def _read_target(reader: _Reader, table, where: str, base: Path):
    if not isinstance(table, dict):
        reader.fail(f"must be a table, got {table!r} ({_type_name(table)})", where, table)
    kind = reader.string(table, "kind", where, choices=_TARGET_KINDS)
    if kind == "features":
        return _read_features(reader, table, where)
    return _read_trace(reader, table, where, base)


def _read_parameter(reader: _Reader, info: ParameterInfo, table, where: str) -> ParameterSpec:
    name = info.name
    if not isinstance(table, dict):
        reader.fail(f"must be a table with keys {', '.join(_PARAMETER_KEYS)}, got {table!r} "
                    f"({_type_name(table)})", where, table)
    reader.check_keys(table, _PARAMETER_KEYS, where, f"parameter {name!r}")
    value = reader.number(table, "value", where)
    vary = reader.boolean(table, "vary", where, default=True)
    low = reader.number(table, "min", where, required=vary, default=-math.inf)
    high = reader.number(table, "max", where, required=vary, default=math.inf)
    if not low < high:
        reader.fail(f"min ({low!r}) must be less than max ({high!r})", reader.key(where, "min"),
                    low)
    if info.positive:
        if math.isfinite(low) and not low > 0.0:
            reader.fail(f"{name} must be positive, so min must be > 0, got {low!r}",
                        reader.key(where, "min"), low)
        if not value > 0.0:
            reader.fail(f"{name} must be positive, got value = {value!r}",
                        reader.key(where, "value"), value)
        for key, number in (("min", low), ("value", value)):
            if math.isfinite(number) and number < SMALLEST_POSITIVE:
                reader.fail(f"{name} is positive and sampled in its logarithm: {key} must be at "
                            f"least {SMALLEST_POSITIVE:g}, got {number!r}",
                            reader.key(where, key), number)
    if name == "heterogeneity" and not (low >= 0.0 and value >= 0.0):
        key = "min" if vary else "value"
        reader.fail(f"heterogeneity is a relative sd: {key} must be >= 0, got "
                    f"{low if vary else value!r}", reader.key(where, key), low if vary else value)
    if not low <= value <= high:
        reader.fail(f"value ({value!r}) is outside [min, max] = [{low!r}, {high!r}]",
                    reader.key(where, "value"), value)
    prior_where = reader.key(where, "prior")
    prior_defaulted = False
    if "prior" in table:
        _check_prior_numbers(reader, table["prior"], prior_where)
        prior = make_prior(table["prior"], prior_where, file=reader.file,
                           default_lower=low if math.isfinite(low) else None,
                           default_upper=high if math.isfinite(high) else None)
        if not prior.contains(value):
            reader.fail(f"the prior ({prior.describe()}) has zero density at value = {value!r}",
                        prior_where, value)
        support_low, support_high = prior.support
        if not max(support_low, low) < min(support_high, high):
            reader.fail(f"the prior's support [{support_low!r}, {support_high!r}] does not overlap "
                        f"the bounds [{low!r}, {high!r}] in an interval", prior_where, value)
    elif vary and name == "heterogeneity":  # half-normal (twitchfit.fit.heterogeneity)
        prior = TruncNormalPrior(0.0, HETEROGENEITY_PRIOR_SCALE, low, high)  # documented default
    elif vary:
        prior = UniformPrior(low, high)
        prior_defaulted = True
    else:
        prior = None
    return ParameterSpec(name=name, value=value, min=low, max=high, vary=vary, prior=prior,
                         prior_defaulted=prior_defaulted, unit=info.unit,
                         log_scale=default_log_scale(info, low))


def _check_prior_numbers(reader: _Reader, table, where: str) -> None:
    """The ranges of a prior's numeric arguments (the rest is checked by
    :func:`~twitchfit.inputs.priors.make_prior`): magnitudes up to 1e12 like the parameters',
    ``sigma``, ``median`` and a log-uniform ``lower`` at least :data:`SMALLEST_POSITIVE`, and a
    log-normal ``sigma`` at most :data:`LOGNORMAL_SIGMA_MAX`."""
    if not isinstance(table, dict):
        return
    dist = table.get("dist")
    positive = {"sigma", "median"} | ({"lower", "upper"} if dist == "loguniform" else set())
    for name, number in table.items():
        if not isinstance(number, (int, float)) or isinstance(number, bool):
            continue  # make_prior says what is wrong
        if not math.isfinite(number) or (name in positive and number <= 0):
            continue  # make_prior says it must be finite, or > 0
        key = reader.key(where, name)
        high = LOGNORMAL_SIGMA_MAX if (dist == "lognormal" and name == "sigma") else 1e12
        low = SMALLEST_POSITIVE if name in positive else -1e12
        if not low <= number <= high:
            reader.fail(f"must be between {low:g} and {high:g} (a prior argument in the "
                        "parameter's unit; a log-normal sigma is of log x), got "
                        f"{number!r}", key, number)


def _read_parameters(reader: _Reader, data: dict, model: TwitchModel, extra=None) -> dict:
    table = reader.table(data, "parameters", "", required=True)
    vocabulary = {**parameter_vocabulary(model), **(extra or {})}
    parameters = {}
    kept = len(reader.kept)
    for name, entry in table.items():
        where = f"parameters.{name}"
        if name not in vocabulary:
            reader.attempt(reader.fail, f"unknown parameter {name!r} (= {entry!r}); allowed "
                           f"parameters: {', '.join(vocabulary)}", where, entry)
            continue
        parameters[name] = reader.attempt(_read_parameter, reader, vocabulary[name], entry, where)
    # every parameter's problems are kept; what needs all parameters is then skipped
    return _FAILED if len(reader.kept) > kept else parameters


def _check_parameter_set(reader: _Reader, parameters: dict, targets: tuple,
                         model: TwitchModel) -> None:
    """Rules across parameters and targets (see the module docstring)."""
    signals = {target.signal for target in targets if isinstance(target, TraceTarget)}
    for index, target in enumerate(targets):
        if isinstance(target, TraceTarget) and target.signal not in model.signals:
            reader.fail(f"model {model.name!r} predicts {', '.join(model.signals)}, not "
                        f"{target.signal!r}", f"targets[{index}].signal", target.signal)
    declared = {name: parameters[name].vary for name in model.parameter_names if name in parameters}
    try:
        model.check_declared(declared, signals)
    except ModelDefinitionError as error:
        reader.fail(error.message, error.field, error.value)
    if not any(parameter.vary for parameter in parameters.values()):
        reader.fail(f"no parameter varies among {sorted(parameters)!r}; set vary = true on at "
                    "least one", "parameters", sorted(parameters))
    traces = [target for target in targets if isinstance(target, TraceTarget)]
    # onset may vary with any target: a features target's t_c counts from the stimulus and so
    # includes the onset latency (its prior says how much latency to allow).
    for name in ("baseline", "scale"):
        if name in parameters and parameters[name].vary and not traces:
            reader.fail(f"{name} has vary = True but no trace target uses it; set vary = false or "
                        "drop it",
                        f"parameters.{name}.vary", True)
    fitting_noise = [index for index, target in enumerate(targets)
                     if isinstance(target, TraceTarget) and target.fits_noise]
    if fitting_noise and "noise_sd" not in parameters:
        index = fitting_noise[0]
        reader.fail("this trace target has no noise_sd, so the noise is fitted and a "
                    "[parameters.noise_sd] must be declared; or give noise_sd here",
                    f"targets[{index}].noise_sd", None)
    if "noise_ar1" in parameters:
        ar1 = parameters["noise_ar1"]
        low, high = (ar1.min, ar1.max) if ar1.vary else (ar1.value, ar1.value)
        if not (-1.0 < low and high < 1.0):
            key = "parameters.noise_ar1." + ("min" if not -1.0 < low else "max")
            reader.fail("noise_ar1 is the lag-1 coefficient of stationary AR(1) noise: its bounds "
                        f"(or fixed value) must lie strictly inside (-1, 1), got [{low!r}, "
                        f"{high!r}]", key if ar1.vary else "parameters.noise_ar1.value", low)
        if ar1.vary and not any(target.noise != "white" for target in traces):
            reader.fail("noise_ar1 has vary = True but no trace target has noise = 'ar1' or "
                        "'auto'; set vary = false or drop it", "parameters.noise_ar1.vary", True)
    if "noise_sd" in parameters and parameters["noise_sd"].vary and not fitting_noise:
        reader.fail("noise_sd has vary = True but every trace target gives its own noise_sd (or "
                    "there is no trace target); set vary = false or drop it",
                    "parameters.noise_sd.vary", True)


def _read_constraints(reader: _Reader, data: dict, parameters: dict,
                      model: TwitchModel) -> tuple[str, ...]:
    table = reader.table(data, "constraints", "")
    if table is None:
        return ()
    reader.check_keys(table, _CONSTRAINT_KEYS, "constraints", "[constraints]")
    if "order" not in table:
        return ()
    order = table["order"]
    key = "constraints.order"
    if not isinstance(order, list) or not all(isinstance(name, str) for name in order):
        reader.fail("must be an array of rate names, e.g. "
                    f"{json.dumps(list(model.default_order))}, got {order!r}",
                    key, order)
    if len(order) < 2:
        reader.fail(f"an order constraint needs at least two rates, got {order!r}", key, order)
    seen = set()
    for name in order:
        if name in seen:
            reader.fail(f"{name!r} appears more than once in {order!r}", key, name)
        seen.add(name)
        if name not in model.order_names:
            reader.fail(f"{name!r} is not a rate; allowed: {', '.join(model.order_names)}", key,
                        name)
        if name not in parameters:
            reader.fail(f"{name!r} is not declared in [parameters]", key, name)
        if not parameters[name].vary:
            reader.fail(f"{name!r} is fixed (vary = false); order constraints apply to varied "
                        "rates only (bound it with min/max instead)", key, name)
    for first, second in itertools.pairwise(order):
        a, b = parameters[first].value, parameters[second].value
        if not a >= b:
            reader.fail(f"the initial values violate the order {order!r} ({first} >= {second}): "
                        f"{first} = {a!r}, {second} = {b!r}", key, order)
    return tuple(order)


def _read_mechanics(reader: _Reader, data: dict) -> Mechanics | None:
    table = reader.table(data, "mechanics", "")
    if table is None:
        return None
    reader.check_keys(table, _MECHANICS_KEYS, "mechanics", "[mechanics]")
    return Mechanics(stiffness=reader.number(table, "stiffness", "mechanics", positive=True),
                     dforce_dcalcium=reader.number(table, "dforce_dcalcium", "mechanics",
                                                   positive=True))


def _read_least_squares(reader: _Reader, data: dict) -> LeastSquaresSettings:
    table = reader.table(data, "least_squares", "")
    defaults = LeastSquaresSettings()
    if table is None:
        return defaults
    where = "least_squares"
    reader.check_keys(table, _LEAST_SQUARES_KEYS, where, "[least_squares]")
    return LeastSquaresSettings(
        method=reader.string(table, "method", where, required=False, default=defaults.method,
                             choices=LEAST_SQUARES_METHODS),
        n_starts=reader.integer(table, "n_starts", where, default=defaults.n_starts, minimum=1),
        seed=reader.integer(table, "seed", where, default=defaults.seed, minimum=0),
    )


def _read_mcmc(reader: _Reader, data: dict, varied: tuple[str, ...]) -> McmcSettings:
    table = reader.table(data, "mcmc", "")
    defaults = McmcSettings()
    where = "mcmc"
    table = {} if table is None else table
    reader.check_keys(table, _MCMC_KEYS, where, "[mcmc]")
    nwalkers = reader.integer(table, "nwalkers", where, default=defaults.nwalkers, minimum=2)
    note = "" if "nwalkers" in table else " (the default)"
    needed = 2 * len(varied)
    if nwalkers % 2 or nwalkers < needed:
        reader.fail(f"nwalkers must be even and at least 2 x {len(varied)} varied parameters = "
                    f"{needed} ({', '.join(varied)}), got {nwalkers}{note}", "mcmc.nwalkers",
                    nwalkers)
    max_steps = reader.integer(table, "max_steps", where, default=defaults.max_steps, minimum=1)
    check_every = reader.integer(table, "check_every", where, default=defaults.check_every,
                                 minimum=1)
    if nwalkers * max_steps > MAX_WALKER_STEPS:
        reader.fail(f"nwalkers x max_steps = {nwalkers} x {max_steps} exceeds {MAX_WALKER_STEPS:g} "
                    "walker-steps (the chain is kept in memory, 8 bytes per parameter each)",
                    "mcmc.max_steps", max_steps)
    if check_every > max_steps:
        reader.fail(f"check_every ({check_every}) must not exceed max_steps ({max_steps}), or "
                    "convergence is never checked", "mcmc.check_every", check_every)
    return McmcSettings(
        nwalkers=nwalkers, max_steps=max_steps,
        seed=reader.integer(table, "seed", where, default=defaults.seed, minimum=0),
        min_tau_multiple=reader.number(table, "min_tau_multiple", where, required=False,
                                       default=defaults.min_tau_multiple, positive=True),
        tau_rtol=reader.number(table, "tau_rtol", where, required=False, default=defaults.tau_rtol,
                               positive=True),
        check_every=check_every,
        progress=reader.boolean(table, "progress", where, default=defaults.progress),
        moves=reader.string(table, "moves", where, required=False, default=defaults.moves,
                            choices=MCMC_MOVES),
    )


#: The largest spec file read, bytes (a spec is a few kB; the limit stops a /dev/zero-like input).
MAX_SPEC_BYTES = 1 << 20


def _read_file(path: Path) -> tuple[bytes, dict]:
    label = str(path)
    try:
        mode = path.stat().st_mode
        if stat.S_ISDIR(mode):
            raise IsADirectoryError
        if not stat.S_ISREG(mode):  # checked before opening: opening a FIFO blocks
            raise SpecError("not a regular file (a FIFO, device or socket): give the spec file",
                            file=label, value=label)
        with path.open("rb") as handle:
            content = handle.read(MAX_SPEC_BYTES + 1)
    except FileNotFoundError:
        raise SpecError("spec file not found", file=label, value=label) from None
    except IsADirectoryError:
        raise SpecError("spec path is a folder, not a file", file=label, value=label) from None
    except OSError as error:
        raise SpecError(f"cannot read the spec file: {error}", file=label, value=label) from None
    if len(content) > MAX_SPEC_BYTES:
        raise SpecError(f"more than {MAX_SPEC_BYTES} bytes; a spec is a few kB (data belong in "
                        "trace files)", file=label, value=label)
    try:
        text = content.decode("utf-8-sig")  # a byte-order mark (Windows editors) is accepted
    except UnicodeDecodeError as error:
        raise SpecError(f"not UTF-8 text: {error}", file=label, value=label) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        message = " ".join(str(error).split())
        raise SpecError(f"TOML syntax error: {message}", file=label, value=None) from None
    return content, data


#: What :meth:`_Reader.attempt` returns for a section that failed.
_FAILED = object()


def _read_name(reader: _Reader, data: dict) -> str:
    name = reader.string(data, "name", "")
    if not NAME_PATTERN.fullmatch(name) or name in (".", "..") or len(name) > 200:
        reader.fail("name must be 1-200 characters from A-Z a-z 0-9 _ . - (and not '.' or '..'), "
                    f"it names the output folder; got {name!r}", "name", name)
    if reserved_name_reason(name):
        reader.fail(f"name {name!r} {reserved_name_reason(name)}; it names the output folder",
                    "name", name)
    return name


def _read_description(reader: _Reader, data: dict) -> str | None:
    if "description" not in data:
        return None
    description = data["description"]
    if not isinstance(description, str):
        reader.fail(f"must be a string, got {description!r} ({_type_name(description)})",
                    "description", description)
    reader.text(description, "description", MAX_DESCRIPTION_CHARS)
    return description


def load_spec(path) -> FitSpec:
    """Read and check a fit specification.

    Parameters
    ----------
    path : str or path-like
        The TOML spec file. Trace paths in it are resolved against its folder.

    Returns
    -------
    FitSpec

    Raises
    ------
    SpecError
        If the file cannot be read, is not valid TOML, or breaks any rule of the schema (module
        docstring). The error names the file, the dotted key (e.g. ``parameters.k1.min`` or
        ``targets[1].noise_sd``) and the offending value. A spec with several problems in
        sections that do not depend on each other raises
        :class:`~twitchfit.errors.SpecErrors`, one line per problem (``lines()``).
    """
    path = resolve_path(path, error_class=SpecError)
    content, data = _read_file(path)
    reader = _Reader(str(path))
    # Sections that do not depend on each other are all read, and their problems reported
    # together; a section that needs a failed one (parameters need the model) is skipped.
    attempt = reader.attempt
    attempt(reader.check_keys, data, _TOP_KEYS, "", "the spec's top level")
    name = attempt(_read_name, reader, data)
    title = attempt(lambda: reader.text(reader.string(data, "title", ""), "title",
                                        MAX_TITLE_CHARS))
    model_name = attempt(lambda: reader.string(data, "model", "", choices=model_names()))
    model = None if model_name is _FAILED else get_model(model_name)
    description = attempt(_read_description, reader, data)
    condition = attempt(_read_condition, reader, data)
    targets = attempt(_read_targets, reader, data, path.parent)
    temperature = None  # a multi-condition spec's temperature model (inputs.spec_conditions)
    if model is not None and targets is not _FAILED:
        temperature = attempt(read_temperature, reader, data, model, targets)
    pooling = None  # several recordings, rates pooled across them (inputs.spec_pooling)
    if model is not None:
        pooling = attempt(read_pooling, reader, data, model)
    extra = None if temperature in (None, _FAILED) else temperature.vocabulary()
    parameters = (_FAILED if model is None or temperature is _FAILED
                  else attempt(_read_parameters, reader, data, model, extra))
    constraints = _FAILED
    if parameters is not _FAILED:
        attempt(check_coefficients, reader, temperature, parameters)
        if targets is not _FAILED:
            attempt(_check_parameter_set, reader, parameters, targets, model)
        constraints = attempt(_read_constraints, reader, data, parameters, model)
    per_condition = None  # parameters with a copy per target (inputs.spec_per_condition)
    if parameters is not _FAILED and targets is not _FAILED and _FAILED not in (temperature,
                                                                              pooling):
        per_condition = attempt(read_per_condition, reader, data, parameters, len(targets),
                                temperature, pooling)
    mechanics = attempt(_read_mechanics, reader, data)
    if mechanics not in (None, _FAILED) and model is not None and not model.mechanics:
        attempt(reader.fail, f"model {model.name!r} has no viscoelastic reading; drop "
                "[mechanics]", "mechanics", data["mechanics"])
    least_squares = attempt(_read_least_squares, reader, data)
    mcmc = _FAILED
    if parameters is not _FAILED:
        varied = tuple(name for name, parameter in parameters.items() if parameter.vary)
        if per_condition not in (None, _FAILED):  # each copy is a varied parameter
            varied = tuple(copy for name in varied for copy in (
                per_condition.copies(name) if name in per_condition.per else (name,)))
        mcmc = attempt(_read_mcmc, reader, data, varied)
    reader.raise_kept()
    return FitSpec(name=name, title=title, model=model_name, description=description,
                   condition=condition,
                   targets=targets, parameters=parameters, constraints=constraints,
                   mechanics=mechanics, least_squares=least_squares, mcmc=mcmc, path=path,
                   sha256=hashlib.sha256(content).hexdigest(), temperature=temperature,
                   pooling=pooling, per_condition=per_condition)
