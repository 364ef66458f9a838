"""The linear members of the model family (chain_n, two_component, raikova, fuglevand) against
independent references: mpmath divided differences at 150 digits, scipy's Radau solution of the
ODEs at rtol 1e-11, the features by brentq and quadrature on the models' own shapes, and the
reachable ratios by sampling. Tolerances are stated at each assertion."""
from __future__ import annotations

import math

import mpmath
import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp
from scipy.optimize import brentq, minimize_scalar

from twitchfit.model.divided_differences import chain_stage, workspace
from twitchfit.model.feasibility import MINIMUM_RATIO
from twitchfit.model.gamma_shape import half_relaxation_ratio, power_for_ratio
from twitchfit.model.registry import get_model

mpmath.mp.dps = 150


def chain_reference(rates, t):
    """``t^(n-1) e[-k_1 t .. -k_n t]`` in mpmath: the sum formula where the rates differ (150
    digits absorb the cancellation of nearly equal ones), ``t^(n-1) e^(-k t) / (n-1)!`` where all
    are equal."""
    rates = [mpmath.mpf(float(k)) for k in rates]
    t = mpmath.mpf(float(t))
    n = len(rates)
    if len(set(rates)) == 1:
        return t ** (n - 1) * mpmath.e ** (-rates[0] * t) / mpmath.factorial(n - 1)
    assert len(set(rates)) == n, "the sum formula needs distinct points"
    points = [-k * t for k in rates]
    total = mpmath.mpf(0)
    for i, x in enumerate(points):
        denominator = mpmath.mpf(1)
        for j, y in enumerate(points):
            if j != i:
                denominator *= x - y
        total += mpmath.e ** x / denominator
    return t ** (n - 1) * total


RATE_SETS = [
    [0.1578, 0.0628, 0.0172],
    [0.2, 0.05],
    [0.3, 0.1, 0.05, 0.02],
    [0.05] * 5,
    [0.05 * (1 + 1e-15 * i) for i in range(4)],  # nearly equal: 1e-15 apart
    [0.05 * (1 + 1e-8 * i) for i in range(6)],
    [0.05 * (1 + 1e-3 * i) for i in range(8)],
    [1e-4, 1.1e-4, 5.0, 5.0 * (1 + 1e-12)],  # tiny and huge, with a nearly equal pair
    [8.0, 3.0, 1.0, 0.4, 0.1, 0.05, 0.01, 0.002],
    [0.07, 0.07, 0.07, 0.02],  # three equal, one apart
]


@pytest.mark.parametrize("rates", RATE_SETS)
def test_chain_stage_matches_mpmath(rates):
    """The chain's force per unit amplitude against the 150-digit divided difference, at times
    spanning the twitch: 1e-12 relative (measured: a few 1e-15)."""
    if len(set(rates)) not in (1, len(rates)):
        # three equal and one apart: mpmath's divided difference by its integral representation
        rates_mp = [mpmath.mpf(r) for r in rates]

        def reference(t):
            x = [-k * mpmath.mpf(t) for k in rates_mp]
            # e[a,a,a,b] = (e[a,a,b] - e[a,a,a]) / (b - a), e[a,a,b] = (e[a,b] - e^a) / (b - a)
            a, b = x[0], x[3]
            e_ab = (mpmath.e ** b - mpmath.e ** a) / (b - a)
            e_aab = (e_ab - mpmath.e ** a) / (b - a)
            e_aaab = (e_aab - mpmath.e ** a / 2) / (b - a)
            return mpmath.mpf(t) ** 3 * e_aaab
    else:
        def reference(t):
            return chain_reference(rates, t)
    work = workspace()
    k = np.array(rates, dtype=float)
    scale = len(rates) / min(rates)
    for t in (1e-3, 0.1, 1.0, 10.0, 0.3 * scale, scale, 3 * scale):
        exact = reference(t)
        value = chain_stage(k, len(rates), t, work)
        assert abs(value - float(exact)) <= 1e-12 * float(abs(exact)) + 1e-300, (t, value, exact)


