"""The parts of a summary: prior entries, parameter entries, the condition, the provenance; and
:func:`lookup` of a dotted field in plain JSON."""
from __future__ import annotations

from dataclasses import dataclass, field

from ...errors import DataError, TwitchfitError
from .checker import PRIOR_FIXED_KEYS, Checker
from .file import SUMMARY_FILE


@dataclass(frozen=True)
class PriorEntry:
    """A parameter's prior as the summary states it.

    Attributes
    ----------
    dist : str or None
        Distribution name (a key of :data:`twitchfit.inputs.priors.PRIOR_TYPES`).
    arguments : dict
        The spec's arguments of the distribution (e.g. ``median``, ``sigma``), in the parameter's
        unit.
    mean, sd : float or None
        Mean and standard deviation of the prior, parameter unit.
    q05, q95 : float or None
        Its 5th and 95th percentiles (the central 90 % interval), parameter unit.
    description : str or None
        The prior in words.
    defaulted : bool
        True when the spec wrote no prior and the default was used.
    """

    dist: str | None
    arguments: dict
    mean: float | None = None
    sd: float | None = None
    q05: float | None = None
    q95: float | None = None
    description: str | None = None
    defaulted: bool = False

    def table(self) -> dict:
        """The spec's prior table (``{"dist": ..., arguments}``), as :func:`make_prior` reads it."""
        return {"dist": self.dist, **self.arguments}

    def make(self, where: str, file: str):
        """Rebuild the :class:`twitchfit.inputs.priors.Prior` this entry describes.

        Raises
        ------
        DataError
            If the distribution is unknown or its arguments are not valid (``where`` is the dotted
            field of the entry, ``file`` the summary's path).
        """
        from ...inputs.priors import PRIOR_TYPES, make_prior

        if self.dist not in PRIOR_TYPES:
            raise DataError(f"unknown prior distribution in the summary; one of "
                            f"{', '.join(PRIOR_TYPES)}", file=file, field=f"{where}.dist",
                            value=self.dist)
        table = {"dist": self.dist}
        table.update({name: self.arguments[name] for name in PRIOR_TYPES[self.dist].arguments
                      if name in self.arguments})
        try:
            return make_prior(table, where, file=file)
        except TwitchfitError as error:
            raise DataError(error.message, file=file, field=error.field,
                            value=error.value) from None

    def to_json(self) -> dict:
        """Plain-JSON form (the arguments beside ``dist``)."""
        return {"dist": self.dist, **self.arguments, "mean": self.mean, "sd": self.sd,
                "q05": self.q05, "q95": self.q95, "description": self.description,
                "defaulted": self.defaulted}

    @classmethod
    def from_json(cls, entry: dict, where: str, check: Checker) -> PriorEntry:
        """Read a checked prior entry (format 2)."""
        arguments = {key: value for key, value in entry.items() if key not in PRIOR_FIXED_KEYS}
        return cls(dist=check.get(entry, "dist", where, "str?", required=False),
                   arguments=arguments,
                   mean=check.get(entry, "mean", where, "number?", required=False),
                   sd=check.get(entry, "sd", where, "number?", required=False),
                   q05=check.get(entry, "q05", where, "number?", required=False),
                   q95=check.get(entry, "q95", where, "number?", required=False),
                   description=check.get(entry, "description", where, "str?", required=False),
                   defaulted=bool(check.get(entry, "defaulted", where, "bool?", required=False)))


@dataclass(frozen=True)
class ParameterEntry:
    """A declared parameter: the spec's start or fixed value, bounds, unit and prior.

    Attributes
    ----------
    value : float
        Start value of least squares (a fixed parameter: the value used), parameter unit.
    min, max : float or None
        Bounds (None: unbounded on that side).
    vary : bool
    unit : str or None
    prior : PriorEntry or None
    """

    value: float
    min: float | None
    max: float | None
    vary: bool
    unit: str | None
    prior: PriorEntry | None

    def to_json(self) -> dict:
        """Plain-JSON form."""
        return {"value": self.value, "min": self.min, "max": self.max, "vary": self.vary,
                "unit": self.unit, "prior": None if self.prior is None else self.prior.to_json()}


