"""The result summary (``summary.json``, format 2): written, read, checked and migrated in one
place.

A fit's summary is the single source of numbers and words for its report, the parameter database,
the up-to-date check of ``twitchfit fit --resume`` and the command line. It is held as a frozen
:class:`Summary`; :meth:`Summary.to_json` gives the plain-JSON object written as ``summary.json``
and :meth:`Summary.from_json` (or :func:`read_summary` for a result folder) reads one back, checking
every field the readers rely on, so that a malformed file is refused once, here, with one
:class:`~twitchfit.errors.DataError` naming the file, the dotted field and the value.

Format 2 (this version) differs from format 1 (twitchfit 0.1) by dropping duplicate keys: a prior
entry has ``description`` (not also ``describe``) and ``q05``/``q95`` (not also ``interval_90``),
and the provenance names ``least_squares_seed`` and ``mcmc_seed`` (not also ``seed``). A format-1
summary is migrated on read (:func:`migrate_format1`); :attr:`Summary.read_format` says which format
the file had.

Units: times in ms, rates in 1/ms, as everywhere in twitchfit; every parameter's unit is in
:attr:`Summary.units`.

"Which data made this fit" is one rule, :func:`twitchfit.results.fingerprint.inputs_fingerprint`
(re-exported here): the spec's SHA-256, the combined data hash and the twitchfit version.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

from ..errors import DataError, TwitchfitError
from ..model.vocabulary import STATUSES
from .fingerprint import combined_data_sha256, inputs_fingerprint, target_data_items
from .summary_file import FORMAT_VERSION, SUMMARY_FILE, parse_summary, read_summary_bytes

__all__ = ["FROM_PRIOR_WIDTH_RATIO", "TARGET_QUANTITIES", "Condition", "ParameterEntry",
           "PriorEntry", "Provenance", "Summary", "build_summary", "combined_data_sha256",
           "inputs_fingerprint", "lookup", "migrate_format1", "parse_summary_file", "prior_entry",
           "read_summary", "target_data_items"]

#: Keys of a prior entry besides the prior's own arguments.
_PRIOR_FIXED_KEYS = ("dist", "mean", "sd", "q05", "q95", "description", "defaulted")
#: Keys of a posterior statistics entry checked as numbers.
_STATISTICS_KEYS = ("mean", "sd", "median", "q05", "q95")
#: Features a features target may state.
TARGET_QUANTITIES = ("t_c", "t_half", "f_peak")

_NO_VALUE = object()
_KIND_TEXT = {"number": "a number", "int": "a whole number", "str": "text", "bool": "true or false",
              "dict": "an object", "list": "a list"}


# -- checking --------------------------------------------------------------------------------------

def _short(value, limit: int = 80) -> str:
    """``repr`` of a value, cut to ``limit`` characters for messages."""
    text = repr(value)
    return text if len(text) <= limit else text[:limit - 3] + "..."


class _Checker:
    """Typed access to a summary's fields; failures name the file, the dotted field and the
    value."""

    def __init__(self, file: str):
        self.file = file

    def fail(self, message: str, field: str, value=_NO_VALUE):
        if value is not _NO_VALUE:
            message = f"{message} (got {_short(value)})"
        raise DataError(message, file=self.file, field=field,
                        value=None if value is _NO_VALUE else value)

    def get(self, mapping: dict, key: str, where: str, kind: str, *, required: bool = True):
        field = f"{where}.{key}" if where else key
        if key not in mapping:
            if required:
                self.fail("missing field", field)
            return None
        return self.check(mapping[key], field, kind)

    def check(self, value, field: str, kind: str):
        optional = kind.endswith("?")
        kind = kind.rstrip("?")
        if value is None:
            if optional:
                return None
            self.fail(f"must be {_KIND_TEXT[kind]}, not null", field, value)
        if kind == "number":
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                self.fail("must be a number", field, value)
            if not math.isfinite(value):
                self.fail("must be a finite number", field, value)
            return value
        if kind == "int":
            if isinstance(value, bool) or not isinstance(value, int):
                self.fail("must be a whole number", field, value)
            return value
        types = {"str": str, "bool": bool, "dict": dict, "list": list}
        if not isinstance(value, types[kind]):
            self.fail(f"must be {_KIND_TEXT[kind]}, not {type(value).__name__}", field, value)
        return value


# -- the parts of a summary ------------------------------------------------------------------------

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
        from ..inputs.priors import PRIOR_TYPES, make_prior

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
    def from_json(cls, entry: dict, where: str, check: _Checker) -> PriorEntry:
        """Read a checked prior entry (format 2)."""
        arguments = {key: value for key, value in entry.items() if key not in _PRIOR_FIXED_KEYS}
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


@dataclass(frozen=True)
class Summary:
    """A fit's summary (``summary.json`` format 2), checked.

    Attributes
    ----------
    name, title, description : str (title and description may be None)
        The spec's name (the result folder's name), its title and description.
    model : str
        The model name (:func:`twitchfit.model.registry.get_model`).
    status : str
        One of :data:`twitchfit.model.vocabulary.STATUSES`.
    feasible : bool
        Every features target lies in the model's reachable region.
    feasibility : tuple of dict
        Per features target, the reachability check (``target``, ``feasible``, ``within_tolerance``,
        ``ratio``, ``minimum_ratio``, ``description``, ...).
    condition : Condition
    targets : tuple of dict
        Per target, spec order: ``kind`` (``features`` or ``trace``) and its fields (features:
        ``t_c``, ``t_half`` in ms, ``f_peak``, their ``*_sd`` and ``*_sd_origin``, ``literature``,
        ``source``; traces: ``path``, ``format``, ``signal``, ``noise_sd`` and ``data`` with
        ``sha256``, ``source``, ``unit``, ``steps``).
    parameters : dict of str to ParameterEntry
        The declared parameters, in spec order.
    constraints : dict
        ``{"order": [names]}``: parameters constrained to decrease in this order.
    least_squares : dict
        ``parameters`` (``{name: {"value", "stderr"}}``), ``chisqr``, ``redchi``, ``aic``, ``bic``,
        ``n_data``, ``n_varied``, ``n_starts``, ``success``, ``message``, ``method``, ...
    least_squares_derived : dict of str to float or None
        Derived quantities at the least-squares parameters.
    posterior : dict or None
        ``{"parameters": {name: stats}, "derived": {name: stats}}`` with stats ``mean``, ``sd``,
        ``median``, ``q05``, ``q95``, ``n``, ``n_non_finite``; None where no posterior was sampled.
    prior_vs_posterior : dict
        Per varied parameter with a prior: the 90 % widths, ``width_ratio`` and ``from_prior``.
    diagnostics : dict or None
        Sampler diagnostics (``converged``, ``n_steps``, ``n_draws``, ``tau``, ``ess``, ...).
    identifiability : dict
        Local identifiability at the least-squares optimum (``directions``, ``parameters``, ...).
    warnings : tuple of str
    units : dict
        ``{"parameters": {name: unit}, "derived": {name: unit}}``.
    provenance : Provenance
    files : dict or None
        ``summary``, ``posterior`` (or None) and ``figures`` of the result folder.
    format_version : int
        Always :data:`~twitchfit.results.folder.FORMAT_VERSION` (what :meth:`to_json` writes).
    read_format : int
        The format of the file this summary was read from (1 for a migrated 0.1 summary).
    path : str or None
        The file it was read from (for messages), None for a summary made in memory.
    """

    name: str
    title: str | None
    description: str | None
    model: str
    status: str
    feasible: bool
    feasibility: tuple
    condition: Condition
    targets: tuple
    parameters: dict
    constraints: dict
    least_squares: dict
    least_squares_derived: dict
    posterior: dict | None
    prior_vs_posterior: dict
    diagnostics: dict | None
    identifiability: dict
    warnings: tuple
    units: dict
    provenance: Provenance
    files: dict | None = None
    format_version: int = FORMAT_VERSION
    read_format: int = field(default=FORMAT_VERSION, compare=False)
    path: str | None = field(default=None, compare=False)

    # -- reading -----------------------------------------------------------------------------------
    def to_json(self) -> dict:
        """The plain-JSON object written as ``summary.json`` (format 2)."""
        out = {
            "format_version": FORMAT_VERSION, "name": self.name, "title": self.title,
            "description": self.description, "model": self.model, "status": self.status,
            "feasible": self.feasible, "feasibility": list(self.feasibility),
            "condition": self.condition.to_json(), "targets": list(self.targets),
            "parameters": {name: entry.to_json() for name, entry in self.parameters.items()},
            "constraints": self.constraints, "least_squares": self.least_squares,
            "least_squares_derived": self.least_squares_derived, "posterior": self.posterior,
            "prior_vs_posterior": self.prior_vs_posterior, "diagnostics": self.diagnostics,
            "identifiability": self.identifiability, "warnings": list(self.warnings),
            "units": self.units, "provenance": self.provenance.to_json(),
        }
        if self.files is not None:
            out["files"] = self.files
        return out

    @cached_property
    def _json(self) -> dict:
        return self.to_json()

    def lookup(self, key: str, default=None):
        """The value at dotted path ``key`` of :meth:`to_json` (list positions as integers), or
        ``default`` where absent (the ``data-key`` of reports)."""
        return lookup(self._json, key, default)

    @property
    def file(self) -> str:
        """The summary's file for messages (``summary.json`` for one made in memory)."""
        return self.path or SUMMARY_FILE

    # -- what it says ------------------------------------------------------------------------------
    def with_files(self, files: dict) -> Summary:
        """A copy naming the result folder's files."""
        from dataclasses import replace

        return replace(self, files=files)

    def inputs_fingerprint(self) -> dict:
        """What this fit was made from (:func:`inputs_fingerprint` of its spec, data and
        version)."""
        return inputs_fingerprint(self.provenance.spec_sha256, target_data_items(self.targets),
                                  self.provenance.twitchfit_version)

    def unit(self, name: str, group: str = "parameters") -> str:
        """The unit of a parameter (``group="parameters"``) or derived quantity (``"derived"``)."""
        units = self.units.get(group) or {}
        if name in units:
            return units[name] or ""
        if group == "parameters" and name in self.parameters:
            return self.parameters[name].unit or ""
        return ""

    @classmethod
    def from_json(cls, data: dict, path=None) -> Summary:
        """Check a parsed ``summary.json`` (format 1 or 2) and return it as a :class:`Summary`.

        Parameters
        ----------
        data : dict
            The parsed JSON object (its ``format_version`` already checked by
            :func:`twitchfit.results.folder.parse_summary`).
        path : path, optional
            The file, for messages.

        Raises
        ------
        DataError
            At the first missing or ill-typed field, naming the file, the dotted field and the
            value.
        """
        file = str(path) if path is not None else SUMMARY_FILE
        check = _Checker(file)
        if not isinstance(data, dict):
            check.fail("must be a JSON object", "(top level)", type(data).__name__)
        read_format = data.get("format_version", 1)
        if isinstance(read_format, bool) or not isinstance(read_format, int) or not (
                1 <= read_format <= FORMAT_VERSION):
            check.fail(f"must be a whole number from 1 to {FORMAT_VERSION}", "format_version",
                       read_format)
        if read_format == 1:
            data = migrate_format1(data)
        return _from_checked(check, data, read_format, None if path is None else str(path))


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


