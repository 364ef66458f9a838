"""What twitchfit says to a person: warnings in plain words, progress bars, error lines.

References are the expected sentences, written out by hand.
"""
from __future__ import annotations

import pytest


@pytest.mark.parametrize("direction, expected", [
    ({"weights": {"k1": 0.02, "k2": -0.72, "k3": 0.69}, "sd_log": None},
     "the data do not determine the combination -0.72 log k2 + 0.69 log k3 at all: there the "
     "answer comes from the prior"),
    ({"weights": {"k1": 0.0, "onset": 1.0}, "sd_log": None},
     "the data do not determine the parameter onset at all: there the answer comes from the "
     "prior"),
    ({"weights": {"k1": 0.0, "onset": 1.0}, "sd_log": 7.26},
     "the data do not determine the parameter onset better than +-7.26 (in units of its prior "
     "sd): there the answer comes from the prior"),
    ({"weights": {"k3": -1.0}, "sd_log": 2.5},
     "the data do not determine the parameter k3 better than +-2.5 (log units): there the answer "
     "comes from the prior"),
    ({"weights": {"k1": 0.44, "k2": 0.38, "k3": -0.82}, "sd_log": 2090.0},
     "the data do not determine the combination 0.44 log k1 + 0.38 log k2 - 0.82 log k3 better "
     "than +-2.09e+03 (log units): there the answer comes from the prior"),
    ({"weights": {"k1": 0.6, "baseline": -0.8}, "sd_log": 1.5},
     "the data do not determine the combination 0.60 log k1 - 0.80 baseline better than +-1.5 "
     "(log units; baseline in units of its prior sd): there the answer comes from the prior"),
])
def test_the_identifiability_warning_names_the_parameters_it_measures_in_prior_sds(direction,
                                                                                  expected):
    from twitchfit.fit.pipeline import undetermined_warning

    log_scale = {"k1": True, "k2": True, "k3": True, "onset": False, "baseline": False}
    assert undetermined_warning(direction, log_scale) == expected


def test_a_batch_counts_each_fits_warnings_in_one_line_and_shared_ones_once():
    from twitchfit.cli.fit import shared_warnings, warnings_line

    infeasible = ("infeasible: the reported values lie outside what the linear cascade can "
                  "produce, but within 2 reported spreads; ...")
    first = [infeasible, "targets[0]: not reachable by the linear cascade: ...",
             "the data do not determine the parameter onset at all: ...",
             "the data do not determine the combination 0.60 log k1 - 0.78 log k2 at all: ..."]
    second = [infeasible, "the data do not determine the parameter onset at all: ..."]
    assert warnings_line(first) == (
        "4 warnings (in full in its summary.json and report): infeasible; target not "
        "reachable; left to the prior by the data x2")
    assert shared_warnings([first, second, ["mean acceptance fraction 0.05 is outside 0.1-0.9"]]
                           ) == [(infeasible, 2),
                                 ("the data do not determine the parameter onset at all: ...", 2)]


def test_progress_bars_stay_quiet_off_a_terminal_unless_asked(capsys):
    from twitchfit.fit.progress import ALWAYS, end_bar, show_progress, step_bar

    assert not show_progress(True)  # pytest's captured stderr is not a terminal
    assert show_progress(ALWAYS) and not show_progress(False)
    bar = step_bar(0, 20000, True)
    bar.update(5)
    end_bar(bar, 5)
    assert capsys.readouterr().err == ""
    bar = step_bar(0, 20000, ALWAYS)
    for _ in range(1300):
        bar.update(1)
    end_bar(bar, 1300)  # converged at step 1300 of at most 20000
    final = capsys.readouterr().err.split("\r")[-1]
    assert "100%" in final and "1300/1300" in final and "20000" not in final


@pytest.mark.parametrize("argv, expected", [
    (["feasibility", "--t-c", "50"],
     "twitchfit: error: feasibility: give both --t-c and --t-half, or neither (map only)\n"),
    (["fit"], "twitchfit: error: fit: the following arguments are required: SPEC\n"),
])
def test_command_line_errors_have_one_prefix(capsys, argv, expected):
    from twitchfit.cli.main import main

    assert main(argv) == 2
    assert capsys.readouterr().err == expected



def test_parameter_units_are_the_datas_own_for_a_force_trace_in_mN():
    from twitchfit.results.summary.core import in_data_units

    units = {"k1": "1/ms", "amplitude": "1/ms^2", "baseline": "signal units",
             "noise_sd": "signal units", "scale": "signal units per model unit", "onset": "ms"}
    assert {name: in_data_units(name, unit, "mN", "mN") for name, unit in units.items()} == {
        "k1": "1/ms", "amplitude": "mN/ms^2", "baseline": "mN", "noise_sd": "mN",
        "scale": "mN per model unit", "onset": "ms"}
    # a calcium trace: its unit for the noise, but the amplitude is not a force scale
    assert in_data_units("amplitude", "1/ms^2", "F/F0", None) == "1/ms^2"
    assert in_data_units("noise_sd", "signal units", "F/F0", None) == "F/F0"
    assert in_data_units("amplitude", "1/ms^2", None, None) == "1/ms^2"  # times only


def test_the_fit_table_explains_its_dashes(capsys, tmp_path):
    """Issue 16: two twitch times cannot give three rates a covariance (J is 2 x 3), so every
    stderr is '-'; a line under the table now says why. A table without dashes has no such line."""
    from spec_writers import features_spec
    from twitchfit.cli import main
    from twitchfit.cli.fit import _dash_footnote

    spec = features_spec(tmp_path, "dashes", 36.2, 0.5, 58.4, 0.5, max_steps=200, check_every=100,
                         n_starts=2)
    assert main(["fit", str(spec), "--out", str(tmp_path / "out"), "--no-progress"]) == 0
    lines = capsys.readouterr().out.splitlines()
    rows = [i for i, line in enumerate(lines) if line.split()[:1] in (["k1"], ["k2"], ["k3"])]
    assert len(rows) == 3 and all(line.split()[2] == "-" for line in (lines[i] for i in rows))
    footnotes = [line for line in lines if "stderr '-'" in line]
    assert footnotes == ["  stderr '-': no least-squares standard error, because the data do not "
                         "determine every direction at the optimum (singular covariance); quote "
                         "the posterior interval instead"]
    assert lines.index(footnotes[0]) > max(rows)
    assert _dash_footnote({"k1": {"value": 0.1, "stderr": 0.01}}, {"k1": {}}) == ""
    assert _dash_footnote({"k1": {"value": 0.1, "stderr": 0.01}}, {}) == (
        "posterior '-': no posterior was sampled (see the warnings)")
