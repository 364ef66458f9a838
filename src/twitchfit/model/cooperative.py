"""The paper's calcium stages with cooperative calcium-troponin activation of force.

Equations (time in ms; per unit release, i.e. the calcium ``q = C / (p0 k1_star)`` in ms)::

    P' = -k1 P,                      P jumps by 1 at every stimulus
    q' = P - k2 q
    s' = c50 h(q / c50) - k3 s,      h(x) = x^n / (1 + x^n),  n = n_hill
    F  = amplitude * s

Why this form. It is the paper's cascade (``F' = k2_star C - k3 F``) with the linear activation
``k2_star C`` replaced by a saturating Hill function of free calcium that has the same slope at
low calcium when ``n_hill = 1``: ``c50 h(q / c50) -> q`` as ``q / c50 -> 0``. So for
``n_hill = 1`` and ``c50 -> infinity`` the force shape tends to the cascade's (``amplitude``
standing for ``p0 k1_star k2_star``), with a relative difference of order ``q_peak / c50``
(``tests/test_cooperative.py`` checks this against the closed form). Force relaxes first order
at ``k3`` towards the activation, so it saturates at ``amplitude c50 / k3`` in a tetanus, however
high the rate (the linear cascade's tetanic force grows without bound with frequency).

``c50`` is the half-activation calcium in units of one stimulus's release, ``p0 k1_star`` (so it has
the unit of ``q``, ms): a spec fitting force alone cannot tell ``c50`` from ``p0 k1_star``.

Numerics. Between stimuli ``P`` and ``q`` have closed forms; the force stage is the exponential
integrator ``s(t + h) = e^(-k3 h) s(t) + int_0^h e^(-k3 (h - u)) c50 h(q(t + u)/c50) du`` with the
integral by 5-point Gauss-Legendre quadrature on sub-steps no longer than ``0.25 / (max(k1, k2)
max(1, n_hill))``: exact in ``k3`` (never stiff), tenth order in the sub-step. The first step after
a stimulus from rest is graded geometrically towards the stimulus, where ``h(q/c50) ~ t^n`` is not
smooth for non-integer ``n``. Step coefficients are cached per walker, so an evenly spaced record
costs five Hill evaluations per sub-step and no exponential. ``k1 = k2`` is exact (the calcium's
divided difference through ``expm1``).
"""
from __future__ import annotations

import math

import numpy as np

from .base import ParameterInfo, Reachability, TwitchModel
from .cooperative_equations import ROW, horizon
from .pulse_integration import (
    COOPERATIVE,
    ensemble_size,
    stack_parameters,
    train_shape,
    twitch_features,
)

#: ``t_half / t_c`` over the grid of :func:`reachable_ratio_grid` (its 9-point version; the extremes
#: lie at the grid's corners, so the model reaches beyond them; ``tests/test_cooperative.py``
#: recomputes them on the 5-point grid, which has the same extreme rows).
RATIO_RANGE = (0.2296, 19.81)
#: Hill coefficient of the reference shape (:meth:`Cooperative.reference_values`): inside the 2-5
#: commonly quoted for force-pCa relations of skinned fibres (no source in the project's literature
#: notes: a weakly informative choice, not a measurement).
REFERENCE_HILL = 3.0