# -- migration -------------------------------------------------------------------------------------

def _migrate_prior(prior):
    if not isinstance(prior, dict):
        return prior
    prior = dict(prior)
    describe = prior.pop("describe", None)
    if prior.get("description") is None and describe is not None:
        prior["description"] = describe
    interval = prior.pop("interval_90", None)
    if isinstance(interval, list) and len(interval) == 2:
        prior.setdefault("q05", interval[0])
        prior.setdefault("q95", interval[1])
    return prior


def migrate_format1(data: dict) -> dict:
    """A format-1 summary (twitchfit 0.1) as format 2: the duplicate keys dropped.

    Prior entries keep ``description`` (from ``describe`` where only that was written) and
    ``q05``/``q95`` (from ``interval_90`` where only that was written); the provenance keeps
    ``mcmc_seed`` (from ``seed`` where only that was written). Nothing else changes.
    """
    data = dict(data)
    data["format_version"] = FORMAT_VERSION
    parameters = data.get("parameters")
    if isinstance(parameters, dict):
        data["parameters"] = {name: ({**entry, "prior": _migrate_prior(entry.get("prior"))}
                                     if isinstance(entry, dict) else entry)
                              for name, entry in parameters.items()}
    provenance = data.get("provenance")
    if isinstance(provenance, dict):
        provenance = dict(provenance)
        seed = provenance.pop("seed", None)
        if provenance.get("mcmc_seed") is None and seed is not None:
            provenance["mcmc_seed"] = seed
        spec = provenance.get("spec")
        if isinstance(spec, dict) and isinstance(spec.get("parameters"), dict):
            provenance["spec"] = {**spec, "parameters": {
                name: ({**entry, "prior": _migrate_prior(entry.get("prior"))}
                       if isinstance(entry, dict) else entry)
                for name, entry in spec["parameters"].items()}}
        data["provenance"] = provenance
    return data