@pytest.mark.parametrize("name, rates", [("chain_2", [0.2, 0.05]),
                                         ("chain_4", [0.3, 0.1, 0.1, 0.02]),
                                         ("chain_8", [0.4, 0.3, 0.25, 0.2, 0.2, 0.1, 0.05, 0.03])])
def test_chain_matches_the_ode(name, rates):
    """shape_matrix and shape_matrix_uniform against scipy DOP853 at rtol 1e-11 (atol 1e-16):
    1e-8 of the peak; the two evaluations agree to 1e-12 relative."""
    model = get_model(name)
    n = len(rates)

    def rhs(_, x):
        out = np.empty(n)
        out[0] = -rates[0] * x[0]
        out[1:] = x[:-1] - np.array(rates[1:]) * x[1:]
        return out

    time = np.linspace(0.0, 400.0, 4001)
    solution = solve_ivp(rhs, (0.0, 400.0), np.eye(n)[0], method="DOP853", rtol=1e-11,
                         atol=1e-16, t_eval=time)
    values = {f"rate_{i + 1}": np.array([k]) for i, k in enumerate(rates)}
    closed = model.shape_matrix(time, values, np.zeros(1))[0]
    uniform = model.shape_matrix_uniform(time, 0.1, values, np.zeros(1))[0]
    assert np.max(np.abs(closed - solution.y[-1])) < 1e-8 * closed.max()
    positive = closed > 0
    assert np.max(np.abs(uniform[positive] / closed[positive] - 1)) < 1e-12
    assert not uniform[~positive].any()


def test_chain_of_three_is_the_cascade_and_symmetric_in_its_rates():
    """chain_3 equals the biomimetic cascade's unit force (1e-13 relative) and every permutation
    of a chain's rates gives the same shape and features (1e-12 relative)."""
    chain, cascade = get_model("chain_3"), get_model("biomimetic")
    time = np.linspace(0.0, 300.0, 301)
    rates = {"rate_1": np.array([0.1578]), "rate_2": np.array([0.0628]),
             "rate_3": np.array([0.0172])}
    ours = chain.shape_matrix(time, rates, np.zeros(1))[0]
    theirs = cascade.shape_matrix(time, dict(zip(cascade.default_order, rates.values())),
                                  np.zeros(1))[0]
    assert np.allclose(ours, theirs, rtol=1e-13, atol=0)
    import itertools
    chain4 = get_model("chain_4")
    base = [0.3, 0.1, 0.1 * (1 + 1e-9), 0.02]
    reference = None
    for permutation in itertools.permutations(base):
        values = {f"rate_{i + 1}": np.array([k]) for i, k in enumerate(permutation)}
        shape = chain4.shape_matrix(time, values, np.zeros(1))[0]
        features = chain4.shape_features(values)
        if reference is None:
            reference = shape, features
        assert np.allclose(shape, reference[0], rtol=1e-12, atol=0)
        for key in ("t_c", "t_half", "f_peak", "impulse"):
            assert features[key][0] == pytest.approx(reference[1][key][0], rel=1e-12)


def _features_by_hand(shape, t_scale):
    """t_c, t_half, f_peak, impulse of a unimodal shape by brentq/bounded search and quad."""
    peak = minimize_scalar(lambda t: -shape(t), bounds=(1e-6 * t_scale, 20 * t_scale),
                           method="bounded", options={"xatol": 1e-12 * t_scale}).x
    height = shape(peak)
    half = brentq(lambda t: shape(t) - height / 2, peak, 200 * t_scale, xtol=1e-13 * t_scale)
    area = quad(shape, 0, 400 * t_scale, limit=400, epsabs=0, epsrel=1e-12)[0]
    return peak, half - peak, height, area


