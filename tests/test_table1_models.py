"""Table 1 across models: the reach table (fits/model_reach.py) against reachability derived by
hand, the generator's choice of specs against the reach table, and the README's fitted table
(validation/table1_models.py) current with its shipped fits."""
from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import mpmath
import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(autouse=True)
def _fits_on_path(monkeypatch):
    """The scripts in fits/ import each other."""
    monkeypatch.syspath_prepend(str(ROOT / "fits"))


def _load(path: Path):
    """A script of the repository (fits/ or validation/) as a module."""
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _equal_rate_ratio(power: float) -> float:
    """t_half / t_c of t^m e^(-t), by hand: its peak is at t = m, and half the peak is reached
    at m (1 + u) with m (log(1 + u) - u) = -ln 2 (u > 0), solved with mpmath at 40 digits."""
    with mpmath.workdps(40):
        m = mpmath.mpf(power)
        u = mpmath.findroot(lambda u: m * (mpmath.log1p(u) - u) + mpmath.log(2), 2 / mpmath.sqrt(m))
        return float(u)


@pytest.fixture
def reach_rows():
    return _load(ROOT / "fits" / "model_reach.py").rows()


def test_equal_rate_ratio_by_hand():
    """The hand root reproduces the README's numbers: Fuglevand's 1.6783 (m = 1) and the
    cascade's minimum 1.0780 (m = 2)."""
    assert _equal_rate_ratio(1.0) == pytest.approx(1.6783, abs=5e-5)
    assert _equal_rate_ratio(2.0) == pytest.approx(1.0780, abs=5e-5)


@pytest.mark.slow
def test_reach_table_agrees_with_reachability_by_hand(reach_rows):
    """On every Table 1 row: the shortest chain (with and without the class's latency) is the
    smallest n whose equal-rate ratio (the chain's minimum) the row's ratio reaches; the cascade
    (and two_component) reach a row exactly when the chain of three does; the Raikova power has
    the row's ratio; Fuglevand's distance is the row's distance in spreads from its single ray; the
    cooperative and Ding models reach a row whose ratio, with a latency from 0 to the class's
    largest, lies in their cones."""
    from twitchfit.inputs.literature import load_literature
    from twitchfit.inputs.literature_priors import literature_priors
    from twitchfit.model.cooperative import RATIO_RANGE as COOPERATIVE_RANGE
    from twitchfit.model.ding2003 import RATIO_RANGE as DING_RANGE

    minimum = {n: _equal_rate_ratio(n - 1.0) for n in range(2, 9)}
    table = load_literature().set_index("id")
    assert [row["id"] for row in reach_rows] == list(table.index)

    def shortest(ratio):
        return next((f"chain_{n}" for n in range(2, 9) if ratio >= minimum[n]), "none")

    for row in reach_rows:
        literature = table.loc[row["id"]]
        t_c, t_half = float(literature["t_c_ms"]), float(literature["t_half_ms"])
        latency = literature_priors(literature).onset_max_ms
        assert row["ratio"] == pytest.approx(t_half / t_c, rel=1e-12)
        assert row["chain"] == shortest(t_half / t_c), row["id"]
        assert row["chain_latency"] == shortest(t_half / (t_c - latency)), row["id"]
        assert row["cascade"] == (t_half / t_c >= minimum[3]), row["id"]
        assert row["cascade_latency"] == (t_half / (t_c - latency) >= minimum[3]), row["id"]
        assert _equal_rate_ratio(row["raikova_power"]) == pytest.approx(t_half / t_c, rel=1e-9)
        sd_c, sd_h = literature["t_c_sd_ms"], literature["t_half_sd_ms"]
        if not (sd_c > 0 and sd_h > 0):
            sd_c, sd_h = 0.1 * t_c, 0.1 * t_half
        ratio = minimum[2]
        # distance of (t_c/sd_c, t_half/sd_h) from the line through 0 along (1/sd_c, ratio/sd_h)
        expected = abs(t_c / sd_c * ratio / sd_h - t_half / sd_h / sd_c) / math.hypot(
            1 / sd_c, ratio / sd_h)
        assert row["fuglevand_sd"] == pytest.approx(expected, rel=1e-4), row["id"]
        for name, (low, high) in (("cooperative", COOPERATIVE_RANGE), ("ding2003", DING_RANGE)):
            assert row[name] == any(low <= t_half / start <= high
                                    for start in (t_c, t_c - latency)), (row["id"], name)


