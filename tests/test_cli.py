"""Tests of the ``twitchfit`` command line (in-process through :func:`twitchfit.cli.main`, plus one
subprocess run of ``python -m twitchfit --help``).

References: :func:`twitchfit.simulate` and :func:`twitchfit.twitch_features` for the numbers the CLI
prints, the paper's Fig. 5 times (36.2 and 58.4 ms), and the literature CSV read with :mod:`csv`.
"""
from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from twitchfit import PAPER_PARAMETERS, simulate, twitch_features
from twitchfit.cli import main

ROOT = Path(__file__).resolve().parents[1]
FROG_SPEC = ROOT / "fits" / "frog_tibialis_10C.toml"
LITERATURE_CSV = ROOT / "data" / "literature_table1.csv"
PAPER = PAPER_PARAMETERS.as_dict()
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _reject_constant(name):
    raise ValueError(f"not plain JSON: {name}")


def run(capsys, *argv):
    """``main(argv)`` -> (exit status, stdout, stderr)."""
    status = main([str(a) for a in argv])
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def run_json(capsys, *argv):
    status, out, err = run(capsys, *argv)
    assert status == 0, err
    return json.loads(out, parse_constant=_reject_constant)


# -- simulate --------------------------------------------------------------------------------------

def test_simulate_writes_csv_equal_to_library(capsys, tmp_path):
    out = tmp_path / "sub" / "twitch.csv"
    status, stdout, err = run(capsys, "simulate", "--t-max", 100, "--dt", 0.5, "--out", out)
    assert status == 0, err
    frame = pd.read_csv(out)
    assert list(frame.columns) == ["t", "P", "C", "F"]
    assert len(frame) == 201
    np.testing.assert_allclose(frame["t"].to_numpy(), 0.5 * np.arange(201), rtol=0, atol=1e-12)
    reference = simulate(frame["t"].to_numpy(), **PAPER)
    for column in ("P", "C", "F"):
        # written with 12 significant digits
        np.testing.assert_allclose(frame[column].to_numpy(), reference[column].to_numpy(),
                                   rtol=1e-11, atol=1e-300)
    assert str(out) in stdout
    assert not list(out.parent.glob(".*partial*"))


def test_simulate_with_other_rates_and_plot(capsys, tmp_path):
    out, plot = tmp_path / "t.csv", tmp_path / "t.png"
    status, _, err = run(capsys, "simulate", "--k3", 0.03, "--t-max", 50, "--dt", 1, "--out", out,
                         "--plot", plot)
    assert status == 0, err
    frame = pd.read_csv(out)
    reference = simulate(frame["t"].to_numpy(), **dict(PAPER, k3=0.03))
    np.testing.assert_allclose(frame["F"].to_numpy(), reference["F"].to_numpy(), rtol=1e-11)
    assert plot.read_bytes()[:8] == PNG_MAGIC


def test_simulate_json(capsys, tmp_path):
    payload = run_json(capsys, "simulate", "--t-max", 10, "--out", tmp_path / "x.csv", "--json")
    assert payload["csv"] == str(tmp_path / "x.csv")
    assert payload["exact"]["t_c"] == pytest.approx(float(twitch_features(**PAPER).t_c), rel=1e-12)


# -- features --------------------------------------------------------------------------------------

def test_features_json_at_paper_parameters(capsys):
    payload = run_json(capsys, "features", "--json")
    exact = twitch_features(**PAPER)
    assert payload["parameters"] == PAPER
    for name in ("t_c", "t_half", "f_peak", "impulse"):
        assert payload["exact"][name] == pytest.approx(float(getattr(exact, name)), rel=1e-12)
    assert payload["paper"]["t_c"] == 36.2
    assert payload["paper"]["t_half"] == 58.4
    # The ode45-like reading is within a grid step (0.1 ms) plus solver error of the exact values.
    assert payload["ode45_like_grid"]["t_c"] == pytest.approx(payload["exact"]["t_c"], abs=0.3)


