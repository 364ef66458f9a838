"""Interrupted and repeated work: checkpoints, --resume, determinism, concurrent writers.

The reference for a resumed run is the same spec run without interruption in the same test: the
continued chain must equal it sample for sample (the sampler's random state is saved with the
chain), which implies equality in distribution.
"""
from __future__ import annotations

import json
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from interrupts import InterruptAfter
from spec_writers import features_spec, trace_spec
from twitchfit.cli import main
from twitchfit.fit.checkpoint import Checkpoint, checkpoint_path
from twitchfit.fit.pipeline import build_problem, chain_fingerprint, run_fit
from twitchfit.fit.sampling import sample_posterior
from twitchfit.inputs.spec import load_spec
from twitchfit.results.folder import FIGURES, POSTERIOR_FILE, SUMMARY_FILE
from twitchfit.results.report.javascript import ASSETS_FOLDER

#: Every test here runs fits or subprocesses (minutes in all): ``-m "not slow"`` skips them.
pytestmark = pytest.mark.slow

#: Steps per convergence check in these specs, and the largest number of steps.
CHECK_EVERY = 250
MAX_STEPS = 3000


def _frog_spec(folder, name):
    """The paper's twitch times as a small features spec (16 walkers, checks every CHECK_EVERY
    steps)."""
    return features_spec(folder, name, 36.2, 0.5, 58.4, 0.5, max_steps=MAX_STEPS,
                         check_every=CHECK_EVERY)


@pytest.fixture(scope="module")
def spec_path(tmp_path_factory):
    return _frog_spec(tmp_path_factory.mktemp("resume_spec"), "resume_frog")


@pytest.fixture(scope="module")
def prepared(spec_path):
    spec = load_spec(spec_path)
    prepared = build_problem(spec)
    least = run_fit(spec).least_squares
    return spec, prepared, least


@pytest.fixture(scope="module")
def uninterrupted(prepared):
    spec, ready, least = prepared
    return sample_posterior(ready.problem, least.coordinates, spec.mcmc, progress=False)


def _interrupted(prepared, folder, problem=None, progress_callback=None) -> Checkpoint:
    """Sample ``problem`` (default: the spec's) with a checkpoint in ``folder`` until it is
    interrupted."""
    spec, ready, least = prepared
    checkpoint = Checkpoint(folder / "chain.h5", chain_fingerprint(spec, ready))
    with pytest.raises(KeyboardInterrupt):
        sample_posterior(problem or ready.problem, least.coordinates, spec.mcmc, progress=False,
                         progress_callback=progress_callback, checkpoint=checkpoint)
    return checkpoint


def _resumed(prepared, checkpoint):
    """Continue the chain in ``checkpoint`` on the spec's problem."""
    spec, ready, least = prepared
    return sample_posterior(ready.problem, least.coordinates, spec.mcmc, progress=False,
                            checkpoint=checkpoint, resume=True)


def _assert_same_posterior(first, second):
    np.testing.assert_array_equal(first.full_chain, second.full_chain)
    np.testing.assert_array_equal(first.samples, second.samples)
    np.testing.assert_array_equal(first.acceptance_fraction, second.acceptance_fraction)
    assert first.tau_history == second.tau_history
    assert (first.n_steps, first.burn, first.thin, first.converged) == (
        second.n_steps, second.burn, second.thin, second.converged)


# The stretch move evaluates the ensemble in two halves: two calls per step (plus those that place
# the walkers), so these interrupt in the middle of a step, between convergence checks, at two
# points.
@pytest.mark.parametrize("calls", [2 * 617 + 1, 2 * 1000 + 1])
def test_interrupted_chain_resumes_to_the_uninterrupted_result(prepared, uninterrupted, tmp_path,
                                                               calls):
    ready = prepared[1]
    checkpoint = _interrupted(prepared, tmp_path, problem=InterruptAfter(ready.problem, calls))
    saved = checkpoint.load()
    assert 0 < saved.n_steps < calls // 2 and saved.n_steps % CHECK_EVERY
    np.testing.assert_array_equal(ready.problem.to_natural(saved.chain),
                                  uninterrupted.full_chain[:saved.n_steps])
    _assert_same_posterior(_resumed(prepared, checkpoint), uninterrupted)


