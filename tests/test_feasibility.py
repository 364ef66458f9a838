"""The reachable (t_c, t_half) set of the linear cascade (twitchfit.model.feasibility), checked
independently.

- ``MINIMUM_RATIO`` against ``mpmath.findroot`` at 30 digits of the equal-rate half-point equation
  (1e-13), and against ``twitch_features`` at three equal rates (1e-13);
- that it *is* the minimum: no ratio below ``MINIMUM_RATIO (1 - 1e-12)`` in a seeded sample of 10^5
  rate triples log-uniform in [1e-4, 10] 1/ms, and Nelder-Mead from seeded starts ends at equal
  rates;
- scale invariance (rates times s gives times over s, 1e-12);
- ``feasibility()``: closest points on the boundary and reachable (1e-9), the projection in spread
  units checked on a hand-built example and by direct minimisation, feasible pairs returned
  unchanged, errors.
"""
from __future__ import annotations

import json
import math

import mpmath
import numpy as np
import pytest
from scipy.optimize import minimize, minimize_scalar

from twitchfit import twitch_features
from twitchfit.errors import ParameterError
from twitchfit.model.feasibility import (
    MINIMUM_RATIO,
    Feasibility,
    describe,
    feasibility,
    latency_needed,
    latency_needed_within,
)


def _ratio(k1, k2, k3):
    features = twitch_features(k1, 1.0, k2, 1.0, k3, 1.0)
    return features.t_half / features.t_c


# --- the minimum ratio --------------------------------------------------------------------------

def test_minimum_ratio_matches_mpmath_root():
    with mpmath.workdps(30):
        def half_point_equation(tau):
            return 2 * mpmath.log(tau / 2) - (tau - 2) + mpmath.log(2)

        tau_h = mpmath.findroot(half_point_equation, (mpmath.mpf(3), mpmath.mpf(6)),
                                solver="anderson")
        assert tau_h > 2
        expected = float((tau_h - 2) / 2)
    assert MINIMUM_RATIO == pytest.approx(expected, rel=1e-13, abs=0.0)
    assert MINIMUM_RATIO == pytest.approx(1.07796, abs=1e-5)


@pytest.mark.parametrize("rate", [1e-4, 0.02, 1.0, 10.0])
def test_minimum_ratio_is_the_equal_rate_ratio(rate):
    assert _ratio(rate, rate, rate) == pytest.approx(MINIMUM_RATIO, rel=1e-13)


def test_no_sampled_rate_triple_goes_below_the_minimum():
    rng = np.random.default_rng(20240601)
    rates = np.exp(rng.uniform(math.log(1e-4), math.log(10.0), size=(100_000, 3)))
    ratios = _ratio(rates[:, 0], rates[:, 1], rates[:, 2])
    assert np.all(np.isfinite(ratios))
    assert ratios.min() >= MINIMUM_RATIO * (1.0 - 1e-12)


def test_local_minimisation_ends_at_equal_rates():
    """Minimise t_half / t_c over log(k2 / k1), log(k3 / k1) (the ratio does not depend on the
    scale)."""
    rng = np.random.default_rng(3)
    for _ in range(5):
        k1 = math.exp(rng.uniform(math.log(1e-3), math.log(1.0)))
        start = rng.uniform(-3.0, 3.0, size=2)
        assert _ratio(k1, k1 * math.exp(start[0]), k1 * math.exp(start[1])) > MINIMUM_RATIO * 1.01

        def objective(log_ratios, k1=k1):
            return _ratio(k1, k1 * math.exp(log_ratios[0]), k1 * math.exp(log_ratios[1]))

        result = minimize(objective, start, method="Nelder-Mead",
                          options={"xatol": 1e-10, "fatol": 1e-16, "maxiter": 20_000})
        assert result.success
        # The minimum is quadratic, so double precision in the ratio pins the rates to ~1e-7.
        assert np.max(np.abs(result.x)) < 1e-5
        assert result.fun == pytest.approx(MINIMUM_RATIO, rel=1e-12)


@pytest.mark.parametrize("scale", [1e-3, 7.3, 1e3])
def test_scaling_rates_scales_times_inversely(scale):
    rates = np.array([0.1578, 0.0628, 0.0172])
    base = twitch_features(rates[0], 0.29, rates[1], 0.0572, rates[2])
    scaled = twitch_features(*(rates[:1] * scale), 0.29, *(rates[1:2] * scale), 0.0572,
                             *(rates[2:] * scale))
    assert scaled.t_c == pytest.approx(base.t_c / scale, rel=1e-12)
    assert scaled.t_half == pytest.approx(base.t_half / scale, rel=1e-12)


