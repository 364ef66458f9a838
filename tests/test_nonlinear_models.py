"""The nonlinear models (cooperative, ding2003): their integrator against scipy's LSODA solution at
rtol 1e-11, the features against root finding on that solution, the cooperative model's limit
(the paper's cascade) and its saturation in a tetanus, and the reachable ratio cone."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from twitchfit.model.closed_form import shape_matrix
from twitchfit.model.registry import get_model
from twitchfit.model.trains import force_frequency

COOPERATIVE = {"k1": 0.3, "k2": 0.1, "k3": 0.05, "c50": 2.0, "n_hill": 2.5, "amplitude": 1.0}
DING = {"scaling_factor": 3.009, "tau1": 50.957, "tau2": 60.0, "km": 0.103, "tau_c": 20.0,
        "r0_offset": 1.04}


def _cooperative_rhs(values):
    k1, k2, k3, c50, n = (values[name] for name in ("k1", "k2", "k3", "c50", "n_hill"))

    def rhs(_, y):
        x = max(y[1], 0.0) / c50
        return [-k1 * y[0], y[0] - k2 * y[1], c50 * x ** n / (1.0 + x ** n) - k3 * y[2]]

    return rhs, (lambda y: np.array([1.0, 0.0, 0.0]))


def _ding_rhs(values, stimuli):
    tau_c, tau1, tau2, km = (values[name] for name in ("tau_c", "tau1", "tau2", "km"))
    r0 = km + values["r0_offset"]
    gains = [1.0] + [1.0 + (r0 - 1.0) * np.exp(-(b - a) / tau_c)
                     for a, b in zip(stimuli[:-1], stimuli[1:])]

    def rhs(t, y):
        total = sum(g * np.exp(-(t - s) / tau_c) for g, s in zip(gains, stimuli) if s <= t)
        bound = y[0] / (km + y[0])
        return [total / tau_c - y[0] / tau_c, bound - y[1] / (tau1 + tau2 * bound)]

    return rhs, (lambda y: np.zeros(2))


def _radau(rhs, jump, size, stimuli, time):
    """The force (last state) at ``time`` by LSODA at rtol 1e-11, restarted at each stimulus."""
    state = np.zeros(size)
    out = np.zeros_like(time)
    edges = list(stimuli) + [time[-1] + 1.0]
    pieces = []
    for start, stop in zip(edges[:-1], edges[1:]):
        state = state + jump(state)
        solution = solve_ivp(rhs, (start, stop), state, method="LSODA", rtol=1e-11, atol=1e-14,
                             dense_output=True)
        inside = (time >= start) & (time < stop)
        out[inside] = solution.sol(time[inside])[-1]
        pieces.append(solution)
        state = solution.sol(stop)
    return out, pieces


def _arrays(values):
    return {name: np.array([value]) for name, value in values.items()}


@pytest.mark.parametrize("overrides", [{}, {"k2": 0.3}, {"n_hill": 1.0, "c50": 1e-3},
                                        {"n_hill": 8.0, "k3": 2.0}])
def test_cooperative_train_matches_radau(overrides):
    """Through a doublet and a train, including k1 = k2 and a saturating c50: 1e-9 of the peak."""
    values = dict(COOPERATIVE, **overrides)
    stimuli = [0.0, 7.0, 30.0, 45.0]
    time = np.linspace(-5.0, 250.0, 511)
    model = get_model("cooperative")
    predicted = model.train_matrix(time, _arrays(values), np.zeros(1), stimuli)[0]
    rhs, jump = _cooperative_rhs(values)
    reference, _ = _radau(rhs, lambda y: np.array([1.0, 0.0, 0.0]), 3, stimuli, time)
    assert np.max(np.abs(predicted - reference)) < 1e-9 * np.max(reference)
    assert np.all(predicted[time < 0.0] == 0.0)


@pytest.mark.parametrize("overrides", [{}, {"km": 1e-4}, {"tau2": 1e-3, "tau1": 5.0}])
def test_ding_train_matches_radau(overrides):
    """A 80 Hz train with facilitation, including a very sensitive km, to 1e-6 of the peak."""
    values = dict(DING, **overrides)
    stimuli = [0.0, 12.5, 25.0, 37.5, 50.0]
    time = np.linspace(-5.0, 400.0, 811)
    predicted = get_model("ding2003").train_matrix(time, _arrays(values), np.zeros(1), stimuli)[0]
    rhs, _ = _ding_rhs(values, stimuli)
    reference, _ = _radau(rhs, lambda y: np.zeros(2), 2, stimuli, time)
    assert np.max(np.abs(predicted - reference)) < 1e-6 * np.max(reference)


@pytest.mark.parametrize("name, values", [("cooperative", COOPERATIVE), ("ding2003", DING)])
def test_features_match_root_finding_on_radau(name, values):
    """t_c (root of dF/dt), t_half (root of F - F_peak/2) and the impulse (quadrature) of the LSODA
    solution of one twitch: t_c and t_half to 1e-7 relative, f_peak 1e-9, impulse 1e-6."""
    model = get_model(name)
    features = model.shape_features(_arrays(values))
    if name == "cooperative":
        rhs, _ = _cooperative_rhs(values)
        size = 3
    else:
        rhs, _ = _ding_rhs(values, [0.0])
        size = 2
    end = 3000.0
    state = np.array([1.0, 0.0, 0.0]) if size == 3 else np.zeros(2)
    solution = solve_ivp(rhs, (0.0, end), state, method="LSODA", rtol=1e-11, atol=1e-14,
                         dense_output=True)
    grid = np.linspace(0.0, end, 300001)
    force = solution.sol(grid)[-1]
    peak_index = int(np.argmax(force))
    t_c = brentq(lambda t: rhs(t, solution.sol(t))[-1], grid[peak_index - 1],
                 grid[peak_index + 1], xtol=1e-13)
    f_peak = solution.sol(t_c)[-1]
    later = grid > t_c
    crossing = grid[later][np.argmax(force[later] < f_peak / 2)]
    t_half = brentq(lambda t: solution.sol(t)[-1] - f_peak / 2, t_c, crossing, xtol=1e-13) - t_c
    impulse = np.trapezoid(force, grid)
    assert features["t_c"][0] == pytest.approx(t_c, rel=1e-7)
    assert features["t_half"][0] == pytest.approx(t_half, rel=1e-7)
    assert features["f_peak"][0] == pytest.approx(f_peak, rel=1e-9)
    assert features["impulse"][0] == pytest.approx(impulse, rel=1e-6)


def test_cooperative_tends_to_the_cascade():
    """n_hill = 1 and c50 -> infinity: the force shape tends to the cascade's closed form, the
    difference shrinking in proportion to 1 / c50 (h(x) = x - x^2 + ...)."""
    model = get_model("cooperative")
    time = np.linspace(0.0, 300.0, 601)
    rates = {"k1": 0.1578, "k2": 0.0628, "k3": 0.0172}
    cascade = shape_matrix(time, *(np.array([rates[n]]) for n in ("k1", "k2", "k3")),
                           np.zeros(1))[0]
    errors = []
    for c50 in (1e2, 1e4, 1e6):
        values = _arrays(dict(rates, c50=c50, n_hill=1.0, amplitude=1.0))
        shape = model.shape_matrix(time, values, np.zeros(1))[0]
        errors.append(np.max(np.abs(shape - cascade)) / np.max(cascade))
    assert errors[2] < 1e-5
    assert errors[0] / errors[1] == pytest.approx(100.0, rel=0.05)
    assert errors[1] / errors[2] == pytest.approx(100.0, rel=0.05)
    features = model.shape_features(_arrays(dict(rates, c50=1e9, n_hill=1.0, amplitude=1.0)))
    from twitchfit.model.features import twitch_features

    exact = twitch_features(rates["k1"], 1.0, rates["k2"], 1.0, rates["k3"], 1.0)
    assert features["t_c"][0] == pytest.approx(exact.t_c, rel=1e-7)
    assert features["t_half"][0] == pytest.approx(exact.t_half, rel=1e-7)


def test_cooperative_saturates_in_a_tetanus_and_the_cascade_does_not():
    """Peak force of 500 ms trains: the cooperative model's plateaus (under 1 % from 200 to 400 Hz)
    just below its bound amplitude c50 / k3, at 2.5 times the twitch; the linear cascade's doubles
    from 200 to 400 Hz."""
    frequencies = [1, 5, 10, 20, 50, 100, 200, 400]
    values = dict(COOPERATIVE, c50=1.0, n_hill=3.0)
    curve = force_frequency(get_model("cooperative"), _arrays(values), frequencies, step_ms=0.5)
    peaks = np.array(curve.peak_force)
    bound = values["amplitude"] * values["c50"] / values["k3"]
    assert np.all(np.diff(peaks) >= -1e-12 * peaks[-1])
    assert peaks[-1] / peaks[-2] - 1.0 < 0.01
    assert 0.99 * bound < peaks[-1] < bound
    assert peaks[-1] / curve.twitch_peak > 2.0
    cascade = get_model("biomimetic")
    linear = cascade.complete({"k1": 0.3, "k2": 0.1, "k3": 0.05, "amplitude": 1.0})
    linear_curve = force_frequency(cascade, linear, [200, 400], step_ms=0.5)
    assert linear_curve.peak_force[1] / linear_curve.peak_force[0] > 1.9


@pytest.mark.parametrize("name", ["cooperative", "ding2003"])
def test_ratio_cone_is_the_grids_extremes(name):
    """The stored reachable ratio range against a recomputation on the 5-point grid (whose extreme
    rows the 9-point grid shares), to the 4 digits stored."""
    from importlib import import_module

    from twitchfit.model import cooperative_equations, ding2003_equations
    from twitchfit.model.pulse_integration import COOPERATIVE as KIND_C
    from twitchfit.model.pulse_integration import DING2003 as KIND_D
    from twitchfit.model.pulse_integration import ratio_range

    module = import_module(f"twitchfit.model.{name}")
    grid = module.reachable_ratio_grid(5)
    if name == "cooperative":
        bounds = ratio_range(KIND_C, grid, cooperative_equations.horizon(*grid.T[:4]))
    else:
        bounds = ratio_range(KIND_D, grid, ding2003_equations.horizon(grid[:, 0], grid[:, 1]))
    assert bounds[0] == pytest.approx(module.RATIO_RANGE[0], rel=5e-4)
    assert bounds[1] == pytest.approx(module.RATIO_RANGE[1], rel=5e-4)
    model = get_model(name)
    inside = model.reachability(10.0, 10.0 * bounds[0] * 1.01)
    outside = model.reachability(10.0, 10.0 * bounds[0] * 0.9, 0.5, 0.5)
    assert inside.feasible and not outside.feasible and 0.0 < outside.distance_sd < np.inf
