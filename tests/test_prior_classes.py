"""The prior classes of the Table 1 specs (data/table1_prior_classes.csv): schema, class of every
row, rate medians against hand-derived values, weak informativeness (the class's literature range
of contraction times inside the central 95 % of the prior predictive, from an independent numpy
simulation), and the Table 1 specs: every row the model reaches (with its latency allowance) passes
the pipeline's prior predictive check, the others stay infeasible, and a fit ends ``ok`` with
its posterior predictive medians within one target spread."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.stats import truncnorm

from twitchfit.errors import DataError
from twitchfit.fit.pipeline import _check_feasibility, build_problem, run_fit
from twitchfit.fit.predictive import (
    TAIL_PROBABILITY_LIMIT,
    predictive_quantiles,
    prior_predictive_checks,
)
from twitchfit.inputs.literature import load_literature
from twitchfit.inputs.prior_classes import (
    class_for_row,
    load_prior_classes,
    onset_upper_bound,
    prior_classes_resource,
)
from twitchfit.inputs.spec import load_spec
from twitchfit.model.features import twitch_features

ROOT = Path(__file__).resolve().parents[1]
FITS = ROOT / "fits"
CSV_TEXT = prior_classes_resource().read_text(encoding="utf-8")

#: The class of every Table 1 row, assigned by hand from the row's species, temperature, in vivo
#: flag and fibre type.
EXPECTED_CLASS = {
    "cat_anterior_tibialis_37c_ruch1965": "mammal_fast_35_38c",
    "frog_anterior_tibialis_rana_esculenta_4p5c_cecchi1984": "amphibian_0_10c",
    "frog_anterior_tibialis_rana_temporaria_2_4c_sun1996": "amphibian_0_10c",
    "frog_anterior_tibialis_20c_cannell1984": "amphibian_15_25c",
    "frog_anterior_tibialis_rana_temporaria_5_6c_haugen1987": "amphibian_0_10c",
    "human_first_dorsal_interosseus_37c_milnerbrown1973": "human_in_vivo_35_38c",
    "rat_edl_27c_posterino2000": "mammal_fast_25_30c",
    "human_extraocular_37c_marieb1989": "human_in_vivo_35_38c",
    "cat_flexor_digitorum_longus_37c_hatcher1985": "mammal_fast_35_38c",
    "human_gastrocnemius_37c_marieb1989": "human_in_vivo_35_38c",
    "cat_peroneus_longus_slow_37_38c_kernell1983": "mammal_slow_35_38c",  # "Slow ^c", no fractions
    "cat_peroneus_longus_ff_37_38c_kernell1983": "mammal_fast_35_38c",
    "cat_peroneus_longus_fr_37_38c_kernell1983": "mammal_fast_35_38c",
    "cat_peroneus_longus_37_38c_kernell1987": "mammal_fast_35_38c",  # 94 % fast, "17% Slow" text
    "frog_sartorius_0c_carlson1974": "amphibian_0_10c",
    "frog_sartorius_0c_mcmahon1984": "amphibian_0_10c",
    "cat_soleus_37c_hatcher1985": "mammal_slow_35_38c",
    "human_soleus_37c_marieb1989": "human_in_vivo_35_38c",
}

#: Rows outside the model's reach even with their latency allowance: the latency each needs
#: (README: t_c - t_half / 1.07796) exceeds the class's onset maximum (6 ms for mammals and frogs
#: at 20 °C, 17 ms for frogs at 0-10 °C) or a third of the row's t_c.
UNREACHABLE = {
    "cat_flexor_digitorum_longus_37c_hatcher1985",  # 9.7 ms > 6
    "cat_peroneus_longus_37_38c_kernell1987",  # 7.2 ms > 6
    "frog_anterior_tibialis_20c_cannell1984",  # 7.3 ms > 6
    "frog_sartorius_0c_carlson1974",  # 38 ms > 17
    "human_extraocular_37c_marieb1989",  # 1.5 ms > 3.8 / 3 = 1.27
    "human_first_dorsal_interosseus_37c_milnerbrown1973",  # 22 ms > 6
    "human_soleus_37c_marieb1989",  # 9.4 ms > 6
}
ROW_IDS = list(EXPECTED_CLASS)


@pytest.fixture(scope="module")
def classes():
    return {item.name: item for item in load_prior_classes()}


def test_shipped_classes(classes):
    assert sorted(classes) == sorted(set(EXPECTED_CLASS.values()))
    for item in classes.values():
        assert item.sources and item.reasoning
        assert item.t_c_low_ms < item.typical_t_c_ms < item.t_c_high_ms
        assert 0.0 <= item.onset_mu_ms <= item.onset_max_ms
    fast = classes["mammal_fast_35_38c"]
    # Hand-derived: sqrt(7 * 84) = 24.2487 ms, less the latency's mean 3 ms.
    assert fast.typical_t_c_ms == pytest.approx(24.2487, abs=1e-4)
    assert fast.typical_cascade_t_c_ms == pytest.approx(21.2487, abs=1e-4)


def test_every_table1_row_has_its_class(classes):
    table = load_literature()
    assert sorted(table["id"]) == sorted(EXPECTED_CLASS)
    for _, row in table.iterrows():
        assert class_for_row(row).name == EXPECTED_CLASS[row["id"]], row["id"]


def test_a_row_without_a_class_is_refused():
    row = load_literature().iloc[0].copy()
    row["species"] = "Dog"
    with pytest.raises(DataError, match="exactly one prior class; matching: none") as caught:
        class_for_row(row)
    assert caught.value.value == row["id"]


def test_onset_cap():
    item = load_prior_classes()[0]
    assert onset_upper_bound(item, 300.0) == item.onset_max_ms
    assert onset_upper_bound(item, 3.0) == pytest.approx(1.0, rel=1e-15)


def _edited(tmp_path, old, new):
    assert old in CSV_TEXT
    path = tmp_path / "classes.csv"
    path.write_text(CSV_TEXT.replace(old, new, 1), encoding="utf-8")
    return path


@pytest.mark.parametrize("old, new, field, value", [
    ("amphibian_0_10c,", "amphibian_15_25c,", "class (line 3", "amphibian_15_25c"),
    ("frog,any,false,0,10", "frog,medium,false,0,10", "fibre (line 2", "medium"),
    ("frog,any,false,0,10", "frog,any,yes,0,10", "in_vivo (line 2", "yes"),
    ("frog,any,false,0,10,36.4,105.6", "frog,any,false,0,10,106,105.6", "t_c_low_ms (line 2",
     "106"),
    ("36.4,105.6,1.0,8.5", "36.4,105.6,1.0,18.5", "onset_mu_ms (line 2", "18.5"),
    ("36.4,105.6,1.0,", "36.4,105.6,-1,", "rate_sigma (line 2", "-1"),
    ("36.4,105.6,1.0,", "36.4,105.6,wide,", "rate_sigma (line 2", "wide"),
    ("class,description", "klass,description", "class", None),
])
def test_bad_class_table_names_file_field_and_value(tmp_path, old, new, field, value):
    path = _edited(tmp_path, old, new)
    with pytest.raises(DataError) as caught:
        load_prior_classes(path)
    assert caught.value.file == str(path)
    assert caught.value.field.startswith(field)
    assert caught.value.value == value
    assert "\n" not in caught.value.one_line()


def _spec(row_id):
    return load_spec(FITS / f"table1_{row_id}.toml")


def test_rate_medians_are_the_papers_shape_at_the_typical_contraction_time(classes):
    """The cat soleus spec's medians: the paper's rates times 36.4290 / (sqrt(90 * 157) - 3) =
    36.4290 / 115.8701 (hand-derived); at them the cascade's exact t_c is that typical time and
    t_half / t_c is the paper's 58.0869 / 36.4290."""
    spec = _spec("cat_soleus_37c_hatcher1985")
    medians = {name: spec.parameters[name].prior.summary()["median"] for name in ("k1", "k2", "k3")}
    factor = 36.4290 / 115.8701
    for name, paper in (("k1", 0.1578), ("k2", 0.0628), ("k3", 0.0172)):
        assert medians[name] == pytest.approx(paper * factor, rel=2e-5)
        assert spec.parameters[name].prior.summary()["sigma"] == 1.2
    features = twitch_features(**medians)
    assert features.t_c == pytest.approx(115.8701, rel=2e-5)
    assert features.t_half / features.t_c == pytest.approx(58.0869 / 36.4290, rel=1e-5)
    onset = spec.parameters["onset"]
    assert (onset.min, onset.max) == (0.0, 6.0)
    prior = onset.prior.summary()
    assert [prior[key] for key in ("dist", "mu", "sigma", "lower", "upper")] == [
        "truncnormal", 3.0, 1.0, 0.0, 6.0]


