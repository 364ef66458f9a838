"""Temperature dependence of a model's rates: the Q10 form and the Arrhenius form, per rate.

Pure functions of numbers; the fit's use of them (which rates, which coefficient parameters, the
reference temperature of a spec) is :mod:`twitchfit.fit.conditions`. Temperatures in degrees C,
activation energies in kJ/mol.

- Q10: ``k(T) = k(T_ref) * Q10 ** ((T - T_ref) / 10)``.
- Arrhenius: ``k(T) = k(T_ref) * exp(-E_a / R * (1 / T - 1 / T_ref))`` with T in kelvin.

Which parameters are rates is the model's (:func:`rate_names`: those of unit ``1/ms``).
Scaling every rate of a linear twitch model by one factor ``s`` scales its time axis by ``1 / s``;
so one coefficient shared by every rate leaves ``t_half / t_c`` unchanged, and only separate
coefficients can make relaxation more temperature-sensitive than contraction.
"""
from __future__ import annotations

import numpy as np

#: The gas constant, kJ / (mol K).
GAS_CONSTANT = 8.314462618e-3
#: 0 degrees C in kelvin.
ZERO_CELSIUS_K = 273.15
#: The temperature forms a spec may name.
FORMS = ("q10", "arrhenius")
#: Unit of a rate.
RATE_UNIT = "1/ms"
#: The temperatures a spec or a prediction may name, degrees C (beyond where any muscle works).
TEMPERATURE_RANGE_C = (-50.0, 100.0)


def rate_names(model) -> tuple[str, ...]:
    """The parameters of ``model`` that are rates (unit ``1/ms``), in the model's order."""
    return tuple(info.name for info in model.parameters if info.unit == RATE_UNIT)


def coefficient_name(form: str, rate: str | None) -> str:
    """The parameter holding a rate's temperature coefficient: ``q10_<rate>`` or
    ``activation_energy_<rate>``; ``q10`` or ``activation_energy`` when shared (``rate`` None)."""
    stem = "q10" if form == "q10" else "activation_energy"
    return stem if rate is None else f"{stem}_{rate}"


def temperature_factor(form: str, coefficient, temperature_c, reference_c: float):
    """The factor ``k(T) / k(T_ref)``.

    Parameters
    ----------
    form : str
        ``"q10"`` or ``"arrhenius"``.
    coefficient : float or ndarray
        Q10 (dimensionless, > 0) or the activation energy (kJ/mol).
    temperature_c : float or ndarray
        Temperature T, degrees C.
    reference_c : float
        Reference temperature T_ref, degrees C.

    Returns
    -------
    float or ndarray
        Broadcast over ``coefficient`` and ``temperature_c``; 1 at ``T == T_ref``.
    """
    coefficient = np.asarray(coefficient, dtype=float)
    temperature_c = np.asarray(temperature_c, dtype=float)
    if form == "q10":
        return np.exp(np.log(coefficient) * (temperature_c - reference_c) / 10.0)
    if form == "arrhenius":
        inverse = (1.0 / (temperature_c + ZERO_CELSIUS_K) - 1.0 / (reference_c + ZERO_CELSIUS_K))
        return np.exp(-coefficient / GAS_CONSTANT * inverse)
    raise ValueError(f"unknown temperature form {form!r}; one of {', '.join(FORMS)}")


def q10_from_activation_energy(activation_energy, temperature_c: float):
    """The Q10 over ``[T, T + 10]`` of an Arrhenius rate (kJ/mol; T in degrees C)."""
    return temperature_factor("arrhenius", activation_energy, temperature_c + 10.0, temperature_c)


def at_temperature(values: dict, coefficients: dict, form: str, temperature_c,
                   reference_c: float) -> dict:
    """Parameter values with each rate moved from ``T_ref`` to ``T``.

    Parameters
    ----------
    values : dict of str to float or ndarray (m,)
        Parameters at the reference temperature.
    coefficients : dict of str to str
        For each rate, the name (a key of ``values``) of its coefficient.
    form, temperature_c, reference_c
        As for :func:`temperature_factor`.

    Returns
    -------
    dict
        A copy of ``values``, the rates multiplied by their factors.
    """
    out = dict(values)
    for rate, coefficient in coefficients.items():
        out[rate] = values[rate] * temperature_factor(form, values[coefficient], temperature_c,
                                                      reference_c)
    return out