def test_features_text_at_paper_parameters(capsys):
    status, out, _ = run(capsys, "features")
    assert status == 0
    assert "36.2" in out and "58.4" in out
    assert f"{float(twitch_features(**PAPER).t_c):.4f}" in out


def test_features_other_parameters_have_no_paper_row(capsys):
    payload = run_json(capsys, "features", "--k1", 0.2, "--k2", 0.05, "--json")
    exact = twitch_features(**dict(PAPER, k1=0.2, k2=0.05))
    assert payload["exact"]["t_half"] == pytest.approx(float(exact.t_half), rel=1e-12)
    assert "paper" not in payload


# -- feasibility -----------------------------------------------------------------------------------

def test_feasibility_says_not_reachable(capsys):
    status, out, _ = run(capsys, "feasibility", "--t-c", 53, "--t-half", 52)
    assert status == 0
    assert "not reachable" in out
    assert "closest reachable twitch" in out


def test_feasibility_json_fields(capsys):
    payload = run_json(capsys, "feasibility", "--t-c", 53, "--t-half", 52, "--t-c-sd", 1,
                       "--t-half-sd", 1, "--json")
    for key in ("feasible", "ratio", "minimum_ratio", "ratio_shortfall", "closest_t_c",
                "closest_t_half", "closest_rate", "distance_sd", "description"):
        assert key in payload
    assert payload["feasible"] is False
    assert payload["ratio"] == pytest.approx(52 / 53, rel=1e-12)
    assert payload["minimum_ratio"] == pytest.approx(1.07796, abs=1e-5)
    assert payload["distance_sd"] > 2.0


def test_feasibility_json_without_spreads_is_plain_json(capsys):
    """Without spreads there is no distance in spreads: the JSON must say null, not crash on NaN."""
    payload = run_json(capsys, "feasibility", "--t-c", 53, "--t-half", 52, "--json")
    assert payload["feasible"] is False
    assert payload.get("distance_sd") is None


def test_feasibility_reachable_pair(capsys):
    payload = run_json(capsys, "feasibility", "--t-c", 36.2, "--t-half", 58.4, "--t-c-sd", 0.5,
                       "--t-half-sd", 0.5, "--json")
    assert payload["feasible"] is True


def test_feasibility_plot(capsys, tmp_path):
    plot = tmp_path / "map.png"
    status, _, err = run(capsys, "feasibility", "--plot", plot)
    assert status == 0, err
    assert plot.read_bytes()[:8] == PNG_MAGIC


def test_feasibility_needs_both_times(capsys):
    status, out, err = run(capsys, "feasibility", "--t-c", 53)
    assert status == 2
    assert out == ""
    assert len(err.strip().splitlines()) == 1 and "--t-half" in err


# -- literature ------------------------------------------------------------------------------------

def _literature_ids():
    with LITERATURE_CSV.open(encoding="utf-8", newline="") as handle:
        return [row["id"] for row in csv.DictReader(handle)]


def test_literature_prints_18_rows(capsys):
    status, out, _ = run(capsys, "literature")
    assert status == 0
    ids = _literature_ids()
    assert len(ids) == 18
    rows = [line for line in out.splitlines() if line.split() and line.split()[0] in ids]
    assert len(rows) == 18
    assert "18 rows" in out


def test_literature_json(capsys):
    records = run_json(capsys, "literature", "--json")
    assert [record["id"] for record in records] == _literature_ids()
    soleus = next(r for r in records if r["id"] == "cat_soleus_37c_hatcher1985")
    assert soleus["t_c_ms"] == 73.4 and soleus["t_half_ms"] == 84.2
    assert soleus["feasible"] is True


def test_literature_one_row(capsys):
    record = run_json(capsys, "literature", "--id", "cat_soleus_37c_hatcher1985", "--json")
    assert record["t_c_ms"] == 73.4


def test_literature_unknown_id(capsys):
    status, out, err = run(capsys, "literature", "--id", "unknown")
    assert status == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "unknown" in lines[0]
    assert "Traceback" not in err


# -- bad input -------------------------------------------------------------------------------------