# -- checking a whole summary ----------------------------------------------------------------------

def _check_statistics(check: _Checker, block: dict, where: str) -> None:
    for name, entry in block.items():
        at = f"{where}.{name}"
        entry = check.check(entry, at, "dict")
        for key in _STATISTICS_KEYS:
            check.get(entry, key, at, "number?")
        check.get(entry, "n", at, "int?", required=False)
        check.get(entry, "n_non_finite", at, "int?", required=False)


def _check_targets(check: _Checker, targets: list) -> tuple:
    for index, target in enumerate(targets):
        where = f"targets[{index}]"
        target = check.check(target, where, "dict")
        kind = check.get(target, "kind", where, "str")
        if kind == "features":
            check.get(target, "literature", where, "str?", required=False)
            check.get(target, "source", where, "str?", required=False)
            for quantity in TARGET_QUANTITIES:
                value = check.get(target, quantity, where, "number?", required=quantity != "f_peak")
                if value is not None:
                    check.get(target, f"{quantity}_sd", where, "number?")
                    check.get(target, f"{quantity}_sd_origin", where, "str?", required=False)
        elif kind == "trace":
            data = check.get(target, "data", where, "dict")
            check.get(target, "noise_sd", where, "number?", required=False)
            check.get(target, "signal", where, "str?", required=False)
            check.get(data, "unit", f"{where}.data", "str?", required=False)
            check.get(data, "source", f"{where}.data", "str")
            check.get(data, "sha256", f"{where}.data", "str")
        else:
            check.fail("must be 'features' or 'trace'", f"{where}.kind", kind)
    return tuple(targets)