def test_interrupt_inside_a_convergence_check_is_checked_on_resume(prepared, uninterrupted,
                                                                   tmp_path):
    def interrupt(step, _max_steps):
        if step == 2 * CHECK_EVERY:
            raise KeyboardInterrupt

    checkpoint = _interrupted(prepared, tmp_path, progress_callback=interrupt)
    saved = checkpoint.load()
    assert saved.n_steps == 2 * CHECK_EVERY
    assert [step for step, _ in saved.tau_history] == [CHECK_EVERY]
    _assert_same_posterior(_resumed(prepared, checkpoint), uninterrupted)


def test_a_check_writes_the_chain_only_when_the_write_is_a_tenth_of_the_time_since(
        monkeypatch, tmp_path):
    """flush_if_due on a fake clock: the first check writes; later ones only once the time since
    the last write is WRITE_COST_RATIO times that write's duration."""
    from twitchfit.fit import checkpoint as module

    clock = {"now": 100.0}
    writes = []

    def timed_flush(self, history, widened):
        writes.append(clock["now"])
        clock["now"] += 0.5  # every write takes 0.5 s

    monkeypatch.setattr(module.time, "perf_counter", lambda: clock["now"])
    monkeypatch.setattr(module.Checkpoint, "flush", timed_flush)
    checkpoint = Checkpoint(tmp_path / "x.chain.h5", {})
    done = []
    for gap in (0.0, 1.0, 3.9, 0.2, 1.0, 6.0):  # seconds of sampling before each check
        clock["now"] += gap
        done.append(checkpoint.flush_if_due([], False))
    # 0.5 s writes: due again 5 s after the end of the last write
    assert module.WRITE_COST_RATIO == 10.0
    assert done == [True, False, False, True, False, True]
    assert writes == pytest.approx([100.0, 105.6, 113.1], abs=1e-9)


def test_checkpoint_is_readable_by_emcee(prepared, uninterrupted, tmp_path):
    import emcee

    ready = prepared[1]
    checkpoint = _interrupted(prepared, tmp_path,
                              problem=InterruptAfter(ready.problem, 2 * 700 + 1))
    backend = emcee.backends.HDFBackend(str(checkpoint.path), read_only=True)
    assert backend.iteration == checkpoint.load().n_steps > 0
    np.testing.assert_array_equal(ready.problem.to_natural(backend.get_chain()),
                                  uninterrupted.full_chain[:backend.iteration])


def _fit_cli(spec, out, *extra):
    return main(["fit", str(spec), "--out", str(out), "--no-progress", *extra])


def _interrupted_checkpoint(spec, out, capsys, monkeypatch) -> Path:
    """Run the CLI fit until its first checkpoint, then raise KeyboardInterrupt there (exit status
    130).

    This is the path a stop request takes once the sampler sees it; the real signals are sent in
    ``test_signal_stops_the_batch_cleanly_and_resume_finishes_it``.
    """
    from twitchfit.fit import checkpoint as module

    original = module.Checkpoint.flush

    def flush_then_interrupt(self, history, widened):
        original(self, history, widened)
        raise KeyboardInterrupt

    monkeypatch.setattr(module.Checkpoint, "flush", flush_then_interrupt)
    assert _fit_cli(spec, out) == 130
    monkeypatch.undo()
    err = capsys.readouterr().err
    assert "--resume" in err and "Traceback" not in err
    path = checkpoint_path(out, load_spec(spec).name)
    assert path.is_file() and not (Path(out) / load_spec(spec).name).exists()
    return path


def test_cli_resume_equals_uninterrupted_and_removes_checkpoint(spec_path, tmp_path, capsys,
                                                                monkeypatch):
    assert _fit_cli(spec_path, tmp_path / "whole") == 0
    chain = _interrupted_checkpoint(spec_path, tmp_path / "cut", capsys, monkeypatch)
    assert _fit_cli(spec_path, tmp_path / "cut", "--resume") == 0
    assert "interrupted chain continued" in capsys.readouterr().out
    assert not chain.exists()
    name = load_spec(spec_path).name
    _assert_same_folder(tmp_path / "whole" / name, tmp_path / "cut" / name)