@pytest.mark.parametrize("name, values, t_scale", [
    ("chain_2", {"rate_1": 0.2, "rate_2": 0.05}, 25.0),
    ("chain_5", {"rate_1": 0.3, "rate_2": 0.1, "rate_3": 0.1, "rate_4": 0.1,
                 "rate_5": 0.01}, 100.0),
    ("chain_6", {f"rate_{i}": 0.05 for i in range(1, 7)}, 100.0),
    ("two_component", {"k1": 0.16, "k2": 0.063, "k3_fast": 0.05, "k3_slow": 0.008,
                       "amplitude_fast": 1.0, "amplitude_slow": 0.4}, 40.0),
    ("two_component", {"k1": 0.16, "k2": 0.16, "k3_fast": 0.16, "k3_slow": 0.16 * (1 + 1e-12),
                       "amplitude_fast": 1.0, "amplitude_slow": 1e-3}, 20.0),
    ("raikova", {"power": 2.0, "rate": 0.05}, 40.0),
    ("raikova", {"power": 3.7, "rate": 0.2}, 20.0),
    ("raikova", {"power": 0.3, "rate": 0.01}, 30.0),
    ("raikova", {"power": 40.0, "rate": 1.0}, 40.0),
    ("fuglevand", {"contraction_time": 37.0}, 37.0),
])
def test_features_against_root_finding_and_quadrature(name, values, t_scale):
    """The model's features against brentq (t_half), a bounded search (t_c, f_peak; 1e-6
    relative: the maximum of a smooth function is flat) and quadrature (impulse, 1e-8), the
    root-found t_half 1e-9 relative to t_c + t_half."""
    model = get_model(name)
    arrays = {key: np.array([value]) for key, value in values.items()}

    def shape(t):
        return float(model.shape_matrix(np.array([t]), arrays, np.zeros(1))[0, 0])

    t_c, t_half, f_peak, impulse = _features_by_hand(shape, t_scale)
    features = model.shape_features(arrays)
    assert features["t_c"][0] == pytest.approx(t_c, rel=1e-6)
    assert features["f_peak"][0] == pytest.approx(f_peak, rel=1e-10)
    # the half point is a simple root: brentq pins it to 1e-13 of the time scale
    assert features["t_c"][0] + features["t_half"][0] == pytest.approx(t_c + t_half, rel=1e-9)
    assert features["impulse"][0] == pytest.approx(impulse, rel=1e-8)


def test_gamma_shape_ratio_in_closed_form_limits():
    """u(m) is the cascade's minimum at m = 2, Fuglevand's 1.67835 (x e^(1-x) = 1/2) at m = 1;
    power_for_ratio inverts it to 1e-12 over m in [1e-2, 1e4]; u ~ sqrt(2 ln2 / m) for large m
    (to 1e-3 at m = 1e6); m -> integer is smooth (u(2 +- 1e-9) within 1e-8 of u(2))."""
    assert half_relaxation_ratio(2.0) == pytest.approx(MINIMUM_RATIO, rel=1e-14)
    x_h = brentq(lambda x: x * math.exp(1 - x) - 0.5, 1.0 + 1e-12, 20.0, xtol=1e-15)
    assert half_relaxation_ratio(1.0) == pytest.approx(x_h - 1.0, rel=1e-13)
    powers = np.geomspace(1e-2, 1e4, 50)
    assert np.allclose(power_for_ratio(half_relaxation_ratio(powers)), powers, rtol=1e-9)
    assert half_relaxation_ratio(1e6) == pytest.approx(math.sqrt(2 * math.log(2) / 1e6),
                                                        rel=1e-3)
    for m in (2.0 - 1e-9, 2.0 + 1e-9):
        assert abs(half_relaxation_ratio(m) - MINIMUM_RATIO) < 1e-8


