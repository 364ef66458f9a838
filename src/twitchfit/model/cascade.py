"""The paper's linear three-stage cascade (Neidhard-Doll et al. 2004) as a :class:`TwitchModel`.

``P' = -k1 P, P(0) = p0; C' = k1_star P - k2 C; F' = k2_star C - k3 F``. The force shape depends on
the three rates only and is symmetric in them; ``k1_star``, ``k2_star`` and ``p0`` enter the force
only as the product ``amplitude = p0 k1_star k2_star``, which a spec may declare instead. The
numerics live in :mod:`twitchfit.model.closed_form`, :mod:`twitchfit.model.features` and
:mod:`twitchfit.model.feasibility`; this module only says what they mean to a fit.
"""
from __future__ import annotations

import numpy as np

from .base import ModelDefinitionError, ParameterInfo, Reachability, TwitchModel
from .closed_form import shape_matrix
from .feasibility import MINIMUM_RATIO, describe, feasibility
from .features import shape_features_of_rates
from .mechanics import viscoelastic_constants_array
from .parameters import PAPER_PARAMETERS, PARAMETER_UNITS
from .uniform_grid import shape_matrix_uniform, sum_of_squares_uniform

#: Factors of the cascade's force amplitude.
AMPLITUDE_FACTORS = ("p0", "k1_star", "k2_star")


