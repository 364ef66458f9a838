"""The Ding, Wexler & Binder-Macleod (2003) force model as a :class:`TwitchModel`.

Equations (Ding J, Wexler AS, Binder-Macleod SA, *Mathematical models for fatigue minimization
during functional electrical stimulation*, J Electromyogr Kinesiol 13:575-588, 2003, eqs. 1-2;
time in ms)::

    dCN/dt = (1/tau_c) sum_i R_i exp(-(t - t_i)/tau_c) - CN/tau_c
    R_i = 1 + (R0 - 1) exp(-(t_i - t_(i-1))/tau_c),  R_1 = 1,  R0 = km + r0_offset
    dF/dt = A CN/(km + CN) - F / (tau1 + tau2 CN/(km + CN))

``CN`` is the normalised calcium-troponin complex, ``R_i`` the facilitation of closely spaced
pulses; ``F = A s`` with ``s`` the force per unit ``A`` (``scaling_factor``). These are the
equations pyomeca/cocofest fits (``DingModelFrequency``, ``cocofest/models/ding2003``), whose
defaults are the published values used here for the defaults and documentation: ``tau_c`` = 20 ms,
``R0 = km + 1.04``, ``A`` = 3009 N/s (3.009 N/ms), ``tau1`` = 50.957 ms, ``tau2`` = 60 ms, ``km`` =
0.103 (Ding et al. 2003; cocofest). The numerics (CN in closed form, the force by Runge-Kutta on
fine sub-steps) are in :mod:`twitchfit.model.ding2003_equations`.

Reachable region. Scaling ``tau_c``, ``tau1`` and ``tau2`` together scales the twitch times, so
with ``tau_c`` free the reachable (t_c, t_half) set is a cone of ratios, computed on a grid
(:data:`RATIO_RANGE`); with ``tau_c`` fixed (the usual 20 ms) it is a part of that cone.
"""
from __future__ import annotations

import numpy as np

from .base import ParameterInfo, Reachability, TwitchModel
from .ding2003_equations import ROW, horizon
from .pulse_integration import (
    DING2003,
    ensemble_size,
    stack_parameters,
    train_shape,
    twitch_features,
)

#: Published values (Ding et al. 2003, as cocofest's DingModelFrequency defaults), ms and N.
PUBLISHED = {"scaling_factor": 3.009, "tau1": 50.957, "tau2": 60.0, "km": 0.103, "tau_c": 20.0,
             "r0_offset": 1.04}

#: ``t_half / t_c`` over the grid of :func:`reachable_ratio_grid` (5 and 9 points give the same;
#: the extremes lie at the grid's corners).
RATIO_RANGE = (0.4361, 3.695)


def reachable_ratio_grid(points: int = 7) -> np.ndarray:
    """Parameter rows spanning the model (tau_c = 20 ms; times scale with tau_c, tau1, tau2):
    tau1 and tau2 from 2 to 500 ms, km from 0.01 to 10, r0_offset 1.04."""
    taus = np.geomspace(2.0, 500.0, points)
    kms = np.geomspace(0.01, 10.0, points)
    return np.array([(20.0, tau1, tau2, km, 1.04) for tau1 in taus for tau2 in taus
                     for km in kms])