@pytest.mark.parametrize("argv,argument,value", [
    (["features", "--k1", "-1"], "--k1", "-1"),
    (["features", "--k1", "0"], "--k1", "0"),
    (["features", "--k1", "nan"], "--k1", "nan"),
    (["features", "--k1", "abc"], "--k1", "abc"),
    (["features", "--k3", "inf"], "--k3", "inf"),
    (["simulate", "--dt", "-0.1"], "--dt", "-0.1"),
    (["feasibility", "--t-c", "-3", "--t-half", "4"], "--t-c", "-3"),
    (["feasibility", "--t-c", "30", "--t-half", "40", "--t-c-sd", "0"], "--t-c-sd", "0"),
    (["fit", "x.toml", "--jobs", "0"], "--jobs", "0"),
    (["fit", "x.toml", "--jobs", "abc"], "--jobs", "abc"),
    (["bogus"], "COMMAND", "bogus"),
], ids=["k1-negative", "k1-zero", "k1-nan", "k1-text", "k3-inf", "dt-negative", "t_c-negative",
        "t_c_sd-zero", "jobs-zero", "jobs-text", "unknown-command"])
def test_bad_argument_one_line_exit_2(capsys, argv, argument, value):
    status, out, err = run(capsys, *argv)
    assert status == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert argument in lines[0] and value in lines[0]
    assert "Traceback" not in err
    assert out == ""


def test_fit_missing_file(capsys, tmp_path):
    missing = tmp_path / "no_such_spec.toml"
    status, out, err = run(capsys, "fit", missing, "--out", tmp_path / "out", "--no-progress")
    assert status == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and str(missing) in lines[0]
    assert "Traceback" not in err


def test_fit_spec_with_unknown_key(capsys, tmp_path):
    text = FROG_SPEC.read_text(encoding="utf-8").replace("[mcmc]\n", "[mcmc]\nwalkers = 32\n")
    spec = tmp_path / "bad.toml"
    spec.write_text(text, encoding="utf-8")
    status, out, err = run(capsys, "fit", spec, "--out", tmp_path / "out", "--no-progress")
    assert status == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert str(spec) in lines[0] and "walkers" in lines[0]
    assert "Traceback" not in err
    assert not (tmp_path / "out" / "frog_tibialis_10C").exists()


def _no_fit_may_start(*args, **kwargs):
    raise AssertionError("a fit started before every spec was checked")


@pytest.mark.parametrize("second", ["missing", "unknown key", "not toml"])
def test_fit_checks_every_spec_before_the_first_fit(capsys, tmp_path, monkeypatch, second):
    """Issue 16: a bad second spec used to be reported only after the first fit had run (minutes
    for a trace). Now every spec is loaded and checked first: one line per bad spec, exit 2, and
    :func:`run_batch` is never called (it raises here if it is)."""
    import twitchfit.fit.batch

    monkeypatch.setattr(twitchfit.fit.batch, "run_batch", _no_fit_may_start)
    bad = tmp_path / "second.toml"
    if second == "unknown key":
        bad.write_text(FROG_SPEC.read_text(encoding="utf-8").replace(
            "[mcmc]\n", "[mcmc]\nwalkers = 32\n"), encoding="utf-8")
    elif second == "not toml":
        bad.write_text("this is not TOML = = =\n", encoding="utf-8")
    status, out, err = run(capsys, "fit", FROG_SPEC, bad, "--out", tmp_path / "out",
                           "--no-progress")
    assert status == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("twitchfit: error: ") and str(bad) in lines[0]
    assert "Traceback" not in err
    assert not (tmp_path / "out" / "frog_tibialis_10C").exists()