def reachable_ratio_grid(points: int = 7) -> np.ndarray:
    """Parameter rows spanning the model: k1/k3 and k2/k3 from 1/30 to 30, c50 over 1e-3 to 1e3
    calcium peaks, n_hill 1 to 8 (k3 = 1; times scale with 1/k3 and c50)."""
    ratios = np.geomspace(1.0 / 30.0, 30.0, points)
    c50s = np.geomspace(1e-3, 1e3, points)
    hills = np.geomspace(1.0, 8.0, max(points // 2, 2))
    rows = []
    for k1 in ratios:
        for k2 in ratios[ratios <= k1]:
            peak = 1.0 / max(k1, k2)
            for c50 in c50s * peak:
                for n in hills:
                    rows.append((k1, k2, 1.0, c50, n))
    return np.array(rows)


class Cooperative(TwitchModel):
    """Calcium stages of the paper with cooperative (Hill) activation of first-order force."""

    name = "cooperative"
    title = ("the paper's calcium stages (P, C) with cooperative calcium-troponin activation: "
             "force relaxes at k3 towards a Hill function of free calcium")
    equations = ("P\u2032 = \u2212k1 P (P += 1 per stimulus), q\u2032 = P \u2212 k2 q, "
                 "s\u2032 = c50 h(q/c50) \u2212 k3 s, h(x) = x^n/(1 + x^n), F = amplitude s, "
                 "time in ms")
    parameters = (
        ParameterInfo("k1", "1/ms", "decay rate of the SR calcium permeability P"),
        ParameterInfo("k2", "1/ms", "calcium removal rate"),
        ParameterInfo("k3", "1/ms", "force relaxation rate"),
        ParameterInfo("c50", "ms", "half-activation free calcium, in units of one stimulus's "
                      "release p0 k1* (the unit of q)"),
        ParameterInfo("n_hill", "1", "Hill coefficient of calcium-troponin activation"),
        ParameterInfo("amplitude", "1/ms^2", "force scale (p0 k1* k2* of the paper's model)"),
    )
    symmetric = {"force": frozenset({"k1", "k2"})}
    default_order = ("k1", "k2")
    order_names = ("k1", "k2", "k3")
    derived_units = {"tetanic_force": "model force units"}
    derived_meanings = {"tetanic_force": "saturated force amplitude c50 / k3 (per unit scale)"}
    #: Example values (``twitchfit simulate --model cooperative``; the shipped tetanus's rates).
    example = {"k1": 0.3, "k2": 0.1, "k3": 0.05, "c50": 1.0, "n_hill": 3.0, "amplitude": 0.05}
    short_title = "cooperative model"
    boundary_description = "the grid's extreme parameter sets"

    def gain(self, values: dict, signal: str = "force"):
        return values["amplitude"]

    def _rows(self, values, m):
        return stack_parameters(values, ROW, m)

    def shape_matrix(self, time, values: dict, onset, signal: str = "force") -> np.ndarray:
        return self.train_matrix(time, values, onset, (0.0,), signal)

    def shape_matrix_uniform(self, time, step, values: dict, onset, signal: str = "force",
                             out=None) -> np.ndarray:
        m = ensemble_size(values, onset)
        return train_shape(COOPERATIVE, time, self._rows(values, m), onset, (0.0,), out=out)[0]

    def train_matrix(self, time, values: dict, onset, stimulus_times, signal: str = "force"):
        """The force per unit gain after the whole train, integrated through it (m, n)."""
        m = ensemble_size(values, onset)
        return train_shape(COOPERATIVE, time, self._rows(values, m), onset, stimulus_times)[0]

    def shape_features(self, values: dict) -> dict:
        m = ensemble_size(values, None)
        rows = self._rows(values, m)
        return twitch_features(COOPERATIVE, rows, horizon(*rows.T[:4]))

    def reachability(self, t_c, t_half, t_c_sd=None, t_half_sd=None) -> Reachability:
        from .ratio_cone import cone_reachability

        return cone_reachability(self, RATIO_RANGE, t_c, t_half, t_c_sd, t_half_sd)

    def reachable_boundary(self):
        return RATIO_RANGE

    #: The Hill coefficient: 1.8-4.9 at 95 % around :data:`REFERENCE_HILL`, bounded to 1-8.
    dimensionless_priors = {"n_hill": (0.25, 1.0, 8.0)}
    reference_words = ("the paper's k1, k2 and k3 with half activation at the twitch's calcium "
                       f"peak and a Hill coefficient of {REFERENCE_HILL:g}, stretched")

    def reference_values(self, t_c: float, t_half: float | None = None) -> dict:
        """The paper's rates, ``c50`` at the calcium peak of one release with those rates and
        :data:`REFERENCE_HILL`, time-scaled to ``t_c`` (rates by ``1/s``, ``c50`` by ``s``; with
        ``t_half``, the one factor that matches ``t_c t_half``; :func:`.ratio_cone.time_scaled`)."""
        from .parameters import PAPER_PARAMETERS
        from .ratio_cone import time_scaled

        k1, k2 = PAPER_PARAMETERS.k1, PAPER_PARAMETERS.k2
        peak_time = math.log(k1 / k2) / (k1 - k2)
        calcium_peak = (math.exp(-k2 * peak_time) - math.exp(-k1 * peak_time)) / (k1 - k2)
        reference = {"k1": k1, "k2": k2, "k3": PAPER_PARAMETERS.k3, "c50": calcium_peak,
                     "n_hill": REFERENCE_HILL}
        powers = {"k1": -1, "k2": -1, "k3": -1, "c50": 1, "n_hill": 0}
        return time_scaled(self, reference, powers, t_c, t_half)

    def gain_for_peak(self, values: dict, f_peak: float) -> dict:
        """The ``amplitude`` whose twitch with the shape ``values`` peaks at ``f_peak``."""
        return {"amplitude": f_peak / float(self.shape_features(values)["f_peak"][0])}

    def derived(self, values: dict, mechanics: dict | None = None) -> dict:
        return {"tetanic_force": values["amplitude"] * values["c50"] / values["k3"]}