@pytest.mark.slow
def test_generator_makes_a_spec_for_every_reaching_model(reach_rows):
    """fits/make_table1_model_specs.py chooses, per row, Raikova's twitch, the reach table's
    shortest chain, two_component exactly where the cascade reaches the row with latency and the
    cooperative and Ding models where their cones do, and
    makes the same texts twice (deterministic), each with its own sampler budget; every row has
    at least one spec."""
    generator = _load(ROOT / "fits" / "make_table1_model_specs.py")
    first, second = generator.specs(), generator.specs()
    assert first == second
    assert all(f"\nmax_steps = {generator.MAX_STEPS}\n" in text for text in first.values())
    for row in reach_rows:
        expected = ({"raikova", row["chain"]}
                    | ({"two_component"} if row["cascade_latency"] else set())
                    | {name for name in ("cooperative", "ding2003") if row[name]})
        expected.discard("none")
        made = {name[len(f"table1_{row['id']}_"):-len(".toml")] for name in first
                if name.startswith(f"table1_{row['id']}_")}
        assert made == expected, row["id"]


@pytest.mark.slow
def test_fitted_table_is_current_and_every_row_reached():
    """The shipped table (validation/table1_models_results/table.md) is what
    validation/table1_models.py makes of the shipped fits, covers every spec once, and every row
    is reached by some model (ok, both predictive medians within one spread)."""
    import pandas as pd

    script = _load(ROOT / "validation" / "table1_models.py")
    fits = pd.read_csv(script.RESULTS / "fits.csv")
    text = script.table(fits)
    assert (script.RESULTS / "table.md").read_text(encoding="utf-8") == text + "\n"
    names = {f"table1_{row}" if model == "biomimetic" else f"table1_{row}_{model}"
             for row, model in zip(fits["row"], fits["model"])}
    specs = ({path.stem for path in (ROOT / "fits").glob("table1_*.toml")}
             | {path.stem for path in (ROOT / "fits" / "models").glob("table1_*.toml")})
    assert len(fits) == len(names) and names == specs
    for row, group in fits.groupby("row"):
        assert any(script.reached(fit) for _, fit in group.iterrows()), row


def test_reached_needs_ok_and_both_medians_within_a_spread():
    """A fit reaches its row only with status ok and both medians within one spread; the distance
    is the two z-scores in quadrature (3-4-5 by hand)."""
    script = _load(ROOT / "validation" / "table1_models.py")
    fit = {"status": "ok", "t_c_inside": True, "t_half_inside": True, "t_c": 10.0, "t_c_sd": 1.0,
           "t_c_median": 10.6, "t_half": 20.0, "t_half_sd": 2.0, "t_half_median": 18.4}
    assert script.reached(fit) and script.cell(fit) == "ok"
    assert script.distance(fit) == pytest.approx(1.0, rel=1e-12)
    assert not script.reached({**fit, "status": "check"})
    assert not script.reached({**fit, "t_half_inside": False})
    assert script.cell({**fit, "t_half_inside": False}) == "ok, off"


def test_a_row_no_model_reaches_names_each_reason():
    """The reason column: a failed check by name, an ok fit off by which time, an unreachable
    model by its ratio or Fuglevand's distance."""
    script = _load(ROOT / "validation" / "table1_models.py")
    reach = {"ratio": 0.75, "fuglevand_sd": 5.7}
    fit = {"model": "chain_6", "status": "check", "failed": "prior_predictive t_c",
           "t_c_inside": True, "t_half_inside": True}
    assert script._failure("chain", fit, reach) == "chain_6: check (prior_predictive t_c)"
    assert script._failure("raikova", {**fit, "model": "raikova", "status": "ok",
                                       "t_c_inside": False}, reach) == "raikova: ok but t_c off"
    assert script._failure("fuglevand", None, reach) == ("fuglevand 5.7 spreads off its ratio "
                                                         "1.678")
    assert "0.750 < 1.078" in script._failure("two_component", None, reach)