def test_fit_reports_every_bad_spec_at_once(capsys, tmp_path, monkeypatch):
    import twitchfit.fit.batch

    monkeypatch.setattr(twitchfit.fit.batch, "run_batch", _no_fit_may_start)
    missing = [tmp_path / "a.toml", tmp_path / "b.toml"]
    status, out, err = run(capsys, "fit", missing[0], FROG_SPEC, missing[1], "--out",
                           tmp_path / "out", "--json")
    assert status == 2
    lines = err.strip().splitlines()
    assert len(lines) == 2 and str(missing[0]) in lines[0] and str(missing[1]) in lines[1]
    outcomes = json.loads(out, parse_constant=_reject_constant)
    assert [o["spec_path"] for o in outcomes] == [str(p) for p in missing]
    assert all(o["status"] == "failed" and o["input_error"] for o in outcomes)


def test_no_command_prints_help(capsys):
    status, out, _ = run(capsys)
    assert status == 2
    assert "usage" in out.lower()


@pytest.mark.slow
def test_module_help_subprocess():
    completed = subprocess.run([sys.executable, "-m", "twitchfit", "--help"], capture_output=True,
                               text=True, timeout=60, check=False)
    assert completed.returncode == 0, completed.stderr
    for command in ("simulate", "features", "feasibility", "literature", "fit"):
        assert command in completed.stdout
    assert completed.stderr == ""


# -- fit -------------------------------------------------------------------------------------------

@pytest.mark.slow
def test_fit_frog_spec(capsys, tmp_path):
    out = tmp_path / "results"
    status, stdout, err = run(capsys, "fit", FROG_SPEC, "--out", out, "--no-progress")
    assert status == 0, err
    assert "frog_tibialis_10C: ok" in stdout
    folder = out / "frog_tibialis_10C"
    for name in ("summary.json", "posterior.nc", "fit.png", "corner.png", "chains.png"):
        assert (folder / name).is_file(), name
    summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"),
                         parse_constant=_reject_constant)
    assert summary["status"] == "ok"
    assert str(folder) in stdout


def test_mechanics_constants_lead_lag_and_plot(capsys, tmp_path):
    # Hand-derived at the paper's k2* = 0.0572 and k3 = 0.0172 with k = 1, dF/dC = 10:
    # tau3 = 1/k3, tau2* = 10/k2*, c1 = k tau2*, c12 = k tau3, c2 = c1 c12 / (c1 - c12).
    plot = tmp_path / "internal.png"
    payload = run_json(capsys, "mechanics", "--stiffness", 1, "--dforce-dcalcium", 10, "--plot",
                       plot, "--json")
    constants = payload["viscoelastic_constants"]
    tau3, tau2 = 1 / 0.0172, 10 / 0.0572
    assert constants["tau3"] == pytest.approx(tau3, rel=1e-12)
    assert constants["tau2_star"] == pytest.approx(tau2, rel=1e-12)
    assert constants["c2"] == pytest.approx(tau2 * tau3 / (tau2 - tau3), rel=1e-12)
    assert (payload["lead_lag"]["leads_during_rise"]
            and payload["lead_lag"]["lags_during_relaxation"])
    assert plot.read_bytes()[:8] == PNG_MAGIC


def test_mechanics_negative_dashpot_is_reported(capsys):
    status, out, _ = run(capsys, "mechanics", "--stiffness", 1, "--dforce-dcalcium", 0.5)
    assert status == 0 and "negative or infinite" in out


def test_command_table_matches_the_command_modules():
    """Every sub-command is in the one table of :mod:`twitchfit.cli.main`, in the order of --help,
    and no sub-command module imports another or the main module (no import cycles)."""
    import ast
    import importlib
    from pathlib import Path

    from twitchfit.cli.main import COMMANDS

    modules = {module for _, module in COMMANDS}
    defined = [(name, module) for module in sorted(modules)
               for name in importlib.import_module(f"twitchfit.cli.{module}").PARSERS]
    assert sorted(defined) == sorted(COMMANDS)
    folder = Path(importlib.import_module("twitchfit.cli").__file__).parent
    for module in modules | {"arguments"}:
        tree = ast.parse((folder / f"{module}.py").read_text(encoding="utf-8"))
        siblings = {node.module for node in ast.walk(tree)
                    if isinstance(node, ast.ImportFrom) and node.level == 1}
        assert siblings <= {"arguments"}, (module, siblings)
