"""The checks that turn a fit's status ``ok`` into ``check`` (twitchfit.fit.predictive and
twitchfit.fit.plausibility): each check on small generated problems, the statuses of the shipped
specs, the summary round trip, the report and the database."""
from __future__ import annotations

import json
import shutil
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from spec_writers import features_spec, trace_spec
from twitchfit.fit.pipeline import build_problem, run_fit
from twitchfit.fit.plausibility import (
    BOUND_RELATIVE_TOLERANCE,
    bound_checks,
    record_checks,
    trace_residual_checks,
)
from twitchfit.fit.predictive import (
    POSTERIOR_Z_LIMIT,
    TAIL_PROBABILITY_LIMIT,
    posterior_predictive_checks,
    predictive_position,
    prior_predictive_checks,
)
from twitchfit.inputs.spec import load_spec
from twitchfit.model.vocabulary import STATUSES
from twitchfit.results.summary import CheckResult, Summary, read_summary

ROOT = Path(__file__).resolve().parents[1]
FITS = ROOT / "fits"
TRACE_CSV = ROOT / "data" / "synthetic_frog_tibialis_10C.csv"
#: The paper's parameters of the synthetic trace: k1, k2, k3, amplitude, noise_sd (spec order).
TRACE_TRUTH = np.array([0.1578, 0.0628, 0.0172, 0.01662, 0.01])


def _features_problem(tmp_path, t_c=36.2, t_half=58.4, spread=2.0):
    spec = load_spec(features_spec(tmp_path, "small", t_c, spread, t_half, spread))
    return spec, build_problem(spec).problem


def _least(problem, values):
    values = np.asarray(values, dtype=float)
    return SimpleNamespace(values=values, coordinates=problem.to_coordinates(values))


# -- the statistics ------------------------------------------------------------------------------

def test_status_order_puts_check_between_ok_and_failures():
    assert STATUSES == ("ok", "check", "not_converged", "infeasible")


def test_predictive_position_is_exact_for_a_point_mass():
    """Draws all at 0 with spread 1: the predictive is N(0, 1), tail probabilities are Gaussian."""
    position = predictive_position(np.zeros(50), 2.5758293035489, 1.0)
    assert position["tail_probability"] == pytest.approx(0.01, rel=1e-9)
    assert position["z"] == pytest.approx(2.5758293035489)
    assert position["n_draws"] == 50 and position["n_non_finite"] == 0


def test_predictive_position_leaves_out_non_finite_draws():
    position = predictive_position([0.0, np.inf, np.nan, 0.0], 0.0, 1.0)
    assert position["n_draws"] == 2 and position["n_non_finite"] == 2
    assert position["tail_probability"] == pytest.approx(1.0)
    empty = predictive_position([np.nan], 0.0, 1.0)
    assert empty["tail_probability"] is None and empty["z"] is None


# -- a. posterior predictive -----------------------------------------------------------------------

def test_posterior_predictive_check_passes_and_fails(tmp_path):
    _, problem = _features_problem(tmp_path, spread=2.0)
    rng = np.random.default_rng(1)
    good = SimpleNamespace(derived={"t_c": 36.2 + 0.5 * rng.standard_normal((100, 16)),
                                    "t_half": 58.4 + 0.5 * rng.standard_normal((100, 16))})
    checks = posterior_predictive_checks(problem, good)
    assert [c.subject for c in checks] == ["targets[0].t_c", "targets[0].t_half"]
    assert all(c.passed and c.name == "posterior_predictive" for c in checks)
    # The posterior misses t_c by 6 ms = about 2.9 predictive sds.
    missed = SimpleNamespace(derived={"t_c": good.derived["t_c"] - 6.0,
                                      "t_half": good.derived["t_half"]})
    t_c, t_half = posterior_predictive_checks(problem, missed)
    assert not t_c.passed and t_half.passed
    assert t_c.details["z"] > POSTERIOR_Z_LIMIT and t_c.value < TAIL_PROBABILITY_LIMIT
    assert t_c.threshold == TAIL_PROBABILITY_LIMIT
    assert "does not reproduce its own target" in t_c.sentence
    assert posterior_predictive_checks(problem, None) == []


# -- b. prior-data conflict ------------------------------------------------------------------------

def test_prior_predictive_check_finds_a_conflict(tmp_path):
    """The small specs' priors put the rates at the paper's frog twitch (t_c 36 ms): a 10 ms twitch
    is in conflict with them, the paper's is not."""
    spec, problem = _features_problem(tmp_path)
    assert all(c.passed for c in prior_predictive_checks(problem, spec.mcmc.seed))
    spec, fast = _features_problem(tmp_path, t_c=10.0, t_half=15.0)
    checks = prior_predictive_checks(fast, spec.mcmc.seed)
    assert [c.name for c in checks] == ["prior_predictive"] * 2
    assert not any(c.passed for c in checks)
    assert all("prior and the data disagree" in c.sentence for c in checks)


