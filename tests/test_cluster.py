"""Tasks on a Dask cluster (twitchfit.fit.cluster) through the same path as ``--jobs``:
:func:`twitchfit.fit.workers.run_all` (calibration studies) returns what it returns in this
process, in the order of its arguments; an unreachable scheduler is one line naming the option."""
from __future__ import annotations

import math

import pytest

import twitchfit.fit.cluster
from spec_writers import features_spec
from twitchfit.cli import main
from twitchfit.fit.workers import run_all

#: Starting a cluster of worker processes takes seconds.
pytestmark = pytest.mark.slow


def test_run_all_on_a_cluster_equals_run_all_here():
    distributed = pytest.importorskip("distributed")
    arguments = [(float(base), 0.5 + index) for index, base in enumerate(range(2, 14))]
    here = run_all(math.pow, arguments, jobs=1, progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=":0") as cluster:
        there = run_all(math.pow, arguments, progress=False,
                        dask_scheduler=cluster.scheduler_address)
    assert there == here == [math.pow(*pair) for pair in arguments]


def test_validate_unreachable_scheduler_is_one_line(tmp_path, capsys, monkeypatch):
    pytest.importorskip("distributed")
    monkeypatch.setattr(twitchfit.fit.cluster, "DASK_CONNECT_TIMEOUT_S", 1.0)
    spec = features_spec(tmp_path, "sbc_unreachable", 36.2, 0.5, 58.4, 0.5, max_steps=500)
    status = main(["validate", "sbc", str(spec), "--n", "2", "--out", str(tmp_path / "sbc"),
                   "--no-progress", "--dask-scheduler", "tcp://127.0.0.1:9"])
    error = capsys.readouterr().err
    assert status == 2
    assert error.count("\n") == 1 and "--dask-scheduler" in error and "Traceback" not in error
    assert not (tmp_path / "sbc").exists()