def _parameters(check: _Checker, declared: dict, least: dict, posterior: dict) -> dict:
    out = {}
    for name, entry in declared.items():
        where = f"parameters.{name}"
        entry = check.check(entry, where, "dict")
        vary = check.get(entry, "vary", where, "bool")
        value = check.get(entry, "value", where, "number")
        prior = check.get(entry, "prior", where, "dict?", required=False)
        out[name] = ParameterEntry(
            value=value, min=check.get(entry, "min", where, "number?", required=False),
            max=check.get(entry, "max", where, "number?", required=False), vary=vary,
            unit=check.get(entry, "unit", where, "str?", required=False),
            prior=None if prior is None else PriorEntry.from_json(prior, f"{where}.prior", check))
        if name in least:
            fitted = check.check(least[name], f"least_squares.parameters.{name}", "dict")
            check.get(fitted, "value", f"least_squares.parameters.{name}", "number?")
            check.get(fitted, "stderr", f"least_squares.parameters.{name}", "number?")
        elif vary:
            check.fail("a varied parameter has no least-squares entry",
                       f"least_squares.parameters.{name}")
    for name in posterior:
        if name not in declared:
            check.fail("posterior of a parameter that is not declared",
                       f"posterior.parameters.{name}")
    return out


def _from_checked(check: _Checker, data: dict, read_format: int, path: str | None) -> Summary:
    """Check every field the readers use, in the order a person would fix them (name, status
    first)."""
    name = check.get(data, "name", "", "str")
    if not name.strip():
        check.fail("must not be empty", "name", name)
    status = check.get(data, "status", "", "str")
    if status not in STATUSES:
        check.fail(f"unknown status; one of {', '.join(STATUSES)}", "status", status)
    warnings = check.get(data, "warnings", "", "list")
    for index, text in enumerate(warnings):
        check.check(text, f"warnings[{index}]", "str")
    targets = _check_targets(check, check.get(data, "targets", "", "list"))
    declared = check.get(data, "parameters", "", "dict")
    least = check.get(data, "least_squares", "", "dict")
    least_parameters = check.get(least, "parameters", "least_squares", "dict")
    for key in ("chisqr", "redchi", "aic", "bic"):
        check.get(least, key, "least_squares", "number?", required=False)
    check.get(least, "n_data", "least_squares", "int?", required=False)
    check.get(least, "success", "least_squares", "bool?", required=False)
    posterior = check.get(data, "posterior", "", "dict?")
    posterior_parameters = {}
    if posterior is not None:
        posterior_parameters = check.get(posterior, "parameters", "posterior", "dict")
        _check_statistics(check, posterior_parameters, "posterior.parameters")
        _check_statistics(check, check.get(posterior, "derived", "posterior", "dict"),
                          "posterior.derived")
    parameters = _parameters(check, declared, least_parameters, posterior_parameters)
    least_derived = check.get(data, "least_squares_derived", "", "dict")
    for key, value in least_derived.items():
        check.check(value, f"least_squares_derived.{key}", "number?")
    condition = check.get(data, "condition", "", "dict")
    provenance = check.get(data, "provenance", "", "dict")
    diagnostics = check.get(data, "diagnostics", "", "dict?", required=False)
    if diagnostics is not None:
        check.get(diagnostics, "converged", "diagnostics", "bool?", required=False)
        check.get(diagnostics, "n_draws", "diagnostics", "int?", required=False)
    widths = check.get(data, "prior_vs_posterior", "", "dict?", required=False) or {}
    for key, width in widths.items():
        width = check.check(width, f"prior_vs_posterior.{key}", "dict")
        check.get(width, "from_prior", f"prior_vs_posterior.{key}", "bool?", required=False)
    units = check.get(data, "units", "", "dict")
    for group in ("parameters", "derived"):
        for key, unit in (check.get(units, group, "units", "dict?", required=False) or {}).items():
            check.check(unit, f"units.{group}.{key}", "str?")
    feasibility = check.get(data, "feasibility", "", "list?", required=False) or []
    return Summary(
        name=name, title=check.get(data, "title", "", "str?"),
        description=check.get(data, "description", "", "str?", required=False),
        model=check.get(data, "model", "", "str"), status=status,
        feasible=check.get(data, "feasible", "", "bool"),
        feasibility=tuple(entry for entry in feasibility if isinstance(entry, dict)),
        condition=Condition(
            muscle=check.get(condition, "muscle", "condition", "str?", required=False),
            species=check.get(condition, "species", "condition", "str?", required=False),
            temperature_c=check.get(condition, "temperature_c", "condition", "number?",
                                    required=False),
            literature=check.get(condition, "literature", "condition", "str?", required=False)),
        targets=targets, parameters=parameters,
        constraints=check.get(data, "constraints", "", "dict?", required=False) or {"order": []},
        least_squares=least, least_squares_derived=least_derived, posterior=posterior,
        prior_vs_posterior=widths, diagnostics=diagnostics,
        identifiability=check.get(data, "identifiability", "", "dict?", required=False) or {},
        warnings=tuple(warnings), units=units,
        provenance=Provenance(
            twitchfit_version=check.get(provenance, "twitchfit_version", "provenance", "str"),
            spec_path=check.get(provenance, "spec_path", "provenance", "str?"),
            spec_sha256=check.get(provenance, "spec_sha256", "provenance", "str"),
            data_files=tuple(check.get(provenance, "data_files", "provenance", "list?",
                                       required=False) or ()),
            preprocessing=tuple(check.get(provenance, "preprocessing", "provenance", "list?",
                                          required=False) or ()),
            least_squares_seed=check.get(provenance, "least_squares_seed", "provenance", "int?",
                                         required=False),
            mcmc_seed=check.get(provenance, "mcmc_seed", "provenance", "int?", required=False),
            spec=check.get(provenance, "spec", "provenance", "dict?", required=False) or {}),
        files=check.get(data, "files", "", "dict?", required=False),
        read_format=read_format, path=path)


