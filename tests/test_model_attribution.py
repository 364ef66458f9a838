"""The model-attribution study's rule and set-up (``validation/model_attribution.py``).

References: comparison rows written by hand (the rule's answer worked out by hand from the rule's
statement), the cascade's closed form for the chain_3 truth, and the specs' parameter lists.
"""
from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def _study():
    spec = importlib.util.spec_from_file_location(
        "model_attribution", ROOT / "validation" / "model_attribution.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("model_attribution", module)
    spec.loader.exec_module(module)
    return module


study = _study()

#: Free parameters of each model in these rows (model parameters + baseline, noise sd, AR(1)).
N_PARAMETERS = {name: len(block) + 3 for name, block in study.PARAMETERS.items()}


def rows(*entries):
    """Comparison rows of one trace from (model, elpd_loo, elpd_diff_se); ranks and differences
    follow from the elpd values."""
    best = max(elpd for _, elpd, _ in entries)
    ordered = sorted(entries, key=lambda entry: -entry[1])
    return [{"fitted": model, "rank": rank, "elpd_loo": elpd, "elpd_diff": best - elpd,
             "elpd_diff_se": se, "n_parameters": N_PARAMETERS[model], "aic": -2.0 * elpd,
             "bic": -2.0 * elpd, "generator": "biomimetic", "seed": 1, "status": "ok"}
            for rank, (model, elpd, se) in enumerate(ordered, start=1)]


def test_a_nested_model_within_one_se_of_a_model_nesting_it_is_picked():
    # two_component first by 0.8; the cascade (nested in it) has diff 0.8 <= 1 x 1.2: cascade.
    group = rows(("two_component", 1000.8, 0.0), ("biomimetic", 1000.0, 1.2),
                 ("ding2003", 990.0, 4.0))
    assert study.attributed(group) == "biomimetic"


def test_a_nested_model_beyond_one_se_is_not_picked():
    # diff 3.0 > 1 x 1.2: the nesting model stays.
    group = rows(("two_component", 1003.0, 0.0), ("biomimetic", 1000.0, 1.2))
    assert study.attributed(group) == "two_component"
    # With a tolerance of 3 se the cascade is back (3.0 <= 3.6).
    assert study.attributed(group, tolerance_se=3.0) == "biomimetic"


def test_a_non_nested_model_never_wins_a_tie():
    # The cascade is within 0.1 of ding2003 but ding2003 does not nest it.
    group = rows(("ding2003", 1000.1, 0.0), ("biomimetic", 1000.0, 1.0))
    assert study.attributed(group) == "ding2003"


def test_the_simplest_model_within_the_tolerance_wins():
    # Both the cascade (0.5 <= 1.0) and Fuglevand (0.9 <= 1.0) are nested in cooperative and within
    # 1 se: Fuglevand has 5 free parameters, the cascade 7, cooperative 9.
    group = rows(("cooperative", 1001.0, 0.0), ("biomimetic", 1000.5, 1.0),
                 ("fuglevand", 1000.1, 1.0))
    assert study.attributed(group) == "fuglevand"
    assert study.attributed(group, tolerance_se=0.0) == "cooperative"


def test_the_table_counts_first_places_and_the_rule():
    first = rows(("two_component", 1000.8, 0.0), ("biomimetic", 1000.0, 1.2))
    second = rows(("biomimetic", 1002.0, 0.0), ("two_component", 1001.0, 0.5))
    for row in second:
        row["seed"] = 2
    table = study.tabulate(first + second, ["biomimetic"])
    # Seeds 2; first by LOO once (seed 2), by AIC and BIC once; the rule twice.
    # Within 1 se of the first: both times (0.8 <= 1.2; first).
    assert "| biomimetic | 2 | 1 | 1 | 1 | 2 | 2 |" in table
    # The runner-up's median difference: (0.8 + 1.0) / 2 and median se (1.2 + 0.5) / 2.
    assert "0.90 (0.85)" in table


def test_nested_models_have_fewer_parameters_than_the_models_nesting_them():
    for outer, inner in study.NESTS.items():
        for model in inner:
            assert len(study.PARAMETERS[model]) <= len(study.PARAMETERS[outer]), (outer, model)
            # Closed under nesting: what the inner model nests, the outer one nests too.
            assert study.NESTS[model] - {outer} <= inner | {model}, (outer, model)


@pytest.mark.slow
def test_the_chain_3_truth_is_the_cascade_truth():
    # chain_3 at the cascade's rates is the cascade's shape (so the study leaves chain_3 out).
    cascade, _ = study.clean_twitch("biomimetic")
    chain, _ = study.clean_twitch("chain_3")
    np.testing.assert_allclose(chain, cascade, rtol=0.0, atol=1e-12)
    # And the cascade's closed form by hand: (e^-k1t/((k2-k1)(k3-k1)) + ...) normalised.
    k1, k2, k3 = (study.TRUTHS["biomimetic"][name] for name in ("k1", "k2", "k3"))
    t = np.arange(0.0, study.PRE_MS + study.POST_MS, study.SAMPLE_MS) - study.PRE_MS
    tt = np.clip(t, 0.0, None)
    force = (np.exp(-k1 * tt) / ((k2 - k1) * (k3 - k1)) + np.exp(-k2 * tt) / ((k1 - k2) * (k3 - k2))
             + np.exp(-k3 * tt) / ((k1 - k3) * (k2 - k3)))
    np.testing.assert_allclose(cascade, force / force.max(), rtol=0.0, atol=1e-12)


@pytest.mark.slow
def test_every_study_spec_builds_with_the_declared_parameters(tmp_path):
    from twitchfit.fit.pipeline import build_problem
    from twitchfit.inputs.spec import load_spec

    trace = study.synthetic_trace("biomimetic", 1, tmp_path / "trace.csv")
    values = np.genfromtxt(trace, delimiter=",", names=True)
    assert values["time_ms"].size == 300 and values["stimulus"].sum() == 1
    for model in study.PARAMETERS:
        if model == "fuglevand_test":
            continue
        path = tmp_path / f"{model}.toml"
        path.write_text(study.spec_text(model, f"x_{model}", trace, 20, 100), encoding="utf-8")
        problem = build_problem(load_spec(path)).problem
        assert problem.model.name == model
        assert set(problem.varied_names) == set(study.PARAMETERS[model]) | {
            "baseline", "noise_sd", "noise_ar1"}, model


def test_a_failed_fit_is_never_picked():
    group = rows(("two_component", 1000.8, 0.0), ("ding2003", 990.0, 4.0))
    group.append({"fitted": "biomimetic", "rank": 99, "elpd_diff": float("inf"),
                  "elpd_diff_se": 0.0, "n_parameters": N_PARAMETERS["biomimetic"],
                  "aic": float("inf"), "bic": float("inf"), "generator": "biomimetic",
                  "seed": 1, "status": "failed"})
    assert study.attributed(group) == "two_component"
    assert "1 failed, 2 ok" in study.tabulate(group, ["biomimetic"])


def test_the_twitch_train_design_has_its_stimuli_on_the_grid():
    time_ms, stimulus = study.grid("twitch_train")
    assert time_ms.size == 650 and time_ms[-1] == 649.0
    # The first stimulus at 50 ms (PRE_MS), the train 300, 320, 340, 360 ms after it.
    np.testing.assert_array_equal(np.flatnonzero(stimulus), [50, 350, 370, 390, 410])
    time_ms, stimulus = study.grid("twitch")
    assert time_ms.size == 300 and np.flatnonzero(stimulus).tolist() == [50]


@pytest.mark.slow
def test_a_linear_truth_superposes_and_the_cooperative_one_does_not():
    # The cascade's train is the sum of its closed-form twitches (by hand) at 0, 300, ..., 360 ms,
    # with the factor that scales the single twitch to a peak of 1.0.
    train, factor = study.clean_twitch("biomimetic", "twitch_train")
    _, twitch_factor = study.clean_twitch("biomimetic")
    assert factor == twitch_factor
    k1, k2, k3 = (study.TRUTHS["biomimetic"][name] for name in ("k1", "k2", "k3"))
    t = np.arange(0.0, 650.0) - study.PRE_MS

    def cascade(time):
        tt = np.clip(time, 0.0, None)
        return np.where(time >= 0.0, np.exp(-k1 * tt) / ((k2 - k1) * (k3 - k1))
                        + np.exp(-k2 * tt) / ((k1 - k2) * (k3 - k2))
                        + np.exp(-k3 * tt) / ((k1 - k3) * (k2 - k3)), 0.0)

    peak = cascade(t).max()
    expected = sum(cascade(t - start) for start in (0.0, 300.0, 320.0, 340.0, 360.0)) / peak
    np.testing.assert_allclose(train, expected, rtol=0.0, atol=1e-12)
    # The cooperative truth's twitch is the one of the single-twitch design (same factor); it has
    # relaxed to below 1e-3 of its peak before the train, so the train's sum of twitches is the
    # record up to 300 ms shifted to each stimulus; the integrated train departs from that sum by
    # more than 50 times the noise's sd (0.01).
    train, _ = study.clean_twitch("cooperative", "twitch_train")
    twitch, _ = study.clean_twitch("cooperative")
    np.testing.assert_allclose(train[:300], twitch, rtol=0.0, atol=1e-12)
    assert abs(train[349]) < 1e-3
    single = np.concatenate([train[:350], np.zeros(300)])
    linear = sum(np.concatenate([np.zeros(int(start)), single[:650 - int(start)]])
                 for start in (0.0, 300.0, 320.0, 340.0, 360.0))
    assert np.abs(train - linear).max() > 0.5


@pytest.mark.slow
def test_a_tiny_fit_pair_of_the_train_design_runs_in_two_workers(tmp_path):
    from twitchfit.fit.pipeline import build_problem
    from twitchfit.inputs.spec import load_spec

    trace = study.synthetic_trace("fuglevand", 1, tmp_path / "trace.csv", "twitch_train")
    path = tmp_path / "spec.toml"
    path.write_text(study.spec_text("fuglevand", "x", trace, 8, 20, design="twitch_train"),
                    encoding="utf-8")
    assert tuple(load_spec(path).targets[0].stimuli) == (0.0, 300.0, 320.0, 340.0, 360.0)
    assert build_problem(load_spec(path)).problem.model.name == "fuglevand"
    out = tmp_path / "pair"
    study.run(["fuglevand", "raikova"], ["fuglevand"], [1], 12, 20, tmp_path, out,
              design="twitch_train", jobs=2)
    rows = study.read_rows(out.with_suffix(".csv"))
    assert sorted((int(row["seed"]), row["fitted"]) for row in rows) == [
        (1, "fuglevand"), (1, "raikova")]
    assert all(row["rank"] in (1.0, 2.0) and row["status"] != "failed" for row in rows)
