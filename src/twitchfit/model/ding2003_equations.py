"""The Ding, Wexler & Binder-Macleod (2003) force model's equations, compiled.

Pure numerics for :mod:`twitchfit.model.pulse_integration`; what the model means to a fit is
:mod:`twitchfit.model.ding2003`, whose docstring gives the equations and the sources. State: 0 the
sum ``E = sum_i R_i exp(-(t - t_i) / tau_c)``, 1 ``CN``, 2 the force shape s, 3 the last stimulus
(ms), 4 the cached sub-step, 5-6 its decay factors. Parameter row: :data:`ROW`.

Between stimuli ``E`` and ``CN`` are closed forms (``E(t + u) = E e^(-u/tau_c)``, ``CN(t + u) =
e^(-u/tau_c) (CN + E u / tau_c)``), so only the force needs integrating: classical fourth-order
Runge-Kutta on sub-steps no longer than ``min(tau_c, tau1) / 64``, with ``CN`` exact at every
stage. The force equation is never stiff (its relaxation rate is at most ``1 / tau1``).
"""
from __future__ import annotations

import math

import numba
import numpy as np

#: The kernels' parameter row.
ROW = ("tau_c", "tau1", "tau2", "km", "r0_offset")
#: A binding CN / km below this is negligible.
_NEGLIGIBLE = 1e-17
#: Largest sub-step, in units of min(tau_c, tau1).
_SUB_STEP = 1.0 / 64.0


@numba.njit(cache=True, inline="always", error_model="numpy")
def _force_slope(cn, s, tau1, tau2, km):
    bound = cn / (km + cn)
    return bound - s / (tau1 + tau2 * bound)


@numba.njit(cache=True, error_model="numpy")
def advance(state, duration, parameters):
    """The state ``duration`` ms later, with no stimulus in between."""
    if duration <= 0.0:
        return
    tau_c, tau1, tau2, km = parameters[0], parameters[1], parameters[2], parameters[3]
    e, cn = state[0], state[1]
    # Once CN has decayed to a negligible binding (over the whole step: it only falls, with E
    # spent), the force relaxes at 1 / tau1 and only tau1 limits the step.
    quiet = e <= cn and (cn + e * duration / tau_c) / km <= _NEGLIGIBLE
    count = max(1, int(math.ceil(duration / (_SUB_STEP * (tau1 if quiet else min(tau_c, tau1))))))
    h = duration / count
    if state[4] != h:
        state[5] = math.exp(-0.5 * h / tau_c)
        state[6] = math.exp(-h / tau_c)
        state[4] = h
    half, full = state[5], state[6]
    s = state[2]
    for _ in range(count):
        cn_half = half * (cn + e * 0.5 * h / tau_c)
        cn_full = full * (cn + e * h / tau_c)
        r1 = _force_slope(cn, s, tau1, tau2, km)
        r2 = _force_slope(cn_half, s + 0.5 * h * r1, tau1, tau2, km)
        r3 = _force_slope(cn_half, s + 0.5 * h * r2, tau1, tau2, km)
        r4 = _force_slope(cn_full, s + h * r3, tau1, tau2, km)
        s += h * (r1 + 2.0 * r2 + 2.0 * r3 + r4) / 6.0
        cn = cn_full
        e *= full
    state[0], state[1], state[2] = e, cn, s


@numba.njit(cache=True, error_model="numpy")
def stimulate(state, parameters, time):
    """One stimulus: ``E += R_i``, ``R_i = 1 + (R0 - 1) exp(-(t_i - t_(i-1)) / tau_c)``,
    ``R_1 = 1``, ``R0 = km + r0_offset``."""
    tau_c, km, offset = parameters[0], parameters[3], parameters[4]
    if state[3] == -np.inf:
        gain = 1.0
    else:
        gain = 1.0 + (km + offset - 1.0) * math.exp(-(time - state[3]) / tau_c)
    state[0] += gain
    state[3] = time


@numba.njit(cache=True, error_model="numpy")
def force_rate(state, parameters):
    """``s' = CN / (km + CN) - s / (tau1 + tau2 CN / (km + CN))``."""
    return _force_slope(state[1], state[2], parameters[1], parameters[2], parameters[3])


def horizon(tau_c, tau1):
    """How long to follow a twitch (ms): 40 of its slowest time constants."""
    return 40.0 * np.maximum(tau_c, tau1)