@dataclass(frozen=True)
class Condition:
    """The experimental condition of a fit. ``temperature_c`` in degrees C; any may be None."""

    muscle: str | None = None
    species: str | None = None
    temperature_c: float | None = None
    literature: str | None = None

    def to_json(self) -> dict:
        """Plain-JSON form."""
        return {"muscle": self.muscle, "species": self.species, "temperature_c": self.temperature_c,
                "literature": self.literature}


@dataclass(frozen=True)
class Provenance:
    """What is needed to reproduce a fit.

    Attributes
    ----------
    twitchfit_version : str
    spec_path : str or None
    spec_sha256 : str
        SHA-256 hex of the spec file's bytes.
    data_files : tuple of dict
        ``{"path", "sha256"}`` of each data file, spec order.
    preprocessing : tuple of dict
        ``{"target", "steps"}`` per trace target.
    least_squares_seed, mcmc_seed : int or None
        Seeds of the least-squares starts and of the sampler.
    spec : dict
        The spec as read (:meth:`twitchfit.inputs.spec.FitSpec.summary`).
    """

    twitchfit_version: str
    spec_path: str | None
    spec_sha256: str
    data_files: tuple = ()
    preprocessing: tuple = ()
    least_squares_seed: int | None = None
    mcmc_seed: int | None = None
    spec: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        """Plain-JSON form."""
        return {"twitchfit_version": self.twitchfit_version, "spec_path": self.spec_path,
                "spec_sha256": self.spec_sha256, "data_files": list(self.data_files),
                "preprocessing": list(self.preprocessing),
                "least_squares_seed": self.least_squares_seed, "mcmc_seed": self.mcmc_seed,
                "spec": self.spec}


def lookup(data, key: str, default=None):
    """The value at dotted path ``key`` of plain JSON ``data`` (list positions as integers)."""
    node = data
    for part in key.split("."):
        if isinstance(node, dict):
            if part not in node:
                return default
            node = node[part]
        elif isinstance(node, list):
            try:
                node = node[int(part)]
            except (ValueError, IndexError):
                return default
        else:
            return default
    return node


def prior_entry(entry: dict, where: str, file: str = SUMMARY_FILE) -> PriorEntry:
    """A :class:`PriorEntry` from a plain-JSON prior entry (for figures drawn from a partial
    summary).

    Raises
    ------
    DataError
        If a field is ill-typed (naming ``file`` and ``where``).
    """
    check = Checker(file)
    return PriorEntry.from_json(check.check(entry, where, "dict"), where, check)


@dataclass(frozen=True)
class CheckResult:
    """One check of a finished fit whose failure turns the status ``ok`` into ``check``.

    Attributes
    ----------
    name : str
        The check (``posterior_predictive``, ``trace_posterior_predictive``, ``prior_predictive``,
        ``bound``, ``trace_residuals``, ``record_length``, ``sampling_interval``).
    subject : str
        What was checked: a target quantity (``targets[0].t_c``), a parameter, a trace target.
    passed : bool
    value : float or None
        The measured number (a tail probability, a distance from a bound, a ratio, a span in ms).
    threshold : float or None
        The number it is compared with (the sentence says in which direction).
    sentence : str
        What the check found, in words.
    details : dict
        Further plain-JSON numbers (e.g. ``z`` and ``n_draws`` of a predictive check).
    """

    name: str
    subject: str
    passed: bool
    value: float | None
    threshold: float | None
    sentence: str
    details: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        """Plain-JSON form."""
        return {"name": self.name, "subject": self.subject, "passed": self.passed,
                "value": self.value, "threshold": self.threshold, "sentence": self.sentence,
                "details": dict(self.details)}

    @classmethod
    def from_json(cls, entry, where: str, check: Checker) -> CheckResult:
        """Read a checked entry of ``checks`` (format 2)."""
        entry = check.check(entry, where, "dict")
        return cls(name=check.get(entry, "name", where, "str"),
                   subject=check.get(entry, "subject", where, "str"),
                   passed=check.get(entry, "passed", where, "bool"),
                   value=check.get(entry, "value", where, "number?"),
                   threshold=check.get(entry, "threshold", where, "number?"),
                   sentence=check.get(entry, "sentence", where, "str"),
                   details=check.get(entry, "details", where, "dict?", required=False) or {})