@pytest.mark.parametrize("name", ["chain_2", "chain_3", "chain_5", "chain_8", "two_component"])
def test_sampled_ratios_stay_in_the_stated_region(name):
    """Random parameter sets (seed 12; rates log-uniform over 1e-3..1 1/ms, amplitudes over
    e^-8..e^8) never go below the stated minimum ratio (by 1e-9), and some come within 2 % of
    it: the boundary is the infimum."""
    model = get_model(name)
    rng = np.random.default_rng(12)
    count = 4000
    values = {}
    for info in model.parameters:
        if info.unit == "1/ms":
            values[info.name] = np.exp(rng.uniform(math.log(1e-3), 0.0, count))
        else:
            values[info.name] = np.exp(rng.uniform(-8, 8, count))
    # nudge half of the sets towards equal rates, where the boundary lies
    rates = [info.name for info in model.parameters if info.unit == "1/ms"]
    common = values[rates[0]][: count // 2]
    for name_rate in rates[1:]:
        values[name_rate][: count // 2] = common * np.exp(rng.normal(0, 0.02, count // 2))
    features = model.shape_features(values)
    ratio = features["t_half"] / features["t_c"]
    minimum = model.reachable_boundary()[0]
    assert ratio.min() >= minimum * (1 - 1e-9)
    assert ratio.min() <= minimum * 1.02


def test_reachability_of_each_model():
    """Fuglevand reaches its one ray (1.67835) and nothing else (distance in spreads from the
    projection by hand); raikova reaches the cascade's unreachable cat anterior tibialis (53, 52
    ms) with the power that gives it; a chain of 8 reaches it, a chain of 3 does not."""
    fuglevand = get_model("fuglevand")
    ratio = fuglevand.reachable_boundary()[0]
    assert fuglevand.reachability(30.0, 30.0 * ratio).feasible
    off = fuglevand.reachability(30.0, 40.0, 1.0, 1.0)
    assert not off.feasible
    # projection of (30, 40) onto the line y = r x: distance |r x - y| / sqrt(1 + r^2)
    assert off.distance_sd == pytest.approx(abs(ratio * 30 - 40) / math.hypot(1, ratio), rel=1e-12)
    raikova = get_model("raikova").reachability(53.0, 52.0)
    assert raikova.feasible
    power = raikova.summary["power_needed"]
    assert half_relaxation_ratio(power) == pytest.approx(52.0 / 53.0, rel=1e-12)
    assert get_model("chain_8").reachability(53.0, 52.0).feasible
    assert not get_model("chain_3").reachability(53.0, 52.0).feasible


def test_two_component_matches_the_ode():
    """The two-component force against DOP853 at rtol 1e-11 on the ODEs (shared P and C, two force
    stages): 1e-8 of the peak; its uniform-grid evaluation agrees with the closed form to 1e-12."""
    model = get_model("two_component")
    k1, k2, fast, slow, a_fast, a_slow = 0.16, 0.063, 0.05, 0.008, 1.0, 0.4

    def rhs(_, x):
        return [-k1 * x[0], x[0] - k2 * x[1], x[1] - fast * x[2], x[1] - slow * x[3]]

    time = np.linspace(0.0, 600.0, 6001)
    solution = solve_ivp(rhs, (0.0, 600.0), [1.0, 0.0, 0.0, 0.0], method="DOP853", rtol=1e-11,
                         atol=1e-16, t_eval=time)
    reference = a_fast * solution.y[2] + a_slow * solution.y[3]
    values = {"k1": k1, "k2": k2, "k3_fast": fast, "k3_slow": slow, "amplitude_fast": a_fast,
              "amplitude_slow": a_slow}
    arrays = {name: np.array([value]) for name, value in values.items()}
    predicted = model.gain(values) * model.shape_matrix(time, arrays, np.zeros(1))[0]
    assert np.max(np.abs(predicted - reference)) < 1e-8 * reference.max()
    uniform = model.gain(values) * model.shape_matrix_uniform(time, 0.1, arrays, np.zeros(1))[0]
    assert np.allclose(uniform[1:], predicted[1:], rtol=1e-12, atol=0)


@pytest.mark.parametrize("name", ["chain_2", "chain_4", "chain_8", "two_component", "raikova"])
def test_features_are_finite_over_the_whole_rate_range(name):
    """Rates log-uniform over the command line's 1e-4..1e3 1/ms (powers 1e-3..1e3, amplitudes
    e^-20..e^20; seed 5): every feature finite and positive, t_c + t_half a crossing of half the
    peak (the shape there is F_peak / 2 to 1e-9), where the states themselves underflow."""
    model = get_model(name)
    rng = np.random.default_rng(5)
    count = 2000
    values = {}
    for info in model.parameters:
        low, high = ((1e-4, 1e3) if info.unit == "1/ms" else (1e-3, 1e3) if info.unit == "1"
                     else (math.exp(-20), math.exp(20)))
        values[info.name] = np.exp(rng.uniform(math.log(low), math.log(high), count))
    features = model.shape_features(values)
    for key, array in features.items():
        assert np.all(np.isfinite(array) & (array > 0)), key
    half_point = features["t_c"] + features["t_half"]
    at_half = np.array([model.shape_matrix(half_point[i:i + 1], {k: v[i:i + 1] for k, v in
                                                                 values.items()},
                                           np.zeros(1))[0, 0] for i in range(0, count, 50)])
    assert np.allclose(at_half, 0.5 * features["f_peak"][::50], rtol=1e-9, atol=0)


@pytest.mark.parametrize("name", ["chain_2", "chain_4", "chain_8", "two_component", "raikova",
                                  "fuglevand", "cooperative", "ding2003"])
def test_reference_values_give_the_asked_contraction_time(name):
    """The starter specs' prior medians (reference_values): t_c exactly (1e-9) and, for a ratio
    the model reaches, t_half too (1e-6; two_component, fuglevand and the two nonlinear models
    scale one shape by one factor, as the cascade's reference does, which matches the product
    t_c t_half); gain_for_peak gives a peak of 1 (1e-9)."""
    model = get_model(name)
    t_c, t_half = 40.0, 70.0
    defaults = {p.name: p.default for p in model.parameters if p.default is not None}

    def features(values):
        values = {**defaults, **values}
        values = {**values, **model.gain_for_peak(values, 1.0)}
        gain = float(np.ravel(model.gain(values))[0])
        out = model.shape_features({k: np.array([v]) for k, v in values.items()})
        assert gain * out["f_peak"][0] == pytest.approx(1.0, rel=1e-9)
        return out

    alone = features(model.reference_values(t_c))
    assert alone["t_c"][0] == pytest.approx(t_c, rel=1e-9)
    both = features(model.reference_values(t_c, t_half))
    if name in ("two_component", "fuglevand", "cooperative", "ding2003"):
        assert both["t_c"][0] * both["t_half"][0] == pytest.approx(t_c * t_half, rel=1e-9)
    else:
        assert both["t_c"][0] == pytest.approx(t_c, rel=1e-6)
        assert both["t_half"][0] == pytest.approx(t_half, rel=1e-6)


@pytest.mark.parametrize("name", ["chain_4", "two_component", "raikova", "fuglevand"])
def test_init_writes_a_spec_of_the_model_that_loads(name, tmp_path, capsys):
    """twitchfit init --times and --literature with --model NAME: the spec names exactly the
    model's parameters (and the latency) and loads."""
    from twitchfit.cli import main
    from twitchfit.inputs.spec import load_spec

    model = get_model(name)
    for option in (["--times", "40", "70"], ["--literature", "cat_anterior_tibialis_37c_ruch1965"]):
        out = tmp_path / f"{name}_{option[0][2:]}.toml"
        assert main(["init", *option, "--model", name, "--out", str(out)]) == 0
        spec = load_spec(out)
        assert spec.model == name
        assert set(spec.parameters) == set(model.parameter_names) | {"onset"}
    capsys.readouterr()


@pytest.mark.parametrize("name", ["cooperative", "ding2003"])
def test_init_gives_a_nonlinear_model_its_dimensionless_priors(name, tmp_path, capsys):
    """twitchfit init with a nonlinear model: the spec loads, varies the reference's shape
    parameters and the latency, fixes the force scale, and gives the shape parameters that are
    not time scales (the Hill coefficient, Ding's km) their own prior and bounds, not the class's
    sigma(log)."""
    from twitchfit.cli import main
    from twitchfit.inputs.spec import load_spec

    model = get_model(name)
    for option in (["--times", "40", "70"], ["--literature", "rat_edl_27c_posterino2000"]):
        out = tmp_path / f"{name}_{option[0][2:]}.toml"
        assert main(["init", *option, "--model", name, "--out", str(out)]) == 0
        spec = load_spec(out)
        varied = {p for p, item in spec.parameters.items() if item.vary}
        assert varied == set(model.reference_values(40.0)) | {"onset"}
        for parameter, (sigma, low, high) in model.dimensionless_priors.items():
            item = spec.parameters[parameter]
            assert (item.prior.sigma, item.min, item.max) == (sigma, low, high)
    capsys.readouterr()


def test_feasibility_command_takes_a_model(tmp_path, capsys):
    """twitchfit feasibility --model: the model's reachability in the JSON (Fuglevand's
    distance in spreads as the hand projection above), its map drawn (a PNG), and an unknown
    model one line with exit 2."""
    import json

    from twitchfit.cli import main

    assert main(["feasibility", "--t-c", "30", "--t-half", "40", "--t-c-sd", "1",
                 "--t-half-sd", "1", "--model", "fuglevand", "--json"]) == 0
    payload = json.loads(capsys.readouterr().out)
    ratio = get_model("fuglevand").reachable_boundary()[0]
    assert payload["model"] == "fuglevand" and not payload["feasible"]
    assert payload["distance_sd"] == pytest.approx(abs(ratio * 30 - 40) / math.hypot(1, ratio),
                                                   rel=1e-12)
    plot = tmp_path / "map.png"
    assert main(["feasibility", "--model", "raikova", "--plot", str(plot)]) == 0
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    capsys.readouterr()
    assert main(["feasibility", "--model", "nope"]) == 2
    error = capsys.readouterr().err.strip().splitlines()
    assert len(error) == 1 and "--model" in error[0] and "nope" in error[0]


@pytest.mark.slow
def test_table1_model_specs_are_current_and_load():
    """fits/models/ holds exactly what fits/make_table1_model_specs.py writes (a raikova spec
    for every Table 1 row, the shortest reaching chain, two_component where the cascade reaches
    the row with latency), and one of each model loads with a finite log posterior at its
    start and the row feasible."""
    import importlib.util
    import sys
    from pathlib import Path

    from twitchfit.fit.pipeline import _check_feasibility, build_problem
    from twitchfit.inputs.spec import load_spec

    fits = Path(__file__).resolve().parents[1] / "fits"
    sys.path.insert(0, str(fits))
    try:
        spec = importlib.util.spec_from_file_location("make_table1_model_specs",
                                                      fits / "make_table1_model_specs.py")
        generator = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(generator)
        expected = generator.specs()
    finally:
        sys.path.remove(str(fits))
    committed = {path.name: path.read_text(encoding="utf-8")
                 for path in (fits / "models").glob("*.toml")}
    assert committed == expected
    assert sum(name.endswith("_raikova.toml") for name in committed) == 18
    for suffix in ("_raikova.toml", "_chain_8.toml", "_two_component.toml"):
        name = next(name for name in sorted(committed) if name.endswith(suffix))
        problem = build_problem(load_spec(fits / "models" / name)).problem
        assert np.isfinite(problem.log_posterior(problem.initial_coordinates()[None, :])[0])
        assert all(check["feasible"] for check in _check_feasibility(problem))