# --- feasibility() ------------------------------------------------------------------------------

def _assert_reachable(result):
    """The closest point is on the boundary and three equal rates 2 / closest_t_c produce it."""
    assert result.closest_t_half / result.closest_t_c == pytest.approx(MINIMUM_RATIO, rel=1e-14)
    assert result.closest_rate == pytest.approx(2.0 / result.closest_t_c, rel=1e-15)
    rate = result.closest_rate
    features = twitch_features(rate, 1.0, rate, 1.0, rate, 1.0)
    assert features.t_c == pytest.approx(result.closest_t_c, rel=1e-9)
    assert features.t_half == pytest.approx(result.closest_t_half, rel=1e-9)


@pytest.mark.parametrize("t_c, t_half", [(40.0, 30.0), (10.0, 2.0), (73.2, 78.0)])
def test_unreachable_pair_without_spreads(t_c, t_half):
    result = feasibility(t_c, t_half)
    assert not result.feasible
    assert result.ratio == pytest.approx(t_half / t_c, rel=1e-15)
    assert result.ratio_shortfall == pytest.approx(MINIMUM_RATIO / (t_half / t_c) - 1.0, rel=1e-14)
    _assert_reachable(result)
    # Without spreads both times move by the same factor: t_c down, t_half up, product unchanged.
    assert result.closest_t_c < t_c and result.closest_t_half > t_half
    assert t_c / result.closest_t_c == pytest.approx(result.closest_t_half / t_half, rel=1e-14)
    assert math.isnan(result.distance_sd)
    assert describe(result).startswith("not reachable")


def test_projection_in_spread_units_hand_built_example():
    """Start on the boundary, step D spreads along the normal to the infeasible side, project
    back."""
    sd_c, sd_h, t_c0, steps = 2.0, 4.0, 30.0, 3.0
    slope = MINIMUM_RATIO * sd_c / sd_h  # the boundary t_half = M t_c in spread units: v = slope u
    norm = math.sqrt(1.0 + slope * slope)
    u = t_c0 / sd_c + steps * slope / norm
    v = MINIMUM_RATIO * t_c0 / sd_h - steps / norm
    t_c, t_half = u * sd_c, v * sd_h
    result = feasibility(t_c, t_half, sd_c, sd_h)
    assert not result.feasible
    assert result.closest_t_c == pytest.approx(t_c0, rel=1e-14)
    assert result.closest_t_half == pytest.approx(MINIMUM_RATIO * t_c0, rel=1e-14)
    assert result.distance_sd == pytest.approx(steps, rel=1e-14)
    # The offset (in spread units) is orthogonal to the boundary direction (1, slope).
    offset = np.array([(t_c - result.closest_t_c) / sd_c, (t_half - result.closest_t_half) / sd_h])
    assert abs(offset @ np.array([1.0, slope])) < 1e-12 * np.linalg.norm(offset) * norm
    _assert_reachable(result)
    assert "3.00 reported spreads away" in describe(result)


@pytest.mark.parametrize("t_c, t_half, sd_c, sd_h", [(40.0, 30.0, 5.0, 1.0), (10.0, 2.0, 0.5, 3.0),
                                                     (24.0, 18.0, 2.0, 2.0)])
def test_projection_is_the_nearest_boundary_point(t_c, t_half, sd_c, sd_h):
    result = feasibility(t_c, t_half, sd_c, sd_h)

    def distance(boundary_t_c):
        return math.hypot((t_c - boundary_t_c) / sd_c,
                          (t_half - MINIMUM_RATIO * boundary_t_c) / sd_h)

    nearest = minimize_scalar(distance, bracket=(0.1 * t_c, 2.0 * t_c), tol=1e-12)
    assert result.closest_t_c == pytest.approx(nearest.x, rel=1e-7)
    assert result.distance_sd == pytest.approx(nearest.fun, rel=1e-12)
    _assert_reachable(result)