class Ding2003(TwitchModel):
    """The FES force model of Ding, Wexler & Binder-Macleod (2003)."""

    name = "ding2003"
    title = ("the force model of Ding, Wexler & Binder-Macleod (2003): a calcium-troponin "
             "complex CN with pulse facilitation driving force through a saturating binding term")
    equations = ("CN\u2032 = (1/tau_c) \u03a3 R_i e^(\u2212(t\u2212t_i)/tau_c) \u2212 CN/tau_c, "
                 "R_i = 1 + (R0 \u2212 1) e^(\u2212(t_i\u2212t_(i\u22121))/tau_c), R0 = km + "
                 "r0_offset, F\u2032 = A CN/(km + CN) \u2212 F/(tau1 + tau2 CN/(km + CN)), "
                 "time in ms")
    parameters = (
        ParameterInfo("scaling_factor", "force/ms", "A: scaling factor for the force and the "
                      "shape of the twitch (3.009 N/ms published)"),
        ParameterInfo("tau1", "ms", "time constant of force decline without strongly bound "
                      "cross-bridges (50.957 ms published)"),
        ParameterInfo("tau2", "ms", "time constant of force decline due to friction between "
                      "actin and myosin (60 ms published)"),
        ParameterInfo("km", "1", "sensitivity of strongly bound cross-bridges to CN "
                      "(0.103 published)"),
        ParameterInfo("tau_c", "ms", "time constant of the rise and decay of CN",
                      default=PUBLISHED["tau_c"]),
        ParameterInfo("r0_offset", "1", "R0 - km, the facilitation of closely spaced pulses",
                      default=PUBLISHED["r0_offset"]),
    )
    order_names = ("tau1", "tau2", "tau_c")
    #: Example values (``twitchfit simulate --model ding2003``): the published ones.
    example = PUBLISHED
    short_title = "Ding 2003 model"
    boundary_description = "the grid's extreme parameter sets"

    def gain(self, values: dict, signal: str = "force"):
        return values["scaling_factor"]

    def shape_matrix(self, time, values: dict, onset, signal: str = "force") -> np.ndarray:
        return self.train_matrix(time, values, onset, (0.0,), signal)

    def shape_matrix_uniform(self, time, step, values: dict, onset, signal: str = "force",
                             out=None) -> np.ndarray:
        m = ensemble_size(values, onset)
        return train_shape(DING2003, time, stack_parameters(values, ROW, m), onset, (0.0,),
                           out=out)[0]

    def train_matrix(self, time, values: dict, onset, stimulus_times, signal: str = "force"):
        """The force per unit ``scaling_factor`` after the train, integrated through it (m, n)."""
        m = ensemble_size(values, onset)
        return train_shape(DING2003, time, stack_parameters(values, ROW, m), onset,
                           stimulus_times)[0]

    def shape_features(self, values: dict) -> dict:
        m = ensemble_size(values, None)
        rows = stack_parameters(values, ROW, m)
        return twitch_features(DING2003, rows, horizon(rows[:, 0], rows[:, 1]))

    def reachability(self, t_c, t_half, t_c_sd=None, t_half_sd=None) -> Reachability:
        from .ratio_cone import cone_reachability

        return cone_reachability(self, RATIO_RANGE, t_c, t_half, t_c_sd, t_half_sd)

    def reachable_boundary(self):
        return RATIO_RANGE

    #: km: a factor 7 either way (95 %) around the published 0.103.
    dimensionless_priors = {"km": (1.0, 0.001, 10.0)}
    reference_words = "the published twitch (tau1, tau2, tau_c, km) stretched"

    def reference_values(self, t_c: float, t_half: float | None = None) -> dict:
        """The published ``tau1``, ``tau2`` and ``tau_c`` time-scaled to ``t_c`` (with ``t_half``,
        the one factor that matches ``t_c t_half``) and the published ``km``
        (:func:`.ratio_cone.time_scaled`). Not ``r0_offset``: it shapes trains only (the first
        pulse has ``R_1 = 1``), so a single twitch keeps its default."""
        from .ratio_cone import time_scaled

        reference = {name: PUBLISHED[name] for name in ("tau1", "tau2", "tau_c", "km")}
        powers = {"tau1": 1, "tau2": 1, "tau_c": 1, "km": 0, "r0_offset": 0}
        scaled = time_scaled(self, {**reference, "r0_offset": PUBLISHED["r0_offset"]}, powers,
                             t_c, t_half)
        return {name: scaled[name] for name in reference}

    def gain_for_peak(self, values: dict, f_peak: float) -> dict:
        """The ``scaling_factor`` whose twitch with the shape ``values`` peaks at ``f_peak``
        (``r0_offset`` at its default where not given: a single twitch does not feel it)."""
        shape = self.shape_features({"r0_offset": PUBLISHED["r0_offset"], **values})
        return {"scaling_factor": f_peak / float(shape["f_peak"][0])}