def test_resume_refuses_a_chain_from_a_changed_spec(spec_path, tmp_path, capsys, monkeypatch):
    spec = tmp_path / spec_path.name
    shutil.copyfile(spec_path, spec)
    chain = _interrupted_checkpoint(spec, tmp_path / "out", capsys, monkeypatch)
    spec.write_text(spec.read_text(encoding="utf-8").replace("t_c_sd = 0.5", "t_c_sd = 0.6"),
                    encoding="utf-8")
    assert _fit_cli(spec, tmp_path / "out", "--resume") == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert str(chain) in err and "spec_sha256" in err
    assert chain.is_file() and not (tmp_path / "out" / "resume_frog").exists()
    # Without --resume the changed spec is fitted from the start; the old chain is not used.
    assert _fit_cli(spec, tmp_path / "out") == 0
    assert not chain.exists()


def test_resume_refuses_a_chain_from_a_changed_data_file(tmp_path, capsys, monkeypatch):
    from twitchfit.inputs.traces import write_trace_csv
    from twitchfit.model.synthetic import synthetic_twitch

    data = tmp_path / "trace.csv"
    write_trace_csv(synthetic_twitch(duration_ms=300.0, noise_sd=0.01, seed=3), data)
    spec = trace_spec(tmp_path, "resume_trace", data, check_every=CHECK_EVERY)
    chain = _interrupted_checkpoint(spec, tmp_path / "out", capsys, monkeypatch)
    write_trace_csv(synthetic_twitch(duration_ms=300.0, noise_sd=0.01, seed=4), data)
    assert _fit_cli(spec, tmp_path / "out", "--resume") == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(chain) in err and "data_sha256" in err


