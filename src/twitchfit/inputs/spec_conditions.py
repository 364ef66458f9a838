"""The ``[temperature]`` table of a multi-condition spec, and each target's temperature.

A spec with ``[temperature]`` fits targets made at several temperatures with one set of rates at
the reference temperature ``reference_c`` and one temperature coefficient per rate (or one shared
by all): ``k(T) = k(T_ref) Q10 ** ((T - T_ref) / 10)``, or the Arrhenius form
(:mod:`twitchfit.model.temperature`). The coefficients are parameters like any other
(``[parameters.q10_<rate>]``, with bounds and a prior); every other parameter (onset, amplitude,
noise) is shared by all targets. Each target has its temperature: ``temperature_c`` in the target,
or for a literature target the middle of its row's temperature range.

Read by :func:`twitchfit.inputs.spec.load_spec` (which owns the reader and its error wording);
used by :mod:`twitchfit.fit.conditions`. Not for checking the values of the coefficients
(their parameters are checked like every parameter).
"""
from __future__ import annotations

from dataclasses import dataclass

from ..model.base import ParameterInfo
from ..model.temperature import FORMS, TEMPERATURE_RANGE_C, coefficient_name, rate_names
from .spec_schema import section_keys
from .spec_types import FeaturesTarget

_TEMPERATURE_KEYS = section_keys("temperature")


@dataclass(frozen=True)
class TemperatureSpec:
    """The checked ``[temperature]`` table and the temperature of every target.

    Attributes
    ----------
    reference_c : float, degrees C
        T_ref: the declared rates are those at T_ref.
    form : str
        ``"q10"`` or ``"arrhenius"``.
    rates : tuple of str
        The rates that depend on temperature, in the model's order.
    coefficients : dict of str to str
        For each of ``rates``, the parameter holding its coefficient (``q10_<rate>``, or ``q10``
        for all when shared; ``activation_energy...`` for the Arrhenius form).
    target_temperatures : tuple of float, degrees C
        One per target, in file order.
    """

    reference_c: float
    form: str
    rates: tuple
    coefficients: dict
    target_temperatures: tuple

    @property
    def shared(self) -> bool:
        """True when every rate has the same coefficient parameter."""
        return len(set(self.coefficients.values())) == 1 and len(self.rates) > 1

    @property
    def coefficient_names(self) -> tuple[str, ...]:
        """The coefficient parameters, each once, in the order of ``rates``."""
        return tuple(dict.fromkeys(self.coefficients.values()))

    def vocabulary(self) -> dict[str, ParameterInfo]:
        """The coefficient parameters a spec may (and must) declare."""
        if self.form == "q10":
            unit, meaning = "", "Q10 of {}: its factor per 10 degrees C"
        else:
            unit, meaning = "kJ/mol", "Arrhenius activation energy of {}"
        out = {}
        for rate, name in self.coefficients.items():
            rates = ", ".join(self.rates) if self.shared else rate
            out[name] = ParameterInfo(name, unit, meaning.format(rates), positive=True)
        return out

    def summary(self) -> dict:
        """Plain-JSON summary (temperatures in degrees C)."""
        return {"reference_c": self.reference_c, "form": self.form, "rates": list(self.rates),
                "coefficients": dict(self.coefficients), "shared": self.shared,
                "target_temperatures_c": list(self.target_temperatures)}

    @classmethod
    def from_summary(cls, summary: dict) -> TemperatureSpec:
        """The object whose :meth:`summary` is ``summary`` (as a result folder stores it)."""
        return cls(float(summary["reference_c"]), summary["form"], tuple(summary["rates"]),
                   dict(summary["coefficients"]),
                   tuple(float(t) for t in summary["target_temperatures_c"]))


def _temperature(reader, value, key: str) -> float:
    number = reader.as_number(value, key)
    low, high = TEMPERATURE_RANGE_C
    if not low <= number <= high:
        reader.fail(f"must be between {low:g} and {high:g} degrees C (beyond where any muscle "
                    f"works), got {value!r}", key, value)
    return number


