"""The exact solution (twitchfit.model.closed_form) against independent references, and the model's
structural facts.

References and tolerances:

- a 40-digit ``mpmath.expm`` of the system matrix (``conftest.py``): relative error <= 1e-9 for P, C
  and F (the code achieves a few 1e-14), on rates log-uniform in [1e-4, 10] 1/ms and on rates that
  coincide exactly or up to relative differences 1e-15 ... 1e-3, at times from 0.01 t_c to 5 (t_c +
  t_half); values the reference puts below 1e-290 are skipped (they are at the edge of underflow);
- ``scipy.integrate.solve_ivp`` (DOP853, rtol 1e-13, atol 1e-100) at moderate rates: relative error
  <= 1e-8. An explicit integrator controls the *local* error per step, not the global one; over the
  few hundred steps of a twitch, and in the tail where calcium and force are slaved to the slow
  permeability (a small difference of large terms), the global relative error reached 3e-9 on seeded
  rate sets in the same range (3e-12 on the sets used here), so 1e-8 is the honest bound, five
  orders of magnitude looser than the exact solution's own error;
- ``scipy.integrate.quad`` (rtol 1e-10) for the impulse.
"""
from __future__ import annotations

import itertools
import math

import mpmath
import numpy as np
import pandas as pd
import pytest
from scipy.integrate import quad
from scipy.optimize import root

from twitchfit import PAPER_PARAMETERS, twitch_features
from twitchfit.errors import ParameterError
from twitchfit.model.closed_form import force, impulse, simulate, states
from twitchfit.model.parameters import PARAMETER_NAMES
from twitchfit.model.reference import solve_ode

MP_TOLERANCE = 1e-9
ODE_TOLERANCE = 1e-8
PAPER = PAPER_PARAMETERS.as_dict()


def _times(k1, k1_star, k2, k2_star, k3, p0, count=12):
    """Times from 0.01 t_c to 5 (t_c + t_half), log-spaced, ms."""
    features = twitch_features(k1, k1_star, k2, k2_star, k3, p0)
    return np.geomspace(0.01 * features.t_c, 5.0 * (features.t_c + features.t_half), count)


def _moderate_parameter_sets():
    rng = np.random.default_rng(7)
    rates = np.exp(rng.uniform(math.log(0.01), math.log(1.0), size=(12, 3)))
    sets = [dict(PAPER)]
    sets += [{"k1": float(a), "k1_star": 0.29, "k2": float(b), "k2_star": 0.0572, "k3": float(c),
              "p0": 1.3} for a, b, c in rates]
    return sets


# --- against the 40-digit reference -------------------------------------------------------------

@pytest.mark.slow
def test_states_match_mpmath_reference(rate_triple, mp_reference):
    k1, k2, k3 = rate_triple
    a = mp_reference.amplitudes
    parameters = (k1, a["k1_star"], k2, a["k2_star"], k3, a["p0"])
    times = _times(*parameters)
    computed = states(times, *parameters)
    worst = 0.0
    for i, t in enumerate(times):
        exact = mp_reference.states(float(t), *parameters)
        for values, reference in zip(computed, exact):
            if reference < mp_reference.underflow:
                continue
            worst = max(worst, mp_reference.relative_error(values[i], reference))
    assert worst <= MP_TOLERANCE


def test_mpmath_reference_agrees_with_sum_of_exponentials(mp_reference):
    """The reference itself: expm at 40 digits vs the partial-fraction formula at 200 digits."""
    for k1, k2, k3, t in [(0.1578, 0.0628, 0.0172, 36.4), (3.0, 0.01, 1e-4, 2e4),
                          (2.0, 0.5, 9.0, 1.7)]:
        expm_values = mp_reference.states(t, k1, 1.0, k2, 1.0, k3, 1.0)
        with mpmath.workdps(200):
            k = [mpmath.mpf(k1), mpmath.mpf(k2), mpmath.mpf(k3)]
            time = mpmath.mpf(t)
            exact = (
                mpmath.exp(-k[0] * time),
                (mpmath.exp(-k[0] * time) - mpmath.exp(-k[1] * time)) / (k[1] - k[0]),
                sum(mpmath.exp(-k[i] * time) / mpmath.fprod(k[j] - k[i] for j in range(3) if j != i)
                    for i in range(3)),
            )
            for value, reference in zip(expm_values, exact):
                assert abs(value / reference - 1) < mpmath.mpf(10) ** -35


# --- against a tight numerical integration --------------------------------------------------------

@pytest.mark.parametrize("parameters", _moderate_parameter_sets())
def test_states_match_tight_solve_ivp(parameters):
    times = np.geomspace(*_times(**parameters, count=2), 40)
    numerical = solve_ode(times, **parameters, method="DOP853", rtol=1e-13, atol=1e-100)
    exact = simulate(times, **parameters)
    for column in ("P", "C", "F"):
        np.testing.assert_allclose(exact[column], numerical[column], rtol=ODE_TOLERANCE, atol=0.0)