def test_unreadable_checkpoint_is_one_line(spec_path, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    checkpoint_path(out, "resume_frog").write_bytes(b"\x00garbage, not HDF5")
    assert _fit_cli(spec_path, out, "--resume") == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "resume_frog.chain.h5" in err and "Traceback" not in err


def test_resume_keeps_an_up_to_date_result_and_refits_a_changed_one(spec_path, tmp_path, capsys):
    spec = tmp_path / spec_path.name
    shutil.copyfile(spec_path, spec)
    out = tmp_path / "out"
    assert _fit_cli(spec, out) == 0
    summary = out / "resume_frog" / SUMMARY_FILE
    before = summary.stat().st_mtime_ns
    capsys.readouterr()
    assert _fit_cli(spec, out, "--resume") == 0
    assert "up to date" in capsys.readouterr().out
    assert summary.stat().st_mtime_ns == before
    spec.write_text(spec.read_text(encoding="utf-8").replace("t_half_sd = 0.5", "t_half_sd = 0.7"),
                    encoding="utf-8")
    assert _fit_cli(spec, out, "--resume") == 0
    assert "up to date" not in capsys.readouterr().out
    written = json.loads(summary.read_text(encoding="utf-8"))
    assert written["provenance"]["spec_sha256"] == load_spec(spec).sha256
    assert written["targets"][0]["t_half_sd"] == 0.7


def _assert_same_folder(first: Path, second: Path):
    """Identical result folders: every file byte for byte, except ArviZ's ``created_at``
    timestamp."""
    import xarray as xr

    assert sorted(p.name for p in first.iterdir()) == sorted(p.name for p in second.iterdir())
    for name in (SUMMARY_FILE, *FIGURES):
        assert (first / name).read_bytes() == (second / name).read_bytes(), name
    for group in ("posterior", "prior", "observed_data", "log_likelihood", "posterior_predictive",
                  "sample_stats"):
        a = xr.open_dataset(first / POSTERIOR_FILE, group=group, engine="h5netcdf").load()
        b = xr.open_dataset(second / POSTERIOR_FILE, group=group, engine="h5netcdf").load()
        for dataset in (a, b):
            dataset.attrs.pop("created_at")
        assert a.identical(b), group


def test_same_spec_and_seed_give_identical_files(spec_path, tmp_path):
    assert _fit_cli(spec_path, tmp_path / "a") == 0
    assert _fit_cli(spec_path, tmp_path / "b") == 0
    _assert_same_folder(tmp_path / "a" / "resume_frog", tmp_path / "b" / "resume_frog")
    with h5py.File(tmp_path / "a" / "resume_frog" / POSTERIOR_FILE) as handle:
        assert "created_at" in handle["posterior"].attrs  # the one difference allowed


# -- a real kill, and two writers at once ----------------------------------------------------------

def _spawn(*arguments):
    """``twitchfit ARGUMENTS...`` in a new process (output captured)."""
    return subprocess.Popen([sys.executable, "-m", "twitchfit", *map(str, arguments)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _spawn_fit(specs, out, *extra):
    return _spawn("fit", *specs, "--out", out, "--no-progress", *extra)


def _wait_for(path: Path, process, limit_s=120.0):
    deadline = time.monotonic() + limit_s
    while not path.exists():
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline, f"{path} never appeared"
        time.sleep(0.02)


def test_killed_fit_resumes_from_its_last_checkpoint(spec_path, tmp_path):
    chain = checkpoint_path(tmp_path / "killed", "resume_frog")
    process = _spawn_fit([spec_path], tmp_path / "killed")
    _wait_for(chain, process)
    process.send_signal(signal.SIGKILL)
    process.communicate()
    assert process.returncode == -signal.SIGKILL
    assert chain.is_file()
    assert _fit_cli(spec_path, tmp_path / "killed", "--resume") == 0
    assert _fit_cli(spec_path, tmp_path / "whole") == 0
    _assert_same_folder(tmp_path / "whole" / "resume_frog", tmp_path / "killed" / "resume_frog")


def test_two_batches_into_one_folder_and_database_at_once(spec_path, tmp_path):
    out = tmp_path / "shared"
    first, second = _spawn_fit([spec_path], out), _spawn_fit([spec_path], out)
    for process in (first, second):
        _, err = process.communicate(timeout=300)
        assert process.returncode == 0, err
    folder = out / "resume_frog"
    # no partial, old or chain files: the result folder and its report's shared plotly.js
    assert sorted(p.name for p in out.iterdir()) == [ASSETS_FOLDER, "resume_frog"]
    assert _fit_cli(spec_path, tmp_path / "alone") == 0
    _assert_same_folder(tmp_path / "alone" / "resume_frog", folder)

    database = tmp_path / "params.sqlite"
    exports = [_spawn("export", out, "--db", database) for _ in range(4)]
    outputs = [process.communicate(timeout=300) for process in exports]
    assert all(process.returncode == 0 for process in exports), outputs
    assert sum("1 inserted" in out for out, _ in outputs) == 1
    assert sum("1 unchanged" in out for out, _ in outputs) == 3
    import sqlite3

    with sqlite3.connect(database) as connection:
        assert connection.execute("PRAGMA integrity_check").fetchone() == ("ok",)
        assert connection.execute("SELECT COUNT(*) FROM fits").fetchone() == (1,)
        # One row per declared parameter of the one fit: k1, k2, k3 varied, k1_star, k2_star, p0
        # fixed.
        assert connection.execute("SELECT COUNT(*) FROM parameters").fetchone() == (6,)



@pytest.mark.parametrize(("signal_number", "jobs"), [(signal.SIGINT, "1"), (signal.SIGTERM, "2")])
def test_signal_stops_the_batch_cleanly_and_resume_finishes_it(tmp_path, signal_number, jobs):
    """Ctrl-C (SIGINT) in one process, and a scheduler's SIGTERM sent to the parent of a --jobs 2
    batch: exit status 130, one line and no traceback, every started chain kept; --resume then gives
    the uninterrupted result."""
    specs = [_frog_spec(tmp_path, name) for name in ("signal_a", "signal_b")]
    out = tmp_path / "out"
    process = _spawn_fit(specs, out, "--jobs", jobs)
    _wait_for(checkpoint_path(out, "signal_a"), process)
    process.send_signal(signal_number)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 130, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1 and "--resume" in err
    chains = sorted(p.name for p in out.glob("*.chain.h5"))
    assert "signal_a.chain.h5" in chains and not (out / "signal_a").exists()
    assert main(["fit", *map(str, specs), "--out", str(out), "--no-progress", "--resume"]) == 0
    assert not list(out.glob("*.chain.h5"))
    assert _fit_cli(specs[0], tmp_path / "whole") == 0
    _assert_same_folder(tmp_path / "whole" / "signal_a", out / "signal_a")