class Cascade(TwitchModel):
    """The biomimetic model: a linear cascade of SR permeability, free calcium and force."""

    name = "biomimetic"
    title = ("the biomimetic twitch model of Neidhard-Doll et al. (2004): SR calcium permeability "
             "P, free calcium C and force F in a linear cascade")
    equations = ("P\u2032 = \u2212k1 P, C\u2032 = k1* P \u2212 k2 C, F\u2032 = k2* C \u2212 k3 F, "
                 "P(0) = p0, time in ms")
    parameters = (
        ParameterInfo("k1", PARAMETER_UNITS["k1"],
                      "decay rate of the SR calcium permeability P (how fast release "
                      "stops)"),
        ParameterInfo("k1_star", PARAMETER_UNITS["k1_star"],
                      "calcium release per unit SR permeability", default=PAPER_PARAMETERS.k1_star),
        ParameterInfo("k2", PARAMETER_UNITS["k2"],
                      "calcium removal rate (re-uptake and binding of free calcium C)"),
        ParameterInfo("k2_star", PARAMETER_UNITS["k2_star"],
                      "force generation per unit free calcium", default=PAPER_PARAMETERS.k2_star),
        ParameterInfo("k3", PARAMETER_UNITS["k3"], "force relaxation rate"),
        ParameterInfo("p0", PARAMETER_UNITS["p0"],
                      "initial SR calcium permeability after one action potential",
                      default=PAPER_PARAMETERS.p0),
        ParameterInfo("amplitude", "1/ms^2", "overall force scale (stands for p0 k1* k2*)"),
    )
    signals = ("force", "calcium")
    symmetric = {"force": frozenset({"k1", "k2", "k3"}), "calcium": frozenset({"k1", "k2"})}
    default_order = ("k1", "k2", "k3")
    order_names = ("k1", "k1_star", "k2", "k2_star", "k3")
    derived_units = {"tau3": "ms", "tau2_star": "ms", "c1": "force ms/length",
                     "c12": "force ms/length", "c2": "force ms/length"}
    mechanics = True
    compiled_shape = ("k1", "k2", "k3")
    compiled_gain = "amplitude"
    short_title = "linear cascade"
    boundary_description = "k1 = k2 = k3"
    derived_meanings = {
        "tau3": "relaxation time constant tau3 = 1/k3",
        "tau2_star": "time constant tau2* = (dF/dC)/k2*",
        "c1": "active dashpot c1",
        "c12": "series combination c12 of the dashpots",
        "c2": "passive dashpot c2",
    }

    def check_declared(self, declared: dict, signals: set) -> None:
        """k1, k2, k3 always; p0, k1_star, k2_star unless ``amplitude`` stands for them (then none
        of them may vary, and a calcium trace still needs p0 and k1_star)."""
        for name in ("k1", "k2", "k3"):
            if name not in declared:
                raise ModelDefinitionError(f"the rate {name} must be declared "
                                           f"([parameters.{name}])",
                                           f"parameters.{name}")
        if "amplitude" in declared:
            for name in AMPLITUDE_FACTORS:
                if declared.get(name):
                    raise ModelDefinitionError(
                        f"{name} has vary = True, but it cannot vary when amplitude (= p0 k1_star "
                        "k2_star) is declared: the force identifies only the product; set vary = "
                        "false or drop amplitude", f"parameters.{name}.vary", True)
            needed = ("p0", "k1_star") if "calcium" in signals else ()
        else:
            needed = AMPLITUDE_FACTORS
        for name in needed:
            if name not in declared:
                reason = ("a calcium trace target needs it" if "amplitude" in declared
                          else "declare it, or declare amplitude instead of p0, k1_star and "
                               "k2_star")
                raise ModelDefinitionError(f"parameter {name} must be declared ({reason})",
                                           f"parameters.{name}")

    def complete(self, values: dict) -> dict:
        """Add ``amplitude = p0 k1_star k2_star`` unless it is a parameter of its own."""
        if "amplitude" not in values:
            values["amplitude"] = values["p0"] * values["k1_star"] * values["k2_star"]
        return values

    def gain(self, values: dict, signal: str = "force"):
        """``amplitude`` for the force, ``p0 k1_star`` for the calcium."""
        if signal == "calcium":
            return values["p0"] * values["k1_star"]
        return values["amplitude"]

    def shape_matrix(self, time, values: dict, onset, signal: str = "force") -> np.ndarray:
        m = int(np.shape(onset)[0]) if np.ndim(onset) else 1
        rates = [np.broadcast_to(values[name], (m,)) for name in ("k1", "k2", "k3")]
        return shape_matrix(time, *rates, np.broadcast_to(onset, (m,)), signal=signal)

    def shape_matrix_uniform(self, time, step, values: dict, onset, signal: str = "force",
                             out=None) -> np.ndarray:
        """The exact solution advanced by its transition matrix (:mod:`.uniform_grid`)."""
        onset = np.atleast_1d(onset)
        m = onset.shape[0]
        rates = [values[name] if np.shape(values[name]) == (m,)
                 else np.broadcast_to(values[name], (m,)) for name in ("k1", "k2", "k3")]
        return shape_matrix_uniform(time, step, *rates, onset, signal=signal, out=out)

    def sum_of_squares_uniform(self, time, step, values: dict, onset, gain, baseline, data,
                               phi=None, signal: str = "force"):
        """The recurrence of :mod:`.uniform_grid` with the residual sums in the same pass."""
        m = onset.shape[0]
        rates = [np.ascontiguousarray(values[name] if np.shape(values[name]) == (m,)
                                      else np.broadcast_to(values[name], (m,)), dtype=np.float64)
                 for name in ("k1", "k2", "k3")]
        return sum_of_squares_uniform(time, step, *rates, onset, gain, baseline, data, phi=phi,
                                      signal=signal)

    def shape_features(self, values: dict) -> dict:
        return shape_features_of_rates(values["k1"], values["k2"], values["k3"])

    def reachability(self, t_c, t_half, t_c_sd=None, t_half_sd=None) -> Reachability:
        """Reachable exactly when ``t_half / t_c >= MINIMUM_RATIO`` (see :mod:`.feasibility`)."""
        result = feasibility(t_c, t_half, t_c_sd, t_half_sd)
        return Reachability(bool(result.feasible), result.summary(), describe(result),
                            float(result.distance_sd))

    def reachable_boundary(self):
        return (MINIMUM_RATIO, None)

    reference_words = "the paper's twitch shape stretched"

    def reference_values(self, t_c: float, t_half: float | None = None) -> dict:
        """The paper's rates scaled to ``t_c`` (or by the factor that matches both times as well
        as one factor can, :mod:`.scaled`)."""
        from .scaled import reference_rates_for_contraction_time, reference_rates_for_times

        return (reference_rates_for_contraction_time(t_c) if t_half is None
                else reference_rates_for_times(t_c, t_half))

    def gain_for_peak(self, values: dict, f_peak: float) -> dict:
        """The amplitude ``p0 k1_star k2_star`` whose twitch peaks at ``f_peak``."""
        from .scaled import amplitude_for_peak

        return {"amplitude": amplitude_for_peak(values, f_peak)}

    def derived(self, values: dict, mechanics: dict | None = None) -> dict:
        """The viscoelastic constants (paper eqs. 9-29) where the spec gives ``[mechanics]``."""
        if not mechanics:
            return {}
        return viscoelastic_constants_array(values["k2_star"], values["k3"], mechanics["stiffness"],
                                            mechanics["dforce_dcalcium"])

    def notes(self, values: dict, varied: tuple, mechanics: dict | None = None) -> list[str]:
        if mechanics and "k2_star" not in varied:
            k2_star = float(np.ravel(values["k2_star"])[0])
            return [f"the viscoelastic constants use k2_star = {k2_star:.4g} 1/ms, which this spec "
                    "fixes (the force determines only p0 k1_star k2_star): tau2*, c1 and c2 "
                    "inherit that assumption"]
        return []
