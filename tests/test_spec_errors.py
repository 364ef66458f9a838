"""All problems of a spec in one run (issue 16): :func:`load_spec` keeps reading the sections that
do not depend on a failed one, and ``twitchfit fit`` prints one line per problem, exit status 2.

Reference: the shipped frog spec with four independent mistakes written into it by hand.
"""
from __future__ import annotations

from pathlib import Path

import pytest

from twitchfit.cli import main
from twitchfit.errors import SpecError, SpecErrors
from twitchfit.inputs.spec import load_spec

FROG = Path(__file__).resolve().parents[1] / "fits" / "frog_tibialis_10C.toml"

#: (old text, new text, key the error names, value it shows), in the order the reader meets them.
MISTAKES = [
    ('temperature_c = 10.0', 'temperature_c = "cold"', "condition.temperature_c", "'cold'"),
    ('t_c_sd = 0.5', 't_c_sd = -0.5', "targets[0].t_c_sd", "-0.5"),
    ('[parameters.k3]\nvalue = 0.0172\nmin = 0.0001', '[parameters.k3]\nvalue = 0.0172\nmin = 0.1',
     "parameters.k3", "0.0172"),
    ('n_starts = 8', 'n_starts = 0', "least_squares.n_starts", "0"),
]


def _spec(tmp_path, mistakes) -> Path:
    text = FROG.read_text(encoding="utf-8")
    for old, new, _, _ in mistakes:
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    path = tmp_path / "several.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_every_independent_problem_is_reported(tmp_path):
    path = _spec(tmp_path, MISTAKES)
    with pytest.raises(SpecErrors) as info:
        load_spec(path)
    lines = info.value.lines()
    assert len(lines) == len(MISTAKES), lines
    for line, (_, _, key, value) in zip(lines, MISTAKES):
        assert line.startswith(f"{path}: {key}"), line
        assert value in line and "\n" not in line
    assert isinstance(info.value, SpecError) and info.value.field == "condition.temperature_c"
    assert info.value.one_line().endswith("(and 3 more problems in this file)")


def test_one_problem_is_raised_as_before(tmp_path):
    path = _spec(tmp_path, MISTAKES[1:2])
    with pytest.raises(SpecError) as info:
        load_spec(path)
    assert type(info.value) is SpecError and info.value.field == "targets[0].t_c_sd"


def test_unknown_keys_of_one_table_are_listed_together(tmp_path):
    path = tmp_path / "keys.toml"
    path.write_text(FROG.read_text(encoding="utf-8").replace(
        "[mcmc]\n", "[mcmc]\nwalkers = 32\nsteps = 100\n"), encoding="utf-8")
    with pytest.raises(SpecErrors) as info:
        load_spec(path)
    assert [line.split(": ")[1] for line in info.value.lines()] == ["mcmc.walkers", "mcmc.steps"]


def test_a_section_that_needs_a_failed_one_is_skipped(tmp_path):
    """A bad rate makes [constraints] unreadable (it names the rates): only the rate is reported,
    not a follow-on 'not declared' error."""
    path = _spec(tmp_path, MISTAKES[2:3])
    with pytest.raises(SpecError) as info:
        load_spec(path)
    assert info.value.lines() == [info.value.one_line()] and "parameters.k3" in info.value.field


def test_cli_prints_one_line_per_problem(capsys, tmp_path):
    path = _spec(tmp_path, MISTAKES)
    status = main(["fit", str(path), "--out", str(tmp_path / "out"), "--no-progress"])
    captured = capsys.readouterr()
    assert status == 2 and captured.out == ""
    lines = captured.err.strip().splitlines()
    assert len(lines) == len(MISTAKES)
    for line, (_, _, key, _) in zip(lines, MISTAKES):
        assert line.startswith(f"twitchfit: error: {path}: {key}"), line
    assert "Traceback" not in captured.err