def test_prior_predictive_check_is_reproducible(tmp_path):
    spec, problem = _features_problem(tmp_path)
    first = prior_predictive_checks(problem, spec.mcmc.seed)
    assert first == prior_predictive_checks(problem, spec.mcmc.seed)
    assert first != prior_predictive_checks(problem, spec.mcmc.seed + 1)


def test_prior_predictive_check_of_an_empty_prior_fails(tmp_path, monkeypatch):
    from twitchfit.errors import SpecError
    from twitchfit.fit import predictive

    def empty(*args, **kwargs):
        raise SpecError("the prior restricted to them is (nearly) empty")

    spec, problem = _features_problem(tmp_path)
    monkeypatch.setattr(predictive, "draws_from_prior", empty)
    (check,) = prior_predictive_checks(problem, spec.mcmc.seed)
    assert not check.passed and check.subject == "parameters" and "empty" in check.sentence


# -- c. optimum on a bound -------------------------------------------------------------------------

def test_bound_check(tmp_path):
    _, problem = _features_problem(tmp_path)
    inside = bound_checks(problem, _least(problem, [0.1578, 0.0628, 0.0172]))
    assert [c.subject for c in inside] == list(problem.varied_names)
    assert all(c.passed for c in inside)
    upper = problem.varied[0].max
    on_bound = bound_checks(problem, _least(problem, [upper * (1 - 1e-9), 0.0628, 0.0172]))
    assert not on_bound[0].passed and all(c.passed for c in on_bound[1:])
    assert on_bound[0].value < BOUND_RELATIVE_TOLERANCE
    assert on_bound[0].details["side"] == "max" and "time_unit" in on_bound[0].sentence


# -- d. trace residuals ----------------------------------------------------------------------------

def test_trace_residual_check(tmp_path):
    fitted = build_problem(load_spec(trace_spec(tmp_path, "fitted_noise", TRACE_CSV,
                                                {"window": [0.0, 400.0]})))
    (check,) = trace_residual_checks(fitted, _least(fitted.problem, TRACE_TRUTH))
    assert check.passed and check.name == "trace_residuals" and "pre-stimulus" in check.sentence
    path = trace_spec(tmp_path, "stated_noise", TRACE_CSV, {"window": [0.0, 400.0],
                                                             "noise_sd": 0.002})
    text = path.read_text(encoding="utf-8")
    path.write_text(text.replace("[parameters.noise_sd]\nvalue = 0.02\nmin = 0.0001\nmax = 1.0\n",
                                 ""), encoding="utf-8")
    stated = build_problem(load_spec(path))
    (check,) = trace_residual_checks(stated, _least(stated.problem, TRACE_TRUTH[:4]))
    assert not check.passed and check.value > 4 and "stated noise_sd" in check.sentence


# -- e. record length and sampling interval --------------------------------------------------

def test_record_checks_catch_a_wrong_time_unit(tmp_path):
    right = build_problem(load_spec(trace_spec(tmp_path, "in_ms", TRACE_CSV)))
    assert [(c.name, c.passed) for c in record_checks(right)] == [
        ("record_length", True), ("sampling_interval", True)]
    wrong = build_problem(load_spec(trace_spec(tmp_path, "in_s", TRACE_CSV, {"time_unit": "s"})))
    length, interval = record_checks(wrong)
    assert not length.passed and not interval.passed
    assert length.value > 60000 and interval.value == pytest.approx(1000.0)
    assert "time_unit" in length.sentence and "time_unit" in interval.sentence


@pytest.mark.slow
def test_wrong_time_unit_ends_check(tmp_path):
    result = run_fit(trace_spec(tmp_path, "read_as_s", TRACE_CSV, {"time_unit": "s"},
                                max_steps=4000))
    failed = {c.name for c in result.checks if not c.passed}
    assert {"record_length", "sampling_interval"} <= failed
    assert result.status in ("check", "not_converged")


# -- statuses of whole fits ------------------------------------------------------------------------

@pytest.mark.slow
def test_prior_data_conflict_makes_the_status_check(tmp_path):
    result = run_fit(features_spec(tmp_path, "conflict", 10.0, 2.0, 15.0, 2.0, max_steps=20000))
    assert result.status == "check"
    failed = [c for c in result.checks if not c.passed]
    assert {c.name for c in failed} == {"prior_predictive"}
    summary = result.typed_summary
    assert summary.status == "check" and summary.failed_checks == tuple(failed)


@pytest.mark.slow
@pytest.mark.parametrize("name, status", [("frog_tibialis_10C", "ok"),
                                          ("frog_tibialis_10C_trace", "ok")])
def test_shipped_spec_statuses(name, status):
    result = run_fit(FITS / f"{name}.toml", progress=False)
    assert result.status == status, [c.sentence for c in result.checks if not c.passed]
    if status == "check":
        (failed,) = [c for c in result.checks if not c.passed]
        assert failed.name == "prior_predictive" and failed.subject == "targets[0].t_c"