@pytest.mark.parametrize("t_c, t_half", [(36.4, 58.1), (10.0, 10.0 * MINIMUM_RATIO), (5.0, 500.0)])
def test_feasible_pair_is_returned_unchanged(t_c, t_half):
    for spreads in ((), (1.0, 2.0)):
        result = feasibility(t_c, t_half, *spreads)
        assert result.feasible
        assert result.closest_t_c == t_c and result.closest_t_half == t_half
        assert result.ratio_shortfall == 0.0 and result.distance_sd == 0.0
        assert math.isnan(result.closest_rate)
        assert result.minimum_ratio == MINIMUM_RATIO
        assert describe(result).startswith("reachable")


def test_arrays_broadcast_and_summary_is_json():
    result = feasibility(np.array([[40.0], [36.4]]), np.array([30.0, 58.1, 20.0]), 2.0, 3.0)
    assert isinstance(result, Feasibility)
    assert result.feasible.shape == (2, 3)
    np.testing.assert_array_equal(result.feasible, [[False, True, False], [False, True, False]])
    json.dumps(result.summary())
    assert describe(result, (1, 1)).startswith("reachable")
    assert describe(result, (0, 0)).startswith("not reachable")


@pytest.mark.parametrize("name", ["t_c", "t_half", "t_c_sd", "t_half_sd"])
@pytest.mark.parametrize("bad", [-1.0, 0.0, math.nan, math.inf, "long"], ids=repr)
def test_bad_input_raises_naming_it(name, bad):
    arguments = {"t_c": 40.0, "t_half": 30.0, "t_c_sd": 2.0, "t_half_sd": 3.0, name: bad}
    with pytest.raises(ParameterError) as error:
        feasibility(**arguments)
    assert error.value.field == name


@pytest.mark.parametrize("given, missing", [("t_c_sd", "t_half_sd"), ("t_half_sd", "t_c_sd")])
def test_one_spread_alone_raises_naming_the_missing_one(given, missing):
    with pytest.raises(ParameterError) as error:
        feasibility(40.0, 30.0, **{given: 2.0})
    assert error.value.field == missing


# --- electromechanical latency -------------------------------------------------------------------

def test_latency_needed_hand_derived():
    # t_c = 10, t_half = 8 m: the cascade reaches (8, 8 m) exactly on the boundary, so d = 2.
    assert latency_needed(10.0, 8.0 * MINIMUM_RATIO) == pytest.approx(2.0, abs=1e-12)
    # Cat anterior tibialis, Table 1: 53 - 52 / 1.077962 = 4.7608 ms.
    assert latency_needed(53.0, 52.0) == pytest.approx(4.7608, abs=1e-4)
    # Reachable pairs need none; arrays broadcast.
    out = latency_needed(np.array([[53.0], [36.2]]), np.array([52.0, 58.4]))
    assert out.shape == (2, 2) and out[1, 1] == 0.0 and out[0, 0] == pytest.approx(4.7608, abs=1e-4)
    assert isinstance(latency_needed(36.2, 58.4), float) and latency_needed(36.2, 58.4) == 0.0


def test_latency_needed_makes_the_pair_reachable():
    rng = np.random.default_rng(5)
    t_c = rng.uniform(5.0, 100.0, 200)
    t_half = t_c * rng.uniform(0.3, 2.0, 200)
    latency = latency_needed(t_c, t_half)
    assert (latency >= 0.0).all() and (latency < t_c).all()
    shifted = feasibility(t_c - latency, t_half)
    assert np.all(shifted.ratio >= MINIMUM_RATIO * (1 - 1e-12))
    unreachable = latency > 0.0
    # Smallest: any less latency leaves the pair unreachable.
    less = feasibility(t_c[unreachable] - 0.999 * latency[unreachable], t_half[unreachable])
    assert not less.feasible.any()


