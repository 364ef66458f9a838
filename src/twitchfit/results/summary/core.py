"""The :class:`Summary` of a fit: its fixed fields, and reading one from plain JSON with every field
checked (format 1 migrated first)."""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

from ...model.vocabulary import NOISE_MODELS, STATUSES
from ..fingerprint import inputs_fingerprint, target_data_items
from .checker import STATISTICS_KEYS, Checker
from .file import FORMAT_VERSION, SUMMARY_FILE, parse_summary, read_summary_bytes
from .migrate import migrate_format1
from .parts import CheckResult, Condition, ParameterEntry, PriorEntry, Provenance, lookup

#: Features a features target may state.
TARGET_QUANTITIES = ("t_c", "t_half", "f_peak")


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
        ``source``; traces: ``path``, ``format``, ``signal``, ``noise_sd``, ``data`` with
        ``sha256``, ``source``, ``unit``, ``steps``, and ``noise``, the noise model's choice:
        ``model``, ``reason``, for AR(p) ``order`` and ``coefficients``).
    parameters : dict of str to ParameterEntry
        The declared parameters, in spec order.
    constraints : dict
        ``{"order": [names]}``: parameters constrained to decrease in this order.
    least_squares : dict
        ``parameters`` (``{name: {"value", "stderr"}}``), ``chisqr``, ``redchi``, ``aic``, ``bic``,
        ``n_data``, ``n_varied``, ``n_starts``, ``success``, ``message``, ``method``, ...;
        ``log_likelihood`` (the full log-likelihood at the optimum under the noise model, for
        model comparison; absent from summaries written before it, which read as None).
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
    checks : tuple of CheckResult
        The checks of the finished fit (:mod:`twitchfit.fit.predictive`,
        :mod:`twitchfit.fit.plausibility`), failed ones first in the report; one failed check turns
        ``ok`` into ``check``. Empty for a summary written before there were checks (format 1, or
        format 2 without the field).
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
    checks: tuple = ()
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
            "checks": [entry.to_json() for entry in self.checks],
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
    @property
    def failed_checks(self) -> tuple:
        """The checks that failed, in the order they were made."""
        return tuple(entry for entry in self.checks if not entry.passed)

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

    def data_unit(self, name: str) -> str:
        """:meth:`unit` of a parameter in the unit of the fitted traces where they have one (for
        reports and figures; ``summary.json`` keeps the model's units): see
        :func:`in_data_units`."""
        traces = [target for target in self.targets
                  if isinstance(target, dict) and target.get("kind") == "trace"]

        def unit_of(target):  # a CSV that names no unit says "unspecified": no unit to use
            unit = (target.get("data") or {}).get("unit")
            return None if unit in (None, "", "unspecified") else unit

        signal = {unit_of(target) for target in traces}
        force = {unit_of(target) for target in traces if target.get("signal", "force") == "force"}
        return in_data_units(name, self.unit(name),
                             signal.pop() if len(signal) == 1 else None,
                             force.pop() if len(force) == 1 else None)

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
        check = Checker(file)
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


def _check_statistics(check: Checker, block: dict, where: str) -> None:
    for name, entry in block.items():
        at = f"{where}.{name}"
        entry = check.check(entry, at, "dict")
        for key in STATISTICS_KEYS:
            check.get(entry, key, at, "number?")
        check.get(entry, "n", at, "int?", required=False)
        check.get(entry, "n_non_finite", at, "int?", required=False)


def _check_targets(check: Checker, targets: list) -> tuple:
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
            noise = check.get(target, "noise", where, "dict?", required=False)
            if noise is not None:
                _check_noise(check, noise, f"{where}.noise")
        else:
            check.fail("must be 'features' or 'trace'", f"{where}.kind", kind)
    return tuple(targets)


def _check_noise(check: Checker, noise: dict, where: str) -> None:
    """A trace's noise choice (:func:`twitchfit.fit.noise.choose_noise_model`): the model, its
    reason and, for AR(p), the order and its coefficients."""
    model = check.get(noise, "model", where, "str")
    if model not in NOISE_MODELS or model == "auto":
        check.fail("must be 'white', 'ar1' or 'ar'", f"{where}.model", model)
    check.get(noise, "reason", where, "str")
    check.get(noise, "n", where, "int?", required=False)
    if model != "ar":
        return
    order = check.get(noise, "order", where, "int")
    coefficients = check.get(noise, "coefficients", where, "list")
    if len(coefficients) != order or order < 1:
        check.fail(f"must list order = {order} (>= 1) coefficients", f"{where}.coefficients",
                   coefficients)
    for k, value in enumerate(coefficients):
        check.check(value, f"{where}.coefficients[{k}]", "number")


def _parameters(check: Checker, declared: dict, least: dict, posterior: dict) -> dict:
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


def _from_checked(check: Checker, data: dict, read_format: int, path: str | None) -> Summary:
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
    for key in ("chisqr", "redchi", "aic", "bic", "log_likelihood"):
        check.get(least, key, "least_squares", "number?", required=False)
    check.get(least, "n_data", "least_squares", "int?", required=False)
    check.get(least, "n_varied", "least_squares", "int?", required=False)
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
        checks=tuple(CheckResult.from_json(entry, f"checks[{index}]", check)
                     for index, entry in enumerate(check.get(data, "checks", "", "list?",
                                                             required=False) or [])),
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


def in_data_units(name: str, unit: str, signal_unit: str | None, force_unit: str | None) -> str:
    """A parameter's unit in the data's own unit.

    Parameters
    ----------
    name, unit : str
        The parameter and its unit as the model states it.
    signal_unit, force_unit : str or None
        The one unit of all fitted traces, and of the fitted force traces (None: none or several).

    Returns
    -------
    str
        ``signal units`` (baseline, noise_sd, scale) in ``signal_unit`` (e.g. ``mN``), and the
        amplitude of a force fit in ``force_unit/ms^2`` (the force is ``amplitude t^2`` times a
        dimensionless divided difference) instead of ``1/ms^2``; other units as they are.
    """
    if signal_unit and unit and unit.startswith("signal units"):
        return signal_unit + unit[len("signal units"):]
    if force_unit and name == "amplitude" and unit == "1/ms^2":
        return f"{force_unit}/ms^2"
    return unit