@pytest.mark.parametrize("method", ["Radau", "BDF", "LSODA", "RK45", "DOP853"])
def test_reference_solver_every_method(method):
    """Every solve_ivp method the reference offers runs (the implicit ones with the exact Jacobian)
    and agrees with the closed form to 1e-6 relative at rtol 1e-9 (error control is local, so the
    global error can exceed rtol by a few orders), plus 1e-9 of the state's peak where the state has
    decayed to the solver's absolute tolerance (P falls below 1e-14 of its start by 200 ms)."""
    times = np.linspace(5.0, 400.0, 30)
    numerical = solve_ode(times, **PAPER, method=method, rtol=1e-9, atol=1e-14)
    exact = simulate(times, **PAPER)
    for column in ("P", "C", "F"):
        peak = float(np.max(np.abs(exact[column])))
        np.testing.assert_allclose(numerical[column], exact[column], rtol=1e-6, atol=1e-9 * peak)


def test_reference_solver_defaults_are_ode45_like():
    """The default (ode45-like) tolerances give about three digits, which is why they are not a
    reference."""
    times = np.linspace(1.0, 400.0, 50)
    numerical = solve_ode(times, **PAPER)
    exact = simulate(times, **PAPER)
    error = np.max(np.abs(numerical["F"] / exact["F"] - 1))
    assert 1e-9 < error < 1e-2


# --- values at and before the stimulus, shapes, the DataFrame -------------------------------------

def test_initial_state_is_exact():
    permeability, calcium, force_values = states(0.0, **{**PAPER, "p0": 1.7})
    assert permeability == 1.7 and calcium == 0.0 and force_values == 0.0


def test_states_before_stimulus_are_zero():
    times = np.array([-1e3, -1.0, -1e-12])
    for values in states(times, **PAPER):
        np.testing.assert_array_equal(values, 0.0)
    assert np.all(solve_ode(times, **PAPER)[["P", "C", "F"]].to_numpy() == 0.0)


def test_broadcasting_shapes_and_values():
    times = np.linspace(0.0, 200.0, 5)[:, None]  # (5, 1)
    k1 = np.array([0.05, 0.1578, 1.0])  # (3,)
    results = states(times, k1, 0.29, 0.0628, 0.0572, 0.0172)
    for values in results:
        assert values.shape == (5, 3)
    for i, j in itertools.product(range(5), range(3)):
        single = states(float(times[i, 0]), float(k1[j]), 0.29, 0.0628, 0.0572, 0.0172)
        for values, value in zip(results, single):
            assert values[i, j] == value
    np.testing.assert_array_equal(force(times, k1, 0.29, 0.0628, 0.0572, 0.0172), results[2])
    assert np.ndim(states(3.0, **PAPER)[0]) == 0


def test_shapes_that_do_not_broadcast_raise():
    with pytest.raises(ParameterError) as error:
        states(np.zeros(4), np.full(3, 0.1), 0.29, 0.0628, 0.0572, 0.0172)
    assert error.value.field == "shape"


def test_simulate_columns_and_values():
    times = np.array([0.0, 10.0, 36.4, 100.0, 400.0])
    frame = simulate(times, **PAPER)
    assert isinstance(frame, pd.DataFrame)
    assert list(frame.columns) == ["t", "P", "C", "F"]
    assert len(frame) == times.size
    np.testing.assert_array_equal(frame["t"], times)
    for column, values in zip("PCF", states(times, **PAPER)):
        np.testing.assert_array_equal(frame[column], values)
    reference = solve_ode(times, **PAPER)
    assert list(reference.columns) == ["t", "P", "C", "F"]


def test_simulate_rejects_parameter_arrays_and_two_dimensional_times():
    with pytest.raises(ParameterError) as error:
        simulate([1.0, 2.0], **{**PAPER, "k2": [0.1, 0.2]})
    assert error.value.field == "k2"
    with pytest.raises(ParameterError) as error:
        simulate(np.ones((2, 2)), **PAPER)
    assert error.value.field == "t"


BAD_VALUES = [-0.1, 0.0, math.nan, math.inf, -math.inf, "fast"]


@pytest.mark.parametrize("name", PARAMETER_NAMES)
@pytest.mark.parametrize("bad", BAD_VALUES, ids=repr)
def test_bad_parameter_raises_naming_it(name, bad):
    parameters = {**PAPER, name: bad}
    for function in (states, force, simulate, solve_ode):
        with pytest.raises(ParameterError) as error:
            function(np.array([1.0, 2.0]), **parameters)
        assert error.value.field == name
        assert name in error.value.one_line()