@pytest.mark.parametrize("name", sorted(set(EXPECTED_CLASS.values())))
def test_class_range_lies_inside_the_prior_predictive(classes, name):
    """Weakly informative: a twitch at either end of the class's literature range of t_c (with the
    latency cap such a twitch gets) lies inside the central 95 % of the prior predictive t_c.
    Independent of the pipeline: numpy draws of the ordered log-normal rates and the truncated
    normal latency, 20000 draws (Monte Carlo sd of a 3 % tail about 0.0012), seed 7."""
    item = classes[name]
    rng = np.random.default_rng(7)
    row = next(r for r, c in EXPECTED_CLASS.items() if c == name)
    spec = _spec(row)
    medians = np.array([spec.parameters[k].prior.summary()["median"] for k in ("k1", "k2", "k3")])
    rates = medians * np.exp(item.rate_sigma * rng.standard_normal((80000, 3)))
    keep = ((rates[:, 0] >= rates[:, 1]) & (rates[:, 1] >= rates[:, 2]) & (rates <= 50.0).all(1)
            & (rates >= 1e-4).all(1))
    rates = rates[keep][:20000]
    assert rates.shape[0] == 20000
    cascade = np.asarray(twitch_features(k1=rates[:, 0], k2=rates[:, 1], k3=rates[:, 2]).t_c)
    tails = []
    for end in (item.t_c_low_ms, item.t_c_high_ms):
        cap = onset_upper_bound(item, end)
        low, high = -item.onset_mu_ms / item.onset_sigma_ms, (cap - item.onset_mu_ms) / \
            item.onset_sigma_ms
        onset = truncnorm.rvs(low, high, loc=item.onset_mu_ms, scale=item.onset_sigma_ms,
                              size=cascade.size, random_state=rng)
        tails.append(np.mean(cascade + onset <= end))
    assert tails[0] >= 0.025 and 1.0 - tails[1] >= 0.025, tails


