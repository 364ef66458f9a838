"""Tests of batch fitting (twitchfit.fit.batch): in this process, in local worker processes and on
Dask.

Small features specs (16 walkers, 1000 steps) keep each fit to about a second. Seeds come from the
specs, so a batch gives the same numbers however it ran; the reference for the parallel and Dask
runs is the serial run.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

import twitchfit.fit.batch
from spec_writers import features_spec
from twitchfit.cli import main
from twitchfit.fit.batch import BatchItem, fit_one, run_batch
from twitchfit.results.folder import read_summary_json as read_summary

#: Every test here runs fits or subprocesses (minutes in all): ``-m "not slow"`` skips them.
pytestmark = pytest.mark.slow


def _reject_constant(name):
    raise ValueError(f"not plain JSON: {name}")


def small_spec(folder: Path, name: str, t_c: float, t_half: float, spread: float = 0.5,
               max_steps: int = 1000, extra: str = "") -> Path:
    """A features spec varying k1, k2, k3 (log-normal priors on k1 and k2, log-uniform on k3)."""
    return features_spec(folder, name, t_c, spread, t_half, spread, max_steps=max_steps, n_starts=3,
                         extra=extra)


def _numbers(item: BatchItem) -> dict:
    """The summary of a finished item (it holds no timings; folder names in it are relative)."""
    assert item.status != "failed", item.error
    return read_summary(item.result_dir)


@pytest.fixture(scope="module")
def specs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("batch_specs")
    return [small_spec(folder, "batch_frog", 36.2, 58.4),
            small_spec(folder, "batch_soleus", 73.4, 84.2, spread=5.0)]


@pytest.fixture(scope="module")
def serial(specs, tmp_path_factory):
    return run_batch(specs, tmp_path_factory.mktemp("serial"), jobs=1, progress=False)


def test_serial_batch_writes_every_folder(serial, specs):
    assert [item.spec_path for item in serial] == [str(p) for p in specs]
    assert [item.name for item in serial] == ["batch_frog", "batch_soleus"]
    for item in serial:
        assert item.status in ("ok", "not_converged")
        assert item.error is None and item.input_error is False
        assert Path(item.result_dir, "summary.json").is_file()
        json.dumps(item.summary(), allow_nan=False)


def test_parallel_batch_gives_identical_numbers(serial, specs, tmp_path):
    parallel = run_batch(specs, tmp_path, jobs=2, progress=False)
    assert [item.spec_path for item in parallel] == [item.spec_path for item in serial]
    assert [item.status for item in parallel] == [item.status for item in serial]
    for a, b in zip(serial, parallel):
        assert _numbers(a) == _numbers(b)


def test_invalid_spec_among_valid_ones(specs, tmp_path):
    """One spec with a bad value: the others finish, the failure is one line naming file and key."""
    bad = tmp_path / "bad.toml"
    bad.write_text(specs[0].read_text(encoding="utf-8").replace("nwalkers = 16", "nwalkers = 15")
                   .replace('name = "batch_frog"', 'name = "batch_bad"'), encoding="utf-8")
    valid = small_spec(tmp_path, "batch_valid", 36.2, 58.4, max_steps=500)
    items = run_batch([valid, bad], tmp_path / "out", jobs=1, progress=False)
    good, failed = items
    assert good.status in ("ok", "not_converged")
    assert Path(good.result_dir, "summary.json").is_file()
    assert failed.status == "failed"
    assert failed.input_error is True
    assert failed.result_dir is None
    assert "\n" not in failed.error
    assert str(bad) in failed.error and "mcmc.nwalkers" in failed.error and "15" in failed.error
    assert not (tmp_path / "out" / "batch_bad").exists()


def test_cli_broken_spec_stops_the_batch_before_any_fit(capsys, tmp_path):
    """Issue 16: every spec is checked before the first fit starts, so a broken one fails the
    command (exit 2, a line per problem) and the valid one is not fitted."""
    valid = small_spec(tmp_path, "cli_valid", 36.2, 58.4, max_steps=500)
    broken = tmp_path / "broken.toml"
    broken.write_text('name = "broken"\ntitle = "x"\nmodel = "biomimetic"\n[[targets]]\n', "utf-8")
    status = main(["fit", str(valid), str(broken), "--out", str(tmp_path / "out"), "--no-progress"])
    captured = capsys.readouterr()
    assert status == 2
    assert captured.out == ""
    lines = captured.err.strip().splitlines()
    # both of its problems, one line each (all errors at once)
    assert [line.split(": ")[3] for line in lines] == ["targets[0].kind", "parameters"]
    assert all(line.startswith(f"twitchfit: error: {broken}: ") for line in lines)
    assert "Traceback" not in captured.err
    assert not (tmp_path / "out" / "cli_valid").exists()


def test_cli_json_outcomes(capsys, tmp_path):
    broken = tmp_path / "broken.toml"
    broken.write_text("this is not TOML = = =\n", encoding="utf-8")
    status = main(["fit", str(broken), "--out", str(tmp_path / "out"), "--no-progress", "--json"])
    captured = capsys.readouterr()
    assert status == 2
    (outcome,) = json.loads(captured.out, parse_constant=_reject_constant)
    assert outcome["status"] == "failed" and outcome["input_error"] is True
    assert "TOML" in outcome["error"]


def _fit_one_or_die(spec_path, *arguments, **options):
    """:func:`fit_one`, except that the process fitting a spec whose file name says ``dies`` is
    killed (SIGKILL, as the out-of-memory killer does)."""
    if "dies" in Path(spec_path).name:
        os.kill(os.getpid(), signal.SIGKILL)
    return fit_one(spec_path, *arguments, **options)


def test_a_dying_worker_fails_its_own_fit_only(serial, specs, tmp_path, monkeypatch, capsys):
    """Issue 15 item 5: a killed worker used to abort the batch (BrokenProcessPool, exit 1, the
    other fits abandoned). Now its spec is retried once alone, then reported failed; the others
    finish with the serial run's numbers (workers are forked, so they run the patched function)."""
    monkeypatch.setattr(twitchfit.fit.batch, "fit_one", _fit_one_or_die)
    dying = small_spec(tmp_path, "batch_dies", 36.2, 58.4, max_steps=500)
    dying = dying.rename(tmp_path / "dies.toml")
    out = tmp_path / "out"
    status = main(["fit", str(specs[0]), str(dying), str(specs[1]), "--out", str(out),
                   "--jobs", "2", "--no-progress"])
    captured = capsys.readouterr()
    assert status == 1, captured.err
    assert "Traceback" not in captured.err
    errors = captured.err.strip().splitlines()
    assert len(errors) == 1 and "dies.toml: the worker process fitting it died twice" in errors[0]
    assert "killed by SIGKILL" in errors[0]
    assert "batch: 1 failed" in captured.out
    for reference in serial:
        assert _numbers(reference) == read_summary(out / reference.name)
    assert not (out / "batch_dies").exists()
    assert not list(out.glob("*.chain.h5"))


