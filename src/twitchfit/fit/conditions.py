"""The objective of a multi-condition fit: targets at several temperatures, one temperature model.

:class:`TemperatureProblem` is a :class:`~twitchfit.fit.problem.Problem` whose rates are those at
the reference temperature and whose targets each carry a temperature: every target is predicted
with its rates moved to its own temperature (:func:`twitchfit.model.temperature.at_temperature`),
every other parameter (onset, amplitude, noise) shared. Its derived quantities are the features
at the reference temperature and each twitch time's own Q10 there (``t_c_q10``, ``t_half_q10``:
``t(T_ref) / t(T_ref + 10)`` of the model's twitch, without the onset latency), and for the
Arrhenius form each rate's Q10 at T_ref (``q10_<rate>``).

Which parameters are rates, and so may depend on temperature, is the model's
(:func:`twitchfit.model.temperature.rate_names`); nothing here names one. Not for pooling across
recordings.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.temperature import at_temperature, coefficient_name, q10_from_activation_energy
from .per_target import PerTargetParameters
from .problem import Problem

#: The twitch times whose own Q10 a temperature fit derives.
TIME_Q10_NAMES = ("t_c_q10", "t_half_q10")


@dataclass(frozen=True)
class TemperatureProblem(PerTargetParameters, Problem):
    """A :class:`Problem` with a temperature per target (see the module docstring).

    Attributes
    ----------
    temperature : twitchfit.inputs.spec_conditions.TemperatureSpec
        Reference temperature, form, rates and their coefficient parameters.
    target_temperatures : dict of str to float
        Temperature (degrees C) of each target, by its label (``targets[0]`` ...).
    """

    temperature: object = None
    target_temperatures: dict = None

    def __post_init__(self):
        super().__post_init__()
        self._index["raw_keys"] = set(self._index["fixed"]) | set(self._index["column"])

    # -- conditions --------------------------------------------------------------------------------
    def at(self, full: dict, temperature_c) -> dict:
        """Parameters at ``temperature_c`` (degrees C) from those at the reference, completed by
        the model (e.g. a product of rates recomputed)."""
        raw = {name: value for name, value in full.items() if name in self._index["raw_keys"]}
        spec = self.temperature
        moved = at_temperature(raw, spec.coefficients, spec.form, temperature_c, spec.reference_c)
        return self.model.complete(moved)

    def target_parameters(self, full: dict, label: str) -> dict:
        """Parameters at the temperature of the target ``label``; at the reference temperature
        for anything else (a figure's probe)."""
        if label not in self.target_temperatures:
            return full
        return self.at(full, self.target_temperatures[label])

    # -- derived -------------------------------------------------------------------------------
    @property
    def extra_derived_units(self) -> dict:
        """Units of :data:`TIME_Q10_NAMES` (and of each rate's Q10 for the Arrhenius form)."""
        out = dict.fromkeys(TIME_Q10_NAMES, "")
        if self.temperature.form == "arrhenius":
            out.update(dict.fromkeys((coefficient_name("q10", rate)
                                      for rate in self.temperature.rates), ""))
        return out

    def derived(self, theta) -> dict[str, np.ndarray]:
        """The features at the reference temperature, the Q10 of t_c and t_half there and, for
        the Arrhenius form, each rate's Q10; arrays (m,)."""
        out = super().derived(theta)
        full = self.full_parameters(theta)
        m = np.atleast_2d(theta).shape[0]
        reference = self.temperature.reference_c
        cold = self.model.shape_features(full)
        warm = self.model.shape_features(self.at(full, reference + 10.0))
        for name, feature in zip(TIME_Q10_NAMES, ("t_c", "t_half")):
            out[name] = np.broadcast_to(cold[feature] / warm[feature], (m,)).copy()
        if self.temperature.form == "arrhenius":
            for rate, coefficient in self.temperature.coefficients.items():
                out[coefficient_name("q10", rate)] = np.broadcast_to(
                    q10_from_activation_energy(full[coefficient], reference), (m,)).copy()
        return out
