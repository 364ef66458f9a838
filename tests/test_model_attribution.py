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