def test_latency_needed_within_spreads_hand_derived_and_by_minimisation():
    # t_c = 10, t_half = 8 m, spreads 0.3 and 0.4 m: 2 - 2 hypot(0.3, 0.4) = 1.
    m = MINIMUM_RATIO
    assert latency_needed_within(10.0, 8.0 * m, 0.3, 0.4 * m) == pytest.approx(1.0, abs=1e-12)
    assert latency_needed_within(10.0, 8.0 * m, 3.0, 3.0) == 0.0
    # Against a brute-force scan of the 2-spread ellipse.
    t_c, t_half, sd_c, sd_h = 24.0, 18.0, 2.0, 2.0
    angle = np.linspace(0.0, 2.0 * np.pi, 200001)
    radius = np.linspace(0.0, 2.0, 41)[:, None]
    c = t_c + radius * sd_c * np.cos(angle)
    h = t_half + radius * sd_h * np.sin(angle)
    brute = float(np.min(c - h / m))
    assert latency_needed_within(t_c, t_half, sd_c, sd_h) == pytest.approx(brute, abs=1e-8)
    assert latency_needed_within(t_c, t_half, sd_c, sd_h, n_sd=0.0) == pytest.approx(
        latency_needed(t_c, t_half), abs=1e-12)


def test_latency_needed_errors():
    with pytest.raises(ParameterError):
        latency_needed(-1.0, 5.0)
    with pytest.raises(ParameterError):
        latency_needed_within(10.0, 5.0, 0.0, 1.0)
    with pytest.raises(ParameterError):
        latency_needed_within(10.0, 5.0, 1.0, 1.0, n_sd=-1.0)


# --- a features-only fit with a varied onset ----------------------------------------------------

ONSET = '''
[parameters.onset]
value = 3.0
min = 0.0
max = 6.0
prior = { dist = "truncnormal", mu = 3.0, sigma = 1.0, lower = 0.0, upper = 6.0 }
'''


def _onset_spec(tmp_path, onset=True):
    from spec_writers import features_spec

    # t_half / t_c = 20 / 20 is below the minimum; the cascade needs 20 - 20 / 1.078 = 1.45 ms of
    # latency, which the onset prior allows.
    path = features_spec(tmp_path, "latency" if onset else "no_latency", 20.0, 0.3, 20.0, 0.3,
                         max_steps=2000, check_every=500, n_starts=3)
    if onset:
        path.write_text(path.read_text(encoding="utf-8") + ONSET, encoding="utf-8")
    return path


def test_features_spec_may_vary_onset_and_feasibility_uses_it(tmp_path):
    from twitchfit.fit.pipeline import _check_feasibility, build_problem
    from twitchfit.inputs.spec import load_spec

    spec = load_spec(_onset_spec(tmp_path))
    assert spec.parameters["onset"].vary
    check = _check_feasibility(build_problem(spec).problem)[0]
    # The most favourable allowed onset (its upper bound, 6 ms) is subtracted: 20 / 14 is reachable.
    assert check["feasible"] and check["onset_ms"] == 6.0
    without = _check_feasibility(build_problem(load_spec(_onset_spec(tmp_path, False))).problem)[0]
    assert not without["feasible"] and not without["within_tolerance"]


@pytest.mark.slow
def test_features_fit_with_varied_onset_reaches_an_otherwise_unreachable_twitch(tmp_path):
    from twitchfit.fit.pipeline import run_fit

    result = run_fit(_onset_spec(tmp_path), progress=False)
    assert result.feasible and result.posterior is not None
    assert result.status in ("ok", "not_converged")
    names = list(result.least_squares.names)
    onset = result.least_squares.values[names.index("onset")]
    assert onset >= latency_needed(20.0, 20.0) - 0.1
    problem = result.prepared.problem
    best = problem.full_parameters(result.least_squares.values[None])
    predicted = problem.predicted_features(best)
    assert float(predicted["t_c"][0]) == pytest.approx(20.0, abs=0.6)
    assert float(predicted["t_half"][0]) == pytest.approx(20.0, abs=0.6)
    draws = np.asarray(result.posterior.samples)[..., list(result.posterior.names).index("onset")]
    assert np.quantile(draws, 0.05) > 1.0


def test_feasibility_command_says_the_latency_needed(capsys):
    from twitchfit.cli.main import main

    assert main(["feasibility", "--t-c", "53", "--t-half", "52"]) == 0
    assert "latency of 4.76 ms" in capsys.readouterr().out
    assert main(["feasibility", "--t-c", "24", "--t-half", "18", "--t-c-sd", "2", "--t-half-sd",
                 "2", "--json"]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["latency_needed_ms"] == pytest.approx(7.3018, abs=1e-3)
    assert payload["latency_needed_2sd_ms"] == pytest.approx(1.8457, abs=1e-3)
    assert main(["feasibility", "--t-c", "36.2", "--t-half", "58.4", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["latency_needed_ms"] == 0.0