_ORPHAN_PARENT = textwrap.dedent("""
    import os, sys, time
    from pathlib import Path
    from twitchfit.fit.workers import WorkerPool

    def nap(path):
        Path(path).write_text(str(os.getpid()), encoding="utf-8")
        time.sleep(600)

    with WorkerPool(1) as pool:
        list(pool.completed(nap, [(sys.argv[1],)]))
""")


def _running(pid: int) -> bool:
    """Whether process ``pid`` exists and is not a zombie (an orphan's reaper may be slow)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text(encoding="utf-8").rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state not in ("Z", "X")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_workers_end_when_their_parent_is_killed(tmp_path):
    """Issue 15 item 5: after ``kill -9`` of the parent, a worker used to run on as an orphan (here
    for 600 s); now it ends within seconds (PR_SET_PDEATHSIG, a watchdog thread as fallback)."""
    pid_file = tmp_path / "worker.pid"
    parent = subprocess.Popen([sys.executable, "-c", _ORPHAN_PARENT, str(pid_file)])
    try:
        for _ in range(300):
            if pid_file.exists() and pid_file.read_text(encoding="utf-8"):
                break
            time.sleep(0.1)
        worker = int(pid_file.read_text(encoding="utf-8"))
        assert _running(worker)
    finally:
        parent.kill()
        parent.wait()
    try:
        for _ in range(100):  # 10 s; the watchdog alone needs about WATCH_SECONDS
            if not _running(worker):
                break
            time.sleep(0.1)
        assert not _running(worker), "the worker outlived its parent"
    finally:
        if _running(worker):
            os.kill(worker, signal.SIGKILL)


def test_duplicate_names_second_fails(tmp_path):
    first = small_spec(tmp_path, "twin", 36.2, 58.4, max_steps=500)
    other = tmp_path / "other"
    other.mkdir()
    second = small_spec(other, "twin", 73.4, 84.2, spread=5.0, max_steps=500)
    items = run_batch([first, second], tmp_path / "out", jobs=1, progress=False)
    assert items[0].status in ("ok", "not_converged")
    assert items[1].status == "failed"
    assert items[1].input_error is True
    assert "twin" in items[1].error and str(first) in items[1].error
    assert "\n" not in items[1].error
    # The folder is the first spec's.
    summary = read_summary(tmp_path / "out" / "twin")
    assert summary["provenance"]["spec_path"] == str(first.resolve())


def test_same_spec_listed_twice_is_fitted_once(tmp_path):
    """``twitchfit fit fits/*.toml fits/x.toml`` lists x twice: x is fitted, the repeat reported."""
    spec = small_spec(tmp_path, "listed_twice", 36.2, 58.4, max_steps=500)
    items = run_batch([spec, spec], tmp_path / "out", jobs=1, progress=False)
    assert items[0].status in ("ok", "not_converged"), items[0].error
    assert Path(items[0].result_dir, "summary.json").is_file()
    assert items[1].status == "failed"
    assert "\n" not in items[1].error


def test_fit_one_never_raises(tmp_path):
    item = fit_one(tmp_path / "missing.toml", tmp_path / "out")
    assert item.status == "failed" and item.input_error is True
    assert "not found" in item.error


@pytest.fixture(scope="module")
def dask_cluster():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        yield cluster


def test_dask_batch_identical_to_local(serial, specs, tmp_path, dask_cluster):
    items = run_batch(specs, tmp_path, dask_scheduler=dask_cluster.scheduler_address,
                      progress=False)
    assert [item.spec_path for item in items] == [item.spec_path for item in serial]
    assert [item.status for item in items] == [item.status for item in serial]
    for a, b in zip(serial, items):
        assert _numbers(a) == _numbers(b)


def test_dask_batch_with_relative_paths(tmp_path, monkeypatch, dask_cluster):
    """Relative spec and output paths mean the submitting machine's folders, whatever the worker's
    working directory (on a real cluster it is not the client's)."""
    import os

    import distributed

    client_folder = tmp_path / "client"
    worker_folder = tmp_path / "worker"
    client_folder.mkdir()
    worker_folder.mkdir()
    small_spec(client_folder, "relative", 36.2, 58.4, max_steps=500)
    monkeypatch.chdir(client_folder)
    with distributed.Client(dask_cluster.scheduler_address) as client:
        previous = client.run(os.getcwd)
        client.run(os.chdir, str(worker_folder))
        try:
            (item,) = run_batch(["relative.toml"], "out",
                                dask_scheduler=dask_cluster.scheduler_address, progress=False)
        finally:
            for address, folder in previous.items():
                client.run(os.chdir, folder, workers=[address])
    assert item.status in ("ok", "not_converged"), item.error
    assert (client_folder / "out" / "relative" / "summary.json").is_file()
    assert not (worker_folder / "out").exists()


def test_unreachable_dask_scheduler_is_one_line_naming_the_option(capsys, tmp_path, monkeypatch):
    """A scheduler nobody listens on: one line naming --dask-scheduler and the address, exit 2,
    nothing fitted (before: a raw OSError traceback after the connect timeout)."""
    pytest.importorskip("distributed")
    spec = small_spec(tmp_path, "dask_unreachable", 36.2, 58.4)
    monkeypatch.setattr(twitchfit.fit.batch, "DASK_CONNECT_TIMEOUT_S", 1.0)
    address = "tcp://127.0.0.1:9"  # the discard port: nothing listens there
    status = main(["fit", str(spec), "--out", str(tmp_path / "out"), "--no-progress",
                   "--dask-scheduler", address])
    err = capsys.readouterr().err
    assert status == 2
    assert err.count("\n") == 1 and "--dask-scheduler" in err and address in err
    assert "Traceback" not in err
    assert not (tmp_path / "out" / "dask_unreachable").exists()