def read_temperature(reader, data: dict, model, targets: tuple) -> TemperatureSpec | None:
    """The ``[temperature]`` table of a spec (None without one).

    Parameters
    ----------
    reader : twitchfit.inputs.spec._Reader
        The spec's reader (its checks name the file and the key).
    data : dict
        The parsed TOML.
    model : twitchfit.model.base.TwitchModel
    targets : tuple
        The spec's checked targets.

    Raises
    ------
    SpecError
        An unknown key or form, a name in ``rates`` that is not a rate of the model, a target
        without a temperature, or ``temperature_c`` in a target of a spec without
        ``[temperature]``.
    """
    table = reader.table(data, "temperature", "")
    raw_targets = data.get("targets") or []
    if table is None:
        for index, entry in enumerate(raw_targets):
            if isinstance(entry, dict) and "temperature_c" in entry:
                reader.fail("a target's temperature_c needs a [temperature] table saying how the "
                            "rates depend on it", f"targets[{index}].temperature_c",
                            entry["temperature_c"])
        return None
    reader.check_keys(table, _TEMPERATURE_KEYS, "temperature", "[temperature]")
    reference = _temperature(reader, reader.get(table, "reference_c", "temperature", True, None),
                             "temperature.reference_c")
    form = reader.string(table, "form", "temperature", required=False, default="q10",
                         choices=FORMS)
    rates = read_rates(reader, table, "temperature", data, model)
    shared = reader.boolean(table, "shared", "temperature", default=False)
    coefficients = {rate: coefficient_name(form, None if shared else rate) for rate in rates}
    temperatures = []
    for index, (target, entry) in enumerate(zip(targets, raw_targets)):
        key = f"targets[{index}].temperature_c"
        if "temperature_c" in entry:
            temperatures.append(_temperature(reader, entry["temperature_c"], key))
        elif isinstance(target, FeaturesTarget) and target.literature is not None:
            temperatures.append(_literature_temperature(reader, target.literature, key))
        else:
            reader.fail("with [temperature] every target needs its temperature_c (degrees C)",
                        key, None)
    return TemperatureSpec(reference, form, rates, coefficients, tuple(temperatures))


def read_rates(reader, table: dict, section: str, data: dict, model) -> tuple[str, ...]:
    """The ``rates`` of a section (``temperature`` or ``pooling``), in the model's order;
    default every varied rate (unit 1/ms) declared in ``[parameters]``.

    Raises
    ------
    SpecError
        Not a non-empty array of names, a name that is not a rate of the model, or a repeat.
    """
    model_rates = rate_names(model)
    declared = data.get("parameters") if isinstance(data.get("parameters"), dict) else {}
    rates = table.get("rates")
    key = f"{section}.rates"
    if rates is None:
        rates = [name for name in model_rates if isinstance(declared.get(name), dict)
                 and declared[name].get("vary", True) is not False]
    if not isinstance(rates, list) or not rates or not all(isinstance(r, str) for r in rates):
        reader.fail(f"must be a non-empty array of rate names ({', '.join(model_rates)}), got "
                    f"{rates!r}", key, rates)
    for name in rates:
        if name not in model_rates:
            reader.fail(f"{name!r} is not a rate of model {model.name!r} (its rates, unit 1/ms: "
                        f"{', '.join(model_rates)})", key, rates)
    if len(set(rates)) != len(rates):
        reader.fail(f"names a rate twice: {rates!r}", key, rates)
    return tuple(name for name in model_rates if name in rates)


def _literature_temperature(reader, row_id: str, key: str) -> float:
    """The middle of a literature row's temperature range, degrees C."""
    import math

    from .literature import get_literature_row, load_literature

    if reader.literature is None:
        reader.literature = load_literature()
    row = get_literature_row(row_id, reader.literature)
    try:
        low, high = float(row["temp_min_c"]), float(row["temp_max_c"])
    except (TypeError, ValueError):
        low = high = math.nan
    if not (math.isfinite(low) and math.isfinite(high)):
        reader.fail(f"literature row {row_id!r} gives no temperature; give temperature_c", key,
                    row_id)
    return 0.5 * (low + high)


def check_coefficients(reader, temperature: TemperatureSpec | None, parameters: dict) -> None:
    """Every rate of the temperature model and every coefficient is declared in
    ``[parameters]``."""
    if temperature is None:
        return
    for name in (*temperature.rates, *temperature.coefficient_names):
        if name not in parameters:
            what = "rate" if name in temperature.rates else "temperature coefficient"
            reader.fail(f"the {what} {name} of [temperature] must be declared "
                        f"([parameters.{name}], with bounds and a prior)", f"parameters.{name}")
