"""Parameters declared once and fitted once per condition: ``per = "target"`` and its kin.

In a spec with several targets every parameter is shared by all of them, or a function of their
condition (a rate with ``[temperature]``, a pooled rate with ``[pooling]``), or, with ``per`` in
its ``[parameters.NAME]`` table, one parameter per condition:

- ``per = "target"``: one copy per target, ``NAME_target0``, ``NAME_target1`` ... (the index of
  ``targets[i]``);
- ``per = "temperature"`` (with ``[temperature]``): one copy per distinct target temperature,
  ``NAME_5c``, ``NAME_4p5c`` (4.5 degrees C), ``NAME_m2c`` (-2 degrees C);
- ``per = "recording"`` (with ``[pooling]``): one copy per recording id, ``NAME_<recording>``.

Each copy takes the declared table's value, bounds and prior (independent copies: no pooling
between them) and appears by its name wherever parameters do (summary, ``posterior.nc``, report,
database). Only a varied parameter may be per condition, and not a rate that ``[temperature]``
or ``[pooling]`` already makes a function of the condition; not ``noise_sd`` (least squares
estimates one fitted noise level: give each trace its own ``noise_sd`` instead).

Read by :func:`twitchfit.inputs.spec.load_spec` after the parameters; the problem that predicts
each target with its own copies is :mod:`twitchfit.fit.per_condition`.
"""
from __future__ import annotations

from dataclasses import dataclass

#: What a parameter may be per, and the spec table each needs (None: none).
PER_CHOICES = {"target": None, "temperature": "temperature", "recording": "pooling"}
#: The parameter that cannot be per condition (least squares estimates one fitted noise level).
NOT_PER_CONDITION = "noise_sd"


def temperature_suffix(temperature_c: float) -> str:
    """The name suffix of a temperature (degrees C): ``5c``, ``4p5c``, ``m2c``."""
    text = f"{float(temperature_c):g}"
    return text.replace("-", "m").replace(".", "p") + "c"


@dataclass(frozen=True)
class PerConditionSpec:
    """The parameters of a spec that are per condition, and each target's copy of them.

    Attributes
    ----------
    per : dict of str to str
        For each such parameter (in declaration order), what it is per: ``"target"``,
        ``"temperature"`` or ``"recording"``.
    target_copies : dict of str to tuple of str
        For each such parameter, the name of the copy each target uses, in target order
        (targets of one temperature or recording share their copy).
    geometric : dict of str to bool
        For each such parameter, whether what stands for it outside any one target (the
        features a fit reports) is the geometric mean of its copies (a parameter fitted in its
        logarithm) or the arithmetic mean.
    """

    per: dict
    target_copies: dict
    geometric: dict = None

    def copies(self, name: str) -> tuple[str, ...]:
        """The distinct copies of ``name``, in the order of their first target."""
        return tuple(dict.fromkeys(self.target_copies[name]))

    @property
    def copy_names(self) -> tuple[str, ...]:
        """Every copy of every per-condition parameter."""
        return tuple(copy for name in self.per for copy in self.copies(name))

    def target_parameters(self, index: int) -> dict:
        """``{parameter: copy}`` of the target ``targets[index]``."""
        return {name: copies[index] for name, copies in self.target_copies.items()}

    def summary(self) -> dict:
        """Plain-JSON summary: per parameter, what it is per, its copies and each target's."""
        return {name: {"per": self.per[name], "copies": list(self.copies(name)),
                       "target_copies": list(self.target_copies[name]),
                       "mean": "geometric" if self.geometric[name] else "arithmetic"}
                for name in self.per}

    @classmethod
    def from_summary(cls, summary: dict) -> PerConditionSpec:
        """The object whose :meth:`summary` is ``summary`` (as a result folder stores it)."""
        return cls({name: entry["per"] for name, entry in summary.items()},
                   {name: tuple(entry["target_copies"]) for name, entry in summary.items()},
                   {name: entry["mean"] == "geometric" for name, entry in summary.items()})


def _suffixes(per: str, n_targets: int, temperature, pooling) -> list[str]:
    if per == "target":
        return [f"target{index}" for index in range(n_targets)]
    if per == "temperature":
        return [temperature_suffix(value) for value in temperature.target_temperatures]
    return list(pooling.target_recordings)


def read_per_condition(reader, data: dict, parameters: dict, n_targets: int, temperature,
                       pooling) -> PerConditionSpec | None:
    """The per-condition parameters of a spec (None when every parameter is shared).

    Parameters
    ----------
    reader : twitchfit.inputs.spec._Reader
        Fails naming the file, the key (``parameters.NAME.per``) and the value.
    data : dict
        The spec file's TOML, where ``per`` is read.
    parameters : dict of str to ParameterSpec
        The checked parameters.
    n_targets : int
        The number of targets.
    temperature : TemperatureSpec or None
    pooling : PoolingSpec or None

    Raises
    ------
    SpecError
        ``per`` not one of :data:`PER_CHOICES`, or its table missing; on a fixed parameter, on a
        rate or coefficient of ``[temperature]`` or a pooled rate; a single condition (one copy);
        or a copy's name already declared.
    """
    tables = data.get("parameters") if isinstance(data.get("parameters"), dict) else {}
    per, target_copies = {}, {}
    for name, table in tables.items():
        if not isinstance(table, dict) or "per" not in table or name not in parameters:
            continue
        key = f"parameters.{name}.per"
        value = reader.string(table, "per", f"parameters.{name}", choices=tuple(PER_CHOICES))
        needs = PER_CHOICES[value]
        condition = {"temperature": temperature, "pooling": pooling}.get(needs)
        if needs is not None and condition is None:
            reader.fail(f"per = {value!r} needs a [{needs}] table giving each target's {value}",
                        key, value)
        if not parameters[name].vary:
            reader.fail(f"{name} is fixed (vary = false): only a varied parameter can have a "
                        "copy per condition", key, value)
        if name == NOT_PER_CONDITION:
            reader.fail(f"{name} cannot have a copy per condition yet (least squares estimates "
                        "one noise level); give each trace target its own noise_sd instead",
                        key, value)
        if temperature is not None and name in (*temperature.rates,
                                                *temperature.coefficient_names):
            reader.fail(f"{name} is already a function of temperature ([temperature]); a "
                        "parameter is shared, per condition or a function of it, not two",
                        key, value)
        if pooling is not None and name in pooling.rates:
            reader.fail(f"{name} is already pooled across recordings ([pooling]); a parameter "
                        "is shared, per condition or pooled, not two", key, value)
        copies = tuple(f"{name}_{suffix}"
                       for suffix in _suffixes(value, n_targets, temperature, pooling))
        if len(set(copies)) < 2:
            reader.fail(f"the targets have only one {value} between them: one copy of {name} is "
                        "the shared parameter; drop per", key, value)
        for copy in copies:
            if copy in parameters:
                reader.fail(f"the copy {copy} of {name} is already a parameter of the spec",
                            key, value)
        per[name] = value
        target_copies[name] = copies
    if not per:
        return None
    every = [copy for name in per for copy in dict.fromkeys(target_copies[name])]
    if len(set(every)) != len(every):
        reader.fail("two per-condition parameters make copies of the same name: "
                    f"{', '.join(every)}", "parameters", sorted(per))
    return PerConditionSpec(per, target_copies,
                            {name: parameters[name].log_scale for name in per})