@pytest.mark.parametrize("row_id", ROW_IDS)
def test_reachable_rows_pass_the_prior_predictive_check(row_id):
    """Every row the model reaches with its latency allowance has t_c and t_half inside the prior
    predictive (the pipeline's own check, its seed and 4000 draws); the others are infeasible,
    not hidden by the priors."""
    spec = _spec(row_id)
    problem = build_problem(spec).problem
    (reach,) = _check_feasibility(problem)
    assert reach["feasible"] is (row_id not in UNREACHABLE)
    if row_id in UNREACHABLE:
        return
    checks = prior_predictive_checks(problem, spec.mcmc.seed)
    assert [c.subject for c in checks] == ["targets[0].t_c", "targets[0].t_half"]
    for check in checks:
        assert check.passed and check.value > TAIL_PROBABILITY_LIMIT, check.sentence


def test_predictive_quantiles_of_a_single_draw_are_the_normal_quantiles():
    """One draw q: the predictive is N(q, s^2), whose 5 % quantile is q - 1.644854 s."""
    quantiles = predictive_quantiles([10.0], 2.0, (0.05, 0.5, 0.95))
    assert quantiles == pytest.approx([10.0 - 2.0 * 1.6448536, 10.0, 10.0 + 2.0 * 1.6448536],
                                      abs=1e-6)
    assert np.isnan(predictive_quantiles([np.nan], 1.0, (0.5,))[0])


@pytest.mark.slow
def test_a_row_reached_only_with_latency_fits_ok_inside_its_spreads():
    """Human gastrocnemius (Table 1: 12.66 and 10.76 ms), which the cascade reaches only with 2.7
    ms of latency, in the widest class (about 14 s): status ok, every check passed, the posterior
    predictive median of t_c and t_half within one target spread of the target, and the target
    inside the predictive 90 % interval. (Every row: validation/table1_fits.py.)"""
    result = run_fit(FITS / "table1_human_gastrocnemius_37c_marieb1989.toml", progress=False)
    assert result.status == "ok", [c.sentence for c in result.checks if not c.passed]
    (target,) = result.spec.targets
    for quantity in ("t_c", "t_half"):
        value, spread = getattr(target, quantity), getattr(target, f"{quantity}_sd")
        low, median, high = predictive_quantiles(result.posterior.derived[quantity], spread)
        assert abs(median - value) <= spread, (quantity, median)
        assert low < value < high, (quantity, low, high)


def test_class_table_is_shipped_and_documented():
    readme = (ROOT / "data" / "README.md").read_text(encoding="utf-8")
    assert "## table1_prior_classes.csv" in readme
    header = CSV_TEXT.splitlines()[0].split(",")
    for column in header:
        assert f"`{column}`" in readme, column
