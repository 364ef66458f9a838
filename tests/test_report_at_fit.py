"""Reports written with the fit (``twitchfit fit``, unless ``--no-report``) and drawn in worker
processes (``report --index --jobs``): the same bytes as ``twitchfit report`` writes afterwards, one
by one.

The reference is :func:`write_report_if_stale` on a copy of the result folder without its report,
in this process: the report ``fit --report`` left in the folder must equal it byte for byte
(digest line included), and ``report --index --jobs 2`` must write the same reports and index as
``--jobs 1``.
"""
from __future__ import annotations

import shutil

import pytest

from spec_writers import features_spec
from twitchfit.cli.main import main
from twitchfit.results.report import write_reports_and_index
from twitchfit.results.report.document import (
    REPORT_FILE,
    report_is_current,
    write_report_if_stale,
)


@pytest.fixture(scope="module")
def fitted_with_report(tmp_path_factory):
    """Two small times-only fits written by ``twitchfit fit --report`` (one infeasible)."""
    work = tmp_path_factory.mktemp("fit_report")
    specs = [features_spec(work, "small", 40.0, 2.0, 50.0, 2.5, max_steps=500, n_starts=2),
             features_spec(work, "infeasible", 40.0, 2.0, 20.0, 1.0, max_steps=500,
                           n_starts=2)]
    results = work / "results"
    assert main(["fit", *map(str, specs), "--out", str(results), "--report",
                 "--no-progress"]) in (0, 1)
    return results


def _report_bytes(results):
    return {folder.name: (folder / REPORT_FILE).read_bytes()
            for folder in sorted(results.iterdir()) if (folder / REPORT_FILE).exists()}


@pytest.mark.slow
def test_fit_report_equals_a_later_report(fitted_with_report, tmp_path):
    results = fitted_with_report
    written = _report_bytes(results)
    assert sorted(written) == ["infeasible", "small"]
    for name, data in written.items():
        assert report_is_current(results / name)
        copy = tmp_path / name
        shutil.copytree(results / name, copy)
        (copy / REPORT_FILE).unlink()
        path, drawn = write_report_if_stale(copy)
        assert drawn and path.read_bytes() == data
    # report --index finds them current and draws none
    assert write_reports_and_index(results).reports == ()


@pytest.mark.slow
def test_index_jobs_writes_what_one_process_writes(fitted_with_report, tmp_path):
    one, two = tmp_path / "one" / "results", tmp_path / "two" / "results"
    for copy in (one, two):
        # the infeasible fit (no posterior: the cheaper report) twice, and a broken folder
        for name in ("infeasible", "infeasible_copy", "broken"):
            shutil.copytree(fitted_with_report / "infeasible", copy / name)
            (copy / name / REPORT_FILE).unlink()
        (copy / "broken" / "summary.json").write_text("{not json", encoding="utf-8")
    serial = write_reports_and_index(one, jobs=1)
    parallel = write_reports_and_index(two, jobs=2)  # three reports to draw: two workers
    assert [path.parent.name for path in parallel.reports] == ["infeasible", "infeasible_copy"]
    assert [folder.name for folder, _ in parallel.failures] == ["broken"]
    assert ([why for _, why in parallel.failures]
            == [why.replace(str(one), str(two)) for _, why in serial.failures])
    assert _report_bytes(one) == _report_bytes(two)
    # the broken folder's row names its path
    assert ((one / "index.html").read_text(encoding="utf-8").replace(str(one), str(two))
            == (two / "index.html").read_text(encoding="utf-8"))


def test_report_jobs_needs_index(tmp_path, capsys):
    assert main(["report", str(tmp_path), "--jobs", "2"]) == 2
    assert "--jobs" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.parametrize("options, written", [((), True), (("--report",), True),
                                              (("--no-report",), False)])
def test_fit_writes_the_report_unless_told_not_to(tmp_path, options, written):
    spec = features_spec(tmp_path, "small", 40.0, 2.0, 50.0, 2.5, max_steps=500, n_starts=2)
    results = tmp_path / "results"
    assert main(["fit", str(spec), "--out", str(results), "--no-progress", *options]) in (0, 1)
    assert (results / "small" / REPORT_FILE).exists() is written