# -- the summary, the report, the database ---------------------------------------------------------

CHECKS = (CheckResult("prior_predictive", "targets[0].t_c", False, 0.004, 0.01,
                      "targets[0].t_c: the prior and the data disagree", {"z": 3.1}),
          CheckResult("bound", "rate", True, 0.5, 1e-6, "rate: inside its bounds"))


@pytest.fixture(scope="module")
def frog_folder(tmp_path_factory):
    """A result folder of a quick fit (targets far outside the reachable cone: least squares
    only); the tests below edit its status and checks."""
    folder = tmp_path_factory.mktemp("checks_fit")
    result = run_fit(features_spec(folder, "quick", 50.0, 1.0, 30.0, 1.0))
    assert result.posterior is None
    return result.write(folder / "results")


def _with_checks(folder: Path, target: Path, status: str = "check") -> Path:
    shutil.copytree(folder, target)
    data = json.loads((target / "summary.json").read_text(encoding="utf-8"))
    data["status"] = status
    data["name"] = target.name
    data["checks"] = [entry.to_json() for entry in CHECKS]
    (target / "summary.json").write_text(json.dumps(data), encoding="utf-8")
    return target


def test_summary_round_trip_with_checks(frog_folder):
    summary = read_summary(frog_folder)
    assert summary.checks and all(isinstance(c, CheckResult) for c in summary.checks)
    with_checks = Summary.from_json({**summary.to_json(), "status": "check",
                                     "checks": [c.to_json() for c in CHECKS]})
    assert with_checks.checks == CHECKS and with_checks.failed_checks == CHECKS[:1]
    again = Summary.from_json(json.loads(json.dumps(with_checks.to_json())))
    assert again == with_checks


def test_summaries_without_checks_read_as_empty(frog_folder):
    data = read_summary(frog_folder).to_json()
    del data["checks"]
    assert Summary.from_json(data).checks == ()
    format_1 = {**data, "format_version": 1}
    assert Summary.from_json(format_1).checks == ()


def test_ill_typed_check_is_refused(frog_folder):
    from twitchfit.errors import DataError

    data = read_summary(frog_folder).to_json()
    data["checks"] = [{**CHECKS[0].to_json(), "passed": "no"}]
    with pytest.raises(DataError, match=r"checks\[0\]\.passed"):
        Summary.from_json(data)


def test_report_shows_failed_checks_first(frog_folder, tmp_path):
    from twitchfit.results.report import render_report

    folder = _with_checks(frog_folder, tmp_path / "checked")
    page = render_report(folder)
    assert 'badge-check' in page
    first_check = page.index('id="checks"')
    assert first_check < page.index("<h2>Warnings")
    assert page.index("targets[0].t_c: the prior and the data disagree") < page.index(
        "rate: inside its bounds")
    assert page.index('id="warnings"') < first_check < page.index('id="fitted"')


def test_index_highlights_check(frog_folder, tmp_path):
    from twitchfit.results.report.index import render_index

    root = tmp_path / "results"
    _with_checks(frog_folder, root / "checked")
    page = render_index(root)
    assert 'class="status-check"' in page and "failed: prior_predictive targets[0].t_c" in page


def test_database_stores_and_filters_check(frog_folder, tmp_path):
    from twitchfit.results import database as db

    root = tmp_path / "results"
    _with_checks(frog_folder, root / "checked")
    shutil.copytree(frog_folder, root / frog_folder.name)
    url = tmp_path / "params.sqlite"
    db.export_results([root / "checked", root / frog_folder.name], url)
    listed = db.list_fits(url, status="check")
    assert list(listed["name"]) == ["checked"]
    assert set(db.list_fits(url)["status"]) == {"check", read_summary(frog_folder).status}
    assert set(db.parameters_table(url, status="check")["name"]) == {"checked"}


def test_calibration_counts_failed_checks_per_replicate():
    from twitchfit.cli.validate import _checks_text
    from twitchfit.fit.calibration import Replicate, _counts

    def replicate(index, status, failed):
        return Replicate(index, {}, status, None, 0, False, None, {}, 0.0, failed_checks=failed)

    replicates = [replicate(0, "ok", []), replicate(1, "check", ["bound rate"]),
                  replicate(2, "not_converged", ["prior_predictive targets[0].t_c",
                                                 "prior_predictive targets[0].t_half"]),
                  replicate(3, "ok", [])]
    counts = _counts(replicates)
    assert counts["checks"] == {"n_with_failed_check": 2, "fraction_with_failed_check": 0.5,
                                "fraction_check": 0.25,
                                "replicates_failing": {"bound": 1, "prior_predictive": 1}}
    assert replicates[2].summary()["failed_checks"][0] == "prior_predictive targets[0].t_c"
    assert "2 of 4 replicates failed a check (50.0 %; status check 25.0 %)" in _checks_text(counts)