def parse_summary_file(raw: bytes, path) -> Summary:
    """A :class:`Summary` from the bytes of a ``summary.json`` (see :meth:`Summary.from_json`)."""
    return Summary.from_json(parse_summary(raw, path), path)


def read_summary(result_dir) -> Summary:
    """Read, check and (for format 1) migrate the ``summary.json`` of a result folder.

    Raises
    ------
    DataError
        If the folder has no ``summary.json``, it cannot be read, is not UTF-8 JSON, is from a newer
        twitchfit, or a field is missing or ill-typed (one line naming the file, field and value).
    """
    return parse_summary_file(*read_summary_bytes(result_dir))


# -- building the summary of a fit -----------------------------------------------------------------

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
    from ..fit.problem import DERIVED_UNITS

    units = {**DERIVED_UNITS, **prepared.problem.model.derived_units}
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

    from ..files import json_ready
    from ..fit.sampling import describe_distribution
    from ..version import __version__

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


def prior_entry(entry: dict, where: str, file: str = SUMMARY_FILE) -> PriorEntry:
    """A :class:`PriorEntry` from a plain-JSON prior entry (for figures drawn from a partial
    summary).

    Raises
    ------
    DataError
        If a field is ill-typed (naming ``file`` and ``where``).
    """
    check = _Checker(file)
    return PriorEntry.from_json(check.check(entry, where, "dict"), where, check)
