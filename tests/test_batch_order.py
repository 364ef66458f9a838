"""Tests of the batch's bookkeeping around the fits (twitchfit.fit.batch): every spec loaded once,
the longest fits started first, the results in the order given; and the default ``--jobs`` of
``report --index``. No fit runs here (``fit_one`` is replaced where a batch is started)."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

import twitchfit.cli.results
import twitchfit.fit.batch
import twitchfit.inputs.spec
from twitchfit.cli import main
from twitchfit.errors import DataError
from twitchfit.fit.batch import (
    TRACE_TARGET_COST,
    BatchItem,
    estimated_cost,
    longest_first,
    read_specs,
    run_batch,
)

FITS = Path(__file__).resolve().parents[1] / "fits"
#: The shipped specs that fit traces, and those that fit twitch times (a cheaper likelihood).
TRACE_SPECS = ("frog_tibialis_10C_trace", "frog_tibialis_10C_trace_ar1", "frog_tibialis_pooled",
               "synthetic_tetanus_cooperative")
FEATURE_SPECS = ("frog_tibialis_10C", "frog_anterior_tibialis_temperature",
                 "table1_cat_soleus_37c_hatcher1985", "table1_rat_edl_27c_posterino2000")


@pytest.fixture(scope="module")
def shipped():
    paths = [str(FITS / f"{name}.toml") for name in FEATURE_SPECS + TRACE_SPECS]
    specs, failures = read_specs(paths)
    assert failures == []
    return paths, specs


def test_estimated_cost_by_hand(shipped):
    """Varied parameters times targets, a trace counting TRACE_TARGET_COST features targets."""
    paths, specs = shipped
    pooled = specs[str(FITS / "frog_tibialis_pooled.toml")]
    assert len(pooled.trace_targets) == 4
    assert estimated_cost(pooled) == pooled.n_varied * 4 * TRACE_TARGET_COST
    soleus = specs[str(FITS / "table1_cat_soleus_37c_hatcher1985.toml")]
    assert estimated_cost(soleus) == soleus.n_varied * len(soleus.targets)
    temperature = specs[str(FITS / "frog_anterior_tibialis_temperature.toml")]
    assert len(temperature.targets) == 3 and not temperature.trace_targets
    assert estimated_cost(temperature) == temperature.n_varied * 3


def test_longest_first_starts_the_trace_fits(shipped):
    """The four fits to traces (the tetanus among them) start before every fit to twitch times;
    equal estimates keep the order given."""
    paths, specs = shipped
    todo = list(enumerate(paths))
    ordered = [Path(path).stem for _, path in longest_first(todo, specs)]
    assert set(ordered[:4]) == set(TRACE_SPECS)
    costs = [estimated_cost(specs[path]) for _, path in longest_first(todo, specs)]
    assert costs == sorted(costs, reverse=True)
    ties = [(position, path) for position, path in longest_first(todo, specs)
            if estimated_cost(specs[path]) == costs[-1]]
    assert [position for position, _ in ties] == sorted(position for position, _ in ties)
    # a spec that was not loaded (it fails when fitted) goes last
    assert longest_first([(0, "missing.toml"), *todo[1:2]], specs)[-1] == (0, "missing.toml")


def _fake_fit(started):
    def fit_one(spec_path, out_dir, progress=False, resume=False, report=False):
        started.append(Path(spec_path).stem)
        return BatchItem(str(spec_path), Path(spec_path).stem, "ok", None, None, False, 0.0)
    return fit_one


def _counting_load_spec(monkeypatch):
    calls = []
    original = twitchfit.inputs.spec.load_spec

    def load_spec(path):
        calls.append(Path(path).stem)
        return original(path)

    monkeypatch.setattr(twitchfit.inputs.spec, "load_spec", load_spec)
    return calls


def test_run_batch_reuses_the_loaded_specs(shipped, monkeypatch, tmp_path):
    """``twitchfit fit`` loads every spec once to check it; the batch reuses those specs for the
    names and the order, and returns the items in the order given."""
    paths, specs = shipped
    started = []
    monkeypatch.setattr(twitchfit.fit.batch, "fit_one", _fake_fit(started))
    calls = _counting_load_spec(monkeypatch)
    items = run_batch(paths, tmp_path, jobs=1, progress=False, specs=specs)
    assert calls == []
    assert [item.spec_path for item in items] == [str(Path(path).resolve()) for path in paths]
    assert started == [Path(path).stem for path in paths]  # one worker: in the order given
    run_batch(paths, tmp_path, jobs=1, progress=False)  # without them: each loaded once
    assert sorted(calls) == sorted(Path(path).stem for path in paths)


def test_cli_fit_loads_each_spec_once(shipped, monkeypatch, tmp_path):
    paths, _ = shipped
    monkeypatch.setattr(twitchfit.fit.batch, "fit_one", _fake_fit([]))
    calls = _counting_load_spec(monkeypatch)
    assert main(["fit", *paths[:2], "--out", str(tmp_path / "out"), "--json"]) == 0
    assert sorted(calls) == sorted(Path(path).stem for path in paths[:2])


def test_report_index_jobs_default_to_the_cores(monkeypatch, tmp_path):
    """Without ``--jobs``, ``report --index`` draws with one worker per usable core."""
    import twitchfit.results.report

    seen = {}

    def write_reports_and_index(results_dir, javascript, jobs=1):
        seen["jobs"] = jobs
        raise DataError("stop here", field="RESULTS_DIR", value=None)

    monkeypatch.setattr(twitchfit.results.report, "write_reports_and_index",
                        write_reports_and_index)
    assert main(["report", "--index", str(tmp_path)]) == 2
    assert seen["jobs"] == len(os.sched_getaffinity(0))
    assert twitchfit.cli.results.default_report_jobs() == len(os.sched_getaffinity(0))
    assert main(["report", "--index", str(tmp_path), "--jobs", "3"]) == 2
    assert seen["jobs"] == 3
