"""The energetic-viscoelastic reading of the force equation (the paper's eqs. 9-29).

The paper derives ``F' = (1/tau2*) F_A - (1/tau3) F`` from a series spring ``k``, an active dashpot
``c1`` in the contractile element and a passive dashpot ``c2`` in series with the spring, with

    tau2* = c1 / k                  (eq. 21)
    tau3  = c12 / k,  1/c12 = 1/c1 + 1/c2   (eqs. 18, 22)
    F_A   = (dF/dC) C               (eq. 25, the active-state force)
    k2*   = (dF/dC) / tau2*,  k3 = 1/tau3   (eqs. 28, 29)
    F_C   = F_A - F                 (eq. 15, the force absorbed by the active dashpot c1)

Given the series stiffness ``k`` and ``dF/dC``, the fitted rates ``k2_star`` and ``k3`` therefore
fix ``tau3 = 1/k3``, ``tau2* = (dF/dC)/k2_star``, ``c1 = k tau2*``, ``c12 = k tau3`` and
``c2 = c1 c12 / (c1 - c12)``. A positive passive dashpot needs ``c1 > c12``, i.e.
``dF/dC > k2_star/k3``; otherwise the numbers imply a negative (or infinite) dashpot, which is
reported, not hidden.

The paper's claim that the internal force leads the external force during the rise and lags it
during relaxation follows: while ``F' > 0``, ``F_A > (tau2*/tau3) F > F`` (when ``tau2* > tau3``);
``F_A = F`` can only happen where ``F' = (1/tau2* - 1/tau3) F < 0``, i.e. after the peak; and after
that crossing ``F_A < F``. :func:`lead_lag` computes this on the exact solution.

Units: time ms, force in the user's force unit, stiffness in force per length, dashpots in force
times ms per length, dF/dC in force per calcium unit.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.optimize import brentq

from ..checks import check_number
from ..errors import ParameterError
from .closed_form import states
from .features import twitch_features


def _positive_scalar(name, value):
    """``value`` as a finite positive float; ParameterError naming ``name`` otherwise."""
    return check_number(value, name, positive=True, error=ParameterError)


@dataclass(frozen=True)
class ViscoelasticConstants:
    """Constants of the energetic-viscoelastic model implied by ``k2_star``, ``k3``, ``k`` and
    ``dF/dC``.

    Attributes
    ----------
    stiffness : float
        Series elastic stiffness ``k``, force per length.
    dforce_dcalcium : float
        ``dF/dC``, force per calcium unit.
    tau3 : float, ms
        Second viscoelastic time constant, ``1/k3``.
    tau2_star : float, ms
        First viscoelastic time constant, ``(dF/dC)/k2_star``.
    c1 : float, force ms / length
        Active dashpot of the contractile element, ``k tau2*``.
    c12 : float, force ms / length
        Series combination of c1 and c2, ``k tau3``.
    c2 : float, force ms / length
        Passive dashpot, ``c1 c12 / (c1 - c12)``; negative or infinite when ``c1 <= c12``.
    positive_dashpot : bool
        True when ``c1 > c12``, i.e. the numbers describe a physical (positive) passive dashpot.
    """

    stiffness: float
    dforce_dcalcium: float
    tau3: float
    tau2_star: float
    c1: float
    c12: float
    c2: float
    positive_dashpot: bool

    @property
    def warning(self) -> str | None:
        """A sentence explaining a non-physical result, or None."""
        if self.positive_dashpot:
            return None
        return (f"c1 = {self.c1:.4g} <= c12 = {self.c12:.4g}: the given dF/dC = "
                f"{self.dforce_dcalcium:.4g} is not above k2*/k3, so the implied passive dashpot "
                "c2 is negative or infinite")

    def summary(self) -> dict:
        """Plain-JSON form (infinite c2 as None)."""
        out = {name: getattr(self, name) for name in self.__dataclass_fields__}
        out["c2"] = None if not math.isfinite(self.c2) else self.c2
        out["warning"] = self.warning
        return out


def viscoelastic_constants(k2_star, k3, stiffness, dforce_dcalcium) -> ViscoelasticConstants:
    """Derive tau3, tau2*, c12, c1 and c2 from the force-equation rates (eqs. 18-29).

    Parameters
    ----------
    k2_star, k3 : float, 1/ms
        Rates of the force equation.
    stiffness : float
        Series stiffness ``k``, force per length.
    dforce_dcalcium : float
        ``dF/dC``, force per calcium unit.

    Returns
    -------
    ViscoelasticConstants

    Raises
    ------
    ParameterError
        If any input is not a finite positive number.
    """
    k2_star = _positive_scalar("k2_star", k2_star)
    k3 = _positive_scalar("k3", k3)
    stiffness = _positive_scalar("stiffness", stiffness)
    dforce_dcalcium = _positive_scalar("dforce_dcalcium", dforce_dcalcium)
    tau3 = 1.0 / k3
    tau2_star = dforce_dcalcium / k2_star
    c1 = stiffness * tau2_star
    c12 = stiffness * tau3
    c2 = c1 * c12 / (c1 - c12) if c1 != c12 else math.inf
    return ViscoelasticConstants(stiffness, dforce_dcalcium, tau3, tau2_star, c1, c12, c2, c1 > c12)


def viscoelastic_constants_array(k2_star, k3, stiffness, dforce_dcalcium) -> dict[str, np.ndarray]:
    """Vectorised :func:`viscoelastic_constants` for posterior samples: a dict of arrays.

    ``c2`` is ``inf`` where ``c1 == c12`` and negative where ``c1 < c12``.
    """
    k2_star = np.asarray(k2_star, dtype=float)
    k3 = np.asarray(k3, dtype=float)
    tau3 = 1.0 / k3
    tau2_star = dforce_dcalcium / k2_star
    c1 = stiffness * tau2_star
    c12 = stiffness * tau3
    with np.errstate(divide="ignore", invalid="ignore"):
        c2 = np.where(c1 != c12, c1 * c12 / (c1 - c12), np.inf)
    return {"tau3": tau3, "tau2_star": tau2_star, "c1": c1, "c12": c12, "c2": c2}


def internal_forces(t, k1, k1_star, k2, k2_star, k3, p0=1.0, dforce_dcalcium=1.0) -> pd.DataFrame:
    """Internal force time courses ``F_A = (dF/dC) C`` and ``F_C = F_A - F`` next to the external
    ``F``.

    Parameters
    ----------
    t : array_like, shape (n,), ms
        Times after the stimulus.
    k1, k1_star, k2, k2_star, k3, p0 : float
        Model parameters (rates in 1/ms).
    dforce_dcalcium : float
        ``dF/dC`` in the force unit of ``F`` per calcium unit.

    Returns
    -------
    pandas.DataFrame
        Columns ``t`` (ms), ``C``, ``F``, ``F_A``, ``F_C``.
    """
    dforce_dcalcium = _positive_scalar("dforce_dcalcium", dforce_dcalcium)
    time = np.asarray(t, dtype=float)
    _, calcium, force = states(time, k1, k1_star, k2, k2_star, k3, p0)
    active = dforce_dcalcium * calcium
    return pd.DataFrame({"t": time, "C": calcium, "F": force, "F_A": active, "F_C": active - force})


@dataclass(frozen=True)
class LeadLag:
    """How the internal (activation) force F_A relates to the external force F over a twitch.

    Attributes
    ----------
    crossing_time : float or None, ms
        The time after the stimulus at which ``F_A = F`` (``F_C = 0``), or None if they never cross.
    force_peak_time : float, ms
        ``t_c`` of the external force.
    active_peak_time : float, ms
        Time of the peak of ``F_A`` (the calcium peak).
    leads_during_rise : bool
        ``F_A > F`` at every time before the force peak.
    lags_during_relaxation : bool
        ``F_A < F`` at every time after the crossing (checked until the force has decayed to 1e-6 of
        peak).
    """

    crossing_time: float | None
    force_peak_time: float
    active_peak_time: float
    leads_during_rise: bool
    lags_during_relaxation: bool

    def summary(self) -> dict:
        """Plain-JSON form."""
        return {name: getattr(self, name) for name in self.__dataclass_fields__}


def lead_lag(k1, k1_star, k2, k2_star, k3, p0=1.0, dforce_dcalcium=1.0, n_points=20001) -> LeadLag:
    """Check the paper's claim: F_A leads F during the rise and lags it during relaxation.

    The sign of ``F_C = F_A - F`` is examined on a dense grid of the exact solution up to the time
    at which the force has decayed to 1e-6 of its peak, and the single crossing located by Brent's
    method.
    """
    features = twitch_features(k1, k1_star, k2, k2_star, k3, p0)
    slowest = min(k1, k2, k3)
    t_end = features.t_c + features.t_half + math.log(1e6) / slowest
    time = np.linspace(0.0, t_end, n_points)[1:]
    frame = internal_forces(time, k1, k1_star, k2, k2_star, k3, p0, dforce_dcalcium)
    difference = frame["F_C"].to_numpy()
    rise = time < features.t_c
    sign_change = np.nonzero(np.diff(np.sign(difference)) != 0)[0]
    crossing = None
    if sign_change.size:
        i = sign_change[0]

        def gap(s):
            _, calcium, force_value = states(s, k1, k1_star, k2, k2_star, k3, p0)
            return dforce_dcalcium * float(calcium) - float(force_value)

        crossing = brentq(gap, time[i], time[i + 1], xtol=1e-12, rtol=1e-14)
    # Peak of C: where k1_star P = k2 C, found on the grid and refined.
    active_peak = float(time[np.argmax(frame["C"].to_numpy())])
    after = time > (crossing if crossing is not None else math.inf)
    return LeadLag(
        crossing_time=crossing,
        force_peak_time=float(features.t_c),
        active_peak_time=active_peak,
        leads_during_rise=bool(np.all(difference[rise] > 0.0)),
        lags_during_relaxation=bool(after.any() and np.all(difference[after] < 0.0)),
    )