@pytest.mark.parametrize("function", [states, solve_ode, simulate], ids=lambda f: f.__name__)
@pytest.mark.parametrize("bad", [math.nan, math.inf, "soon"], ids=repr)
def test_bad_time_raises_naming_it(function, bad):
    with pytest.raises(ParameterError) as error:
        function(bad if isinstance(bad, str) else [1.0, bad], **PAPER)
    assert error.value.field == "t"


# --- structural facts ---------------------------------------------------------------------------

@pytest.mark.parametrize("rates", [(0.1578, 0.0628, 0.0172), (2.0, 0.3, 1e-3), (0.05, 0.05, 0.7)])
def test_normalised_force_is_invariant_under_rate_permutations(rates):
    """F / F_peak depends on the set {k1, k2, k3}, not on which stage has which rate (all 6
    orders)."""
    # The time grid is built from the first permutation so that all are compared at the same times.
    first = twitch_features(rates[0], 0.29, rates[1], 0.0572, rates[2])
    times = np.geomspace(0.01 * first.t_c, 5.0 * (first.t_c + first.t_half), 30)
    shapes = []
    for k1, k2, k3 in itertools.permutations(rates):
        features = twitch_features(k1, 0.29, k2, 0.0572, k3)
        shapes.append(force(times, k1, 0.29, k2, 0.0572, k3) / features.f_peak)
    assert len(shapes) == 6
    for shape in shapes[1:]:
        np.testing.assert_allclose(shape, shapes[0], rtol=1e-12, atol=0.0)


@pytest.mark.parametrize("factors", [(2.0, 0.25, 2.0), (10.0, 0.1, 1.0), (0.5, 3.0, 2.0 / 3.0),
                                     (1e-3, 1e3, 1.0)])
def test_amplitude_parameters_enter_force_only_through_their_product(factors):
    a, b, c = factors
    times = np.geomspace(0.1, 500.0, 40)
    base = force(times, **PAPER)
    scaled = force(times, PAPER["k1"], PAPER["k1_star"] * a, PAPER["k2"], PAPER["k2_star"] * b,
                   PAPER["k3"], PAPER["p0"] * c)
    np.testing.assert_allclose(scaled, base, rtol=1e-14, atol=0.0)


def test_two_twitch_times_do_not_determine_three_rates():
    """A one-parameter family of distinct rate triples, all with the paper's exact t_c and
    t_half."""
    target = twitch_features(**PAPER)
    goal = np.array([target.t_c, target.t_half])

    def matching_rates(k1):
        def residual(log_rates):
            features = twitch_features(k1, 0.29, *np.exp(log_rates[:1]), 0.0572,
                                       *np.exp(log_rates[1:]))
            return np.array([features.t_c, features.t_half]) / goal - 1.0

        solution = root(residual, np.log([PAPER["k2"], PAPER["k3"]]), method="hybr",
                        options={"xtol": 1e-13})
        assert np.max(np.abs(residual(solution.x))) < 1e-12, f"no match found for k1 = {k1}"
        return (k1, *np.exp(solution.x))

    family = [matching_rates(k1) for k1 in (0.1, 0.1578, 0.3, 0.5)]
    for k1, k2, k3 in family:
        features = twitch_features(k1, 0.29, k2, 0.0572, k3)
        assert features.t_c == pytest.approx(target.t_c, rel=1e-9)
        assert features.t_half == pytest.approx(target.t_half, rel=1e-9)
    # Distinct as sets of rates (so not permutations of one another): sorted triples differ by > 10
    # %.
    for first, second in itertools.combinations(family, 2):
        difference = np.max(np.abs(np.sort(first) / np.sort(second) - 1.0))
        assert difference > 0.10


# --- impulse ------------------------------------------------------------------------------------

@pytest.mark.parametrize("parameters", [
    PAPER,
    {"k1": 0.05, "k1_star": 1.0, "k2": 0.05, "k2_star": 1.0, "k3": 0.05},
    {"k1": 2.0, "k1_star": 0.7, "k2": 0.01, "k2_star": 3.0, "k3": 0.3, "p0": 2.5},
])
def test_impulse_equals_integral_of_force(parameters):
    features = twitch_features(**parameters)
    split = 20.0 * (features.t_c + features.t_half)

    def integrand(t):
        return float(force(t, **parameters))

    head, _ = quad(integrand, 0.0, split, epsrel=1e-12, epsabs=0.0, limit=200)
    tail, _ = quad(integrand, split, math.inf, epsrel=1e-12, epsabs=0.0, limit=200)
    assert impulse(**parameters) == pytest.approx(head + tail, rel=1e-10)
    assert features.impulse == pytest.approx(head + tail, rel=1e-10)
