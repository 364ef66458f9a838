"""Hostile input: every file and argument the command line reads, broken the ways files get broken.

Each case runs :func:`twitchfit.cli.main` in this process and requires what the CLI promises for bad
input: exit status 2; exactly one line on stderr that names the file (or the URL or option) and the
key, column or row, and says what is wrong; no traceback and no warning; and nothing written: every
file and folder under the test's folder (the working folder during the call, so default outputs land
there too) is the same before and after, temporary files included.

The valid bases that are corrupted: the shipped ``data/synthetic_frog_tibialis_10C.csv`` and
``.ddf``, the shipped ``data/literature_table1.csv``, small specs written by :mod:`spec_writers`,
and one real result folder of a small features fit (made once per module, about 4 s). Every case
fails in input checking, before any fitting.

"Unreadable" cases chmod the file to 000 and, when the tests run as root (who reads it anyway), also
make ``io.open`` / ``builtins.open`` (what ``pathlib`` and pandas open files with) raise
PermissionError for that one path, so the case is real for root and non-root alike.

Covered elsewhere at the CLI level and not repeated here: negative, zero, NaN, infinite and
non-numeric rates and ``--jobs`` (``test_cli.test_bad_argument_one_line_exit_2``), a missing spec
and an unknown key in ``[mcmc]`` (``test_cli``), an unknown literature id and ``--t-c`` without
``--t-half`` (``test_cli``).

Accepted on purpose, so not a case: a CSV trace with a further named column (a length channel, say):
the reader uses only the columns the spec names. A row with a cell beyond the header, a header short
of the rows, or a repeated column name are refused (cases ``extra-cell-in-a-row``,
``header-short-of-the-rows``, ``repeated-column-name``).
"""
from __future__ import annotations

import builtins
import errno
import io
import json
import os
import warnings
from pathlib import Path

import numpy as np
import pytest

from spec_writers import DDF_TARGET, features_spec, trace_spec
from twitchfit.cli import main
from twitchfit.fit.pipeline import build_problem, run_fit
from twitchfit.inputs.spec import load_spec
from twitchfit.results.folder import FORMAT_VERSION, SUMMARY_FILE, write_result

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "data"
CSV_TEXT = (DATA / "synthetic_frog_tibialis_10C.csv").read_text(encoding="utf-8")
DDF_TEXT = (DATA / "synthetic_frog_tibialis_10C.ddf").read_text(encoding="utf-8")
LITERATURE_TEXT = (DATA / "literature_table1.csv").read_text(encoding="utf-8")
#: Bytes no reader should take for text: a PNG signature, NUL bytes, and 0xff (never valid UTF-8).
GARBAGE = b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\xff\xfe\xfd" * 64


# -- running the CLI -------------------------------------------------------------------------------

def _snapshot(root: Path) -> dict:
    """Every path under ``root`` (hidden ones too) with its kind, size and modification time."""
    found = {}
    for path in sorted(root.rglob("*")):
        status = path.lstat()
        found[str(path.relative_to(root))] = (path.is_dir(), status.st_size, status.st_mtime_ns)
    return found


def assert_refused(capsys, folder: Path, argv, *names) -> str:
    """Run ``twitchfit ARGV``; check exit 2, one stderr line naming ``names``, nothing written."""
    before = _snapshot(folder)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        status = main([str(arg) for arg in argv])
    captured = capsys.readouterr()
    line = captured.err.strip()
    assert status == 2, captured.err
    assert "Traceback" not in captured.err
    assert len(line.splitlines()) == 1, captured.err
    for name in names:
        assert str(name) in line, f"{name!r} not in: {line}"
    shown = [w for w in caught if not issubclass(w.category,
                                                 (DeprecationWarning, PendingDeprecationWarning))]
    assert not shown, [str(w.message) for w in shown]
    assert _snapshot(folder) == before, "files were written or changed"
    return line


@pytest.fixture(autouse=True)
def _work_in_tmp(tmp_path, monkeypatch):
    """Run every case in its own folder, so that default outputs (twitch.csv, params.sqlite) land in
    it."""
    monkeypatch.chdir(tmp_path)


def deny_reading(monkeypatch, path: Path) -> None:
    """Make ``path`` unreadable: mode 000, and for root (who ignores the mode) PermissionError on
    open."""
    path.chmod(0)
    if os.geteuid() != 0:
        return
    target = str(path.resolve())
    real_open = io.open

    def guarded(file, *args, **kwargs):
        if isinstance(file, (str, os.PathLike)) and os.path.realpath(file) == target:
            raise PermissionError(errno.EACCES, "Permission denied", os.fspath(file))
        return real_open(file, *args, **kwargs)

    monkeypatch.setattr(io, "open", guarded)
    monkeypatch.setattr(builtins, "open", guarded)


@pytest.fixture
def unreadable(monkeypatch):
    """``unreadable(path)`` makes the file unreadable for this test; its mode is restored
    afterwards."""
    denied = []

    def deny(path: Path) -> Path:
        deny_reading(monkeypatch, path)
        denied.append(path)
        return path

    yield deny
    for path in denied:
        path.chmod(0o644)


# -- editing text ----------------------------------------------------------------------------------

def sub(old: str, new: str, count: int = 1):
    """An edit replacing ``old`` (which must occur) by ``new``."""
    def edit(text: str) -> str:
        assert old in text, old
        return text.replace(old, new, count if count > 0 else -1)
    return edit


def whole(content):
    """An edit replacing the whole file by ``content`` (text or bytes)."""
    return lambda _text: content


def cut(marker: str, keep: int):
    """Truncate just after ``keep`` characters past the first ``marker``: a file cut off mid-row."""
    return lambda text: text[:text.index(marker) + keep]


def column(position: int, value, sep: str, first_data_line: int):
    """Set column ``position`` of every data row (from line ``first_data_line``, 0-based) to
    ``value`` (a string, or a function of the row index giving one)."""
    def edit(text: str) -> str:
        lines = text.split("\n")
        for index in range(first_data_line, len(lines)):
            if lines[index].strip():
                cells = lines[index].split(sep)
                cells[position] = value if isinstance(value, str) else value(index)
                lines[index] = sep.join(cells)
        return "\n".join(lines)
    return edit


def _noise(index: int) -> str:
    return repr(float(np.random.default_rng(index).normal(0.0, 0.01)))


def _negated(text: str) -> str:
    """The shipped CSV with the force upside down (an inverted transducer)."""
    lines = text.split("\n")
    for index in range(1, len(lines)):
        if lines[index]:
            time, force, stimulus = lines[index].split(",")
            lines[index] = f"{time},{-float(force)!r},{stimulus}"
    return "\n".join(lines)


def _without_last_column(text: str) -> str:
    return "\n".join(line.rsplit(",", 1)[0] for line in text.split("\n"))


def write(path: Path, content) -> Path:
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content, encoding="utf-8")
    return path


# -- the valid bases pass (so each case below fails for its corruption alone) ----------------------

@pytest.mark.parametrize("kind", ["csv", "ddf"])
def test_the_uncorrupted_trace_specs_are_valid(tmp_path, kind):
    data = write(tmp_path / f"trace.{kind}", CSV_TEXT if kind == "csv" else DDF_TEXT)
    spec = load_spec(trace_spec(tmp_path, "valid", data,
                                base=None if kind == "csv" else DDF_TARGET))
    assert build_problem(spec).problem.traces[0].time_ms.size > 400


@pytest.mark.slow
def test_the_uncorrupted_inputs_of_the_other_commands_are_accepted(capsys, tmp_path, result_dir):
    features_spec(tmp_path, "valid", 36.2, 0.5, 58.4, 0.5)
    load_spec(tmp_path / "valid.toml")
    for argv in (["literature", "--path", write(tmp_path / "table.csv", LITERATURE_TEXT)],
                 ["report", result_dir, "--out", tmp_path / "report.html"],
                 ["export", result_dir, "--db", tmp_path / "params.sqlite", "--csv",
                  tmp_path / "tables", "--json", tmp_path / "all.json"],
                 ["db", "list", "--db", tmp_path / "params.sqlite"]):
        assert main([str(arg) for arg in argv]) == 0, capsys.readouterr().err
    capsys.readouterr()
    # the report's plotly.js is written once beside it (assets/plotly.min.js)
    assert {path.name for path in tmp_path.iterdir()} == {"valid.toml", "table.csv", "report.html",
                                                          "assets", "params.sqlite", "tables",
                                                          "all.json"}


# -- spec files: twitchfit fit SPEC ----------------------------------------------------------------
# (id, edit of a valid features spec, what the line must name besides the spec file)

SPEC_CASES = [
    ("binary-garbage", whole(GARBAGE), ["not UTF-8", "position"]),
    ("truncated", cut("prior = {", 12), ["TOML syntax error", "end of document"]),
    ("decimal-comma", sub("t_c = 36.2", "t_c = 36,2"), ["TOML syntax error", "line 7"]),
    ("colon-not-equals", sub("t_c = 36.2", "t_c: 36.2"), ["TOML syntax error", "line 7"]),
    ("missing-key", sub("t_half_sd = 0.5\n", ""), ["targets[0].t_half_sd", "missing"]),
    ("extra-key", sub("[parameters.k1]\n", "[parameters.k1]\nstep = 0.1\n"),
     ["parameters.k1.step", "unknown"]),
    ("unknown-model", sub('model = "biomimetic"', 'model = "hill"'), ["model", "'hill'"]),
    ("text-for-number", sub("t_c = 36.2", 't_c = "36.2"'), ["targets[0].t_c", "must be a number"]),
    ("nan-target", sub("t_c = 36.2", "t_c = nan"), ["targets[0].t_c", "finite"]),
    ("infinite-bound", sub("max = 10.0", "max = inf"), ["parameters.k1.max", "finite"]),
    ("negative-target", sub("t_c = 36.2", "t_c = -36.2"), ["targets[0].t_c", "> 0"]),
    ("negative-rate", sub("value = 0.1578\nmin = 0.001", "value = -0.1578\nmin = -1.0"),
     ["parameters.k1.min", "must be > 0"]),
    ("zero-rate", sub("value = 0.29", "value = 0.0"), ["parameters.k1_star.value", "positive"]),
    ("start-above-max", sub("value = 0.1578", "value = 20.0"), ["parameters.k1.value", "outside"]),
    ("start-below-min", sub("value = 0.0172", "value = 0.00005"),
     ["parameters.k3.value", "outside"]),
    ("min-above-max", sub("value = 0.0628\nmin = 0.001", "value = 0.0628\nmin = 20.0"),
     ["parameters.k2.min", "less than max"]),
    ("prior-excludes-start", sub('dist = "loguniform", lower = 0.0001',
                                 'dist = "loguniform", lower = 0.1'),
     ["parameters.k3.prior", "zero density"]),
    # names that would collide with twitchfit's temporary names beside the output folder
    ("name-of-a-temporary-folder", sub('name = "broken"', 'name = ".broken.partial-999999"'),
     ["name", "'.broken.partial-999999'", "must not start with '.'"]),
    ("name-hidden", sub('name = "broken"', 'name = ".broken"'),
     ["name", "must not start with '.'"]),
    ("name-of-a-checkpoint", sub('name = "broken"', 'name = "other.chain.h5"'),
     ["name", "'other.chain.h5'", "'.chain.h5'"]),
    ("name-like-a-partial", sub('name = "broken"', 'name = "x.partial-1"'),
     ["name", "'.partial'"]),
    ("name-like-an-old-folder", sub('name = "broken"', 'name = "x.old-1"'), ["name", "'.old-'"]),
    # issue 15 item 9: values out of any experiment's range (they used to end in exit 1 with numpy's
    # or matplotlib's message, in least squares blaming least_squares.method, or run without end)
    ("seed-beyond-numpy", sub("seed = 1234", "seed = 4294967296"),
     ["mcmc.seed", "between 0 and 4294967295", "4294967296"]),
    ("least-squares-seed-negative", sub("seed = 1\n", "seed = -1\n"), ["least_squares.seed"]),
    ("spread-1e308", sub("t_c_sd = 0.5", "t_c_sd = 1e308"), ["targets[0].t_c_sd", "1e+308"]),
    ("spread-tiny", sub("t_half_sd = 0.5", "t_half_sd = 1e-300"), ["targets[0].t_half_sd"]),
    ("time-1e308", sub("t_c = 36.2", "t_c = 1e308"),
     ["targets[0].t_c", "between 0.001 and 1e+06 ms", "1e+308"]),
    ("prior-sigma-1e308", sub("median = 0.1578, sigma = 0.5", "median = 0.1578, sigma = 1e308"),
     ["parameters.k1.prior.sigma", "between 1e-12 and 20", "1e+308"]),
    ("prior-bound-1e300", sub('dist = "loguniform", lower = 0.0001, upper = 10.0',
                              'dist = "loguniform", lower = 0.0001, upper = 1e300'),
     ["parameters.k3.prior.upper", "1e+300"]),
    ("value-subnormal", sub("value = 0.29", "value = 5e-324"),
     ["parameters.k1_star.value", "at least 1e-12", "5e-324"]),
    ("bound-1e300", sub("max = 10.0", "max = 1e300"), ["parameters.k1.max", "1e+300"]),
    ("max-steps-2-63", sub("max_steps = 2000", "max_steps = 9223372036854775807"),
     ["mcmc.max_steps", "between 1 and 10000000", "9223372036854775807"]),
    ("nwalkers-1e8", sub("nwalkers = 16", "nwalkers = 100000000"),
     ["mcmc.nwalkers", "between 2 and 1024", "100000000"]),
    ("chain-too-large", sub("nwalkers = 16\nmax_steps = 2000",
                            "nwalkers = 1024\nmax_steps = 200000"),
     ["mcmc.max_steps", "1024 x 200000", "walker-steps"]),
    ("n-starts-2-63", sub("n_starts = 4", "n_starts = 9223372036854775807"),
     ["least_squares.n_starts", "between 1 and 1000", "9223372036854775807"]),
    ("tau-rtol-huge", sub("seed = 1234", "seed = 1234\ntau_rtol = 1e300"), ["mcmc.tau_rtol"]),
    ("title-too-long", sub('title = "broken"', 'title = "' + "t" * 201 + '"'),
     ["title", "at most 200 characters", "201"]),
    ("description-too-long", sub('title = "broken"', 'title = "broken"\ndescription = "'
                                 + "d" * 10_001 + '"'),
     ["description", "at most 10000 characters"]),
    ("temperature-1e308", lambda text: text + "\n[condition]\ntemperature_c = 1e308\n",
     ["condition.temperature_c", "1e+308"]),
]


@pytest.mark.parametrize("edit, names", [pytest.param(e, n, id=i) for i, e, n in SPEC_CASES])
def test_broken_spec(capsys, tmp_path, edit, names):
    spec = features_spec(tmp_path, "broken", 36.2, 0.5, 58.4, 0.5)
    write(spec, edit(spec.read_text(encoding="utf-8")))
    assert_refused(capsys, tmp_path, ["fit", spec, "--out", tmp_path / "out", "--no-progress"],
                   spec, *names)


def test_empty_spec_lists_every_missing_key(capsys, tmp_path):
    """Issue 16 (all errors at once): an empty file used to say only that ``name`` is missing; now
    each required key it lacks has its own line, and nothing is written."""
    spec = tmp_path / "broken.toml"
    write(spec, "")
    before = _snapshot(tmp_path)
    status = main(["fit", str(spec), "--out", str(tmp_path / "out"), "--no-progress"])
    lines = capsys.readouterr().err.strip().splitlines()
    assert status == 2
    assert [line.split(": ")[3] for line in lines] == ["name", "title", "model", "targets"]
    assert all(line.startswith(f"twitchfit: error: {spec}: ") and "missing" in line
               for line in lines)
    assert _snapshot(tmp_path) == before


def test_spec_with_a_byte_order_mark_is_read(tmp_path):
    """Issue 15 item 10: a UTF-8 byte-order mark (Notepad) was "Invalid statement (line 1, col 1)";
    it is accepted, and the spec's hash is of the file's bytes as they are."""
    plain = features_spec(tmp_path, "bom", 36.2, 0.5, 58.4, 0.5)
    marked = tmp_path / "marked.toml"
    marked.write_bytes(b"\xef\xbb\xbf" + plain.read_bytes())
    spec, reference = load_spec(marked), load_spec(plain)
    assert spec.name == "bom" and spec.targets == reference.targets
    assert spec.parameters == reference.parameters
    assert spec.sha256 != reference.sha256


def test_spec_is_a_folder(capsys, tmp_path):
    folder = tmp_path / "specs"
    folder.mkdir()
    assert_refused(capsys, tmp_path, ["fit", folder, "--out", tmp_path / "out", "--no-progress"],
                   folder, "folder")


@pytest.mark.parametrize("kind", ["fifo", "dev-zero", "too-large"])
def test_spec_is_not_a_regular_file_or_too_large(capsys, tmp_path, kind):
    """A FIFO would block the read for ever, /dev/zero fill the memory: the spec's file type is
    checked before it is opened, and at most 1 MiB is read."""
    if kind == "fifo":
        spec = tmp_path / "spec.toml"
        os.mkfifo(spec)
        why = "not a regular file"
    elif kind == "dev-zero":
        spec, why = Path("/dev/zero"), "not a regular file"
    else:
        spec = features_spec(tmp_path, "large", 36.2, 0.5, 58.4, 0.5)
        write(spec, spec.read_text(encoding="utf-8") + "# padding\n" * 120_000)
        why = "more than 1048576 bytes"
    assert_refused(capsys, tmp_path, ["fit", spec, "--out", tmp_path / "out", "--no-progress"],
                   spec, why)


def _symlink_loop(tmp: Path) -> Path:
    (tmp / "loop").symlink_to("loop")
    return tmp / "loop"


# (id, a path that cannot be resolved, what the line must say); every command that takes the path
BAD_PATHS = [
    ("symlink-loop", _symlink_loop, "is a symlink loop"),
    ("nul-character", lambda tmp: "a\x00b", "contains a NUL character"),
    ("unknown-user", lambda tmp: "~no_such_user_of_twitchfit/x", "home folder is unknown"),
]
PATH_COMMANDS = [
    ("fit-spec", lambda path, tmp: ["fit", path, "--out", tmp / "out", "--no-progress"], None),
    ("report-folder", lambda path, tmp: ["report", path], "RESULT_DIR"),
    ("export-folder", lambda path, tmp: ["export", path, "--db", tmp / "p.sqlite"], "RESULT_DIR"),
    ("compare-folder", lambda path, tmp: ["compare", _copied_result_of(tmp), path], "RESULT_DIR"),
    ("simulate-out", lambda path, tmp: ["simulate", "--out", path], "--out"),
    ("export-db", lambda path, tmp: ["export", _copied_result_of(tmp), "--db", path], "--db"),
    ("predict-folder", lambda path, tmp: ["predict", path, "--temperature", "10"], "RESULT_DIR"),
]


def _copied_result_of(tmp: Path) -> Path:
    return tmp / "results" / "small_fit"


# Output paths are taken as written ('~' is not expanded), so they have no unknown-user case.
@pytest.mark.parametrize("command, option, path, why", [
    pytest.param(command, option, path, why, id=f"{command_id}-{path_id}")
    for command_id, command, option in PATH_COMMANDS for path_id, path, why in BAD_PATHS
    if not (option in ("--out", "--db") and path_id == "unknown-user")])
def test_a_path_that_cannot_be_resolved(capsys, tmp_path, result_dir, command, option, path, why):
    _copied_result(result_dir, tmp_path)
    argv = command(path(tmp_path), tmp_path)
    assert_refused(capsys, tmp_path, argv, why, *([option] if option else []))


def test_spec_unreadable(capsys, tmp_path, unreadable):
    spec = unreadable(features_spec(tmp_path, "locked", 36.2, 0.5, 58.4, 0.5))
    assert_refused(capsys, tmp_path, ["fit", spec, "--out", tmp_path / "out", "--no-progress"],
                   spec, "Permission denied")


# -- trace files: CSV and .ddf, through twitchfit fit ----------------------------------------------
# (id, edit of the shipped file, spec target keys to change, what the line must name, whose file:
# the trace's ("data") or the spec's ("spec"))

CSV_CASES = [
    ("empty-file", whole(""), {}, ["empty"], "data"),
    ("binary-garbage", whole(GARBAGE), {}, ["binary", "NUL byte"], "data"),
    ("truncated-mid-row", cut("\n200,", 6), {}, ["row 201", "2 cells", "fewer"], "data"),
    ("semicolon-delimiter", sub(",", ";", 0), {}, ["time_column", "separated by ';'"], "data"),
    ("tab-delimiter", sub(",", "\t", 0), {}, ["time_column", "separated by tabs"], "data"),
    # issue 15 item 10: a European export used to be "has 2 cells, more than the 1 columns"
    ("semicolons-and-decimal-commas", lambda text: text.replace(",", ";").replace(".", ","), {},
     ["time_column", "separated by ';'", "decimal commas", "'0,005396349531'"], "data"),
    ("quoted-decimal-comma", sub("\n25,0.1471512509,", '\n25,"0,1471512509",'), {},
     ["force", "row 26", "decimal commas", "'0,1471512509'"], "data"),
    ("missing-column", _without_last_column, {}, ["stimulus_column", "no column 'stimulus'"],
     "data"),
    ("header-short-of-the-rows", sub("time_ms,force,stimulus", "time_ms,force"),
     {"stimulus_column": None}, ["row 1", "3 cells", "more"], "data"),
    ("extra-cell-in-a-row", sub("\n25,", "\n25,9,"), {}, ["row 26", "4 cells"], "data"),
    ("repeated-column-name", sub("time_ms,force,stimulus", "time_ms,force,force"), {},
     ["force", "more than once"], "data"),
    ("unknown-force-unit", sub("time_ms,force,", "time_ms,force (kgf),"),
     {"signal_column": "force (kgf)"}, ["force (kgf)", "unknown force unit 'kgf'"], "data"),
    ("time-unit-contradicts-column", sub("time_ms,", "time (s),"), {"time_column": "time (s)"},
     ["time (s)", "'s'", "'ms'"], "data"),
    ("unknown-time-unit", None, {"time_unit": "min"}, ["targets[0].time_unit", "'min'"], "spec"),
    ("unknown-signal-kind", None, {"signal": "torque"}, ["targets[0].signal", "'torque'"], "spec"),
    ("nan-cell", sub("\n25,0.1471512509,", "\n25,nan,"), {}, ["force", "row 26", "'nan'"], "data"),
    ("infinite-cell", sub("\n25,0.1471512509,", "\n25,-inf,"), {}, ["force", "row 26", "'-inf'"],
     "data"),
    ("text-cell", sub("\n25,0.1471512509,", "\n25,0.14 mN,"), {}, ["force", "row 26", "'0.14 mN'"],
     "data"),
    ("empty-cell", sub("\n25,0.1471512509,", "\n25,,"), {}, ["force", "row 26", "empty cell"],
     "data"),
    ("repeated-time", sub("\n26,", "\n25,"), {}, ["time_ms", "row 27", "increase"], "data"),
    ("time-going-back", sub("\n26,", "\n3,"), {}, ["time_ms", "row 27", "3.0 after 25.0"], "data"),
    ("stimulus-after-the-record", None, {"stimulus_time": 1000.0},
     ["stimulus_time", "1000.0", "outside the record [0.0, 420.0]"], "data"),
    ("stimulus-before-the-record", None, {"stimulus_time": -5.0}, ["stimulus_time", "outside"],
     "data"),
    # issue 15 item 10: the message said "pass baseline=None", an option the spec does not have
    ("stimulus-at-the-first-sample", None, {"stimulus_time": 0.0},
     ["targets[0].stimulus_time", "0 sample(s) before the stimulus", "trace.csv"], "spec"),
    ("stimulus-marker-never-on", column(2, "0", ",", 1), {}, ["stimulus", "zero in every row"],
     "data"),
    # A window reaching past the record's end is clipped with a warning; one entirely after it is
    # refused.
    ("window-outside-the-record", None, {"window": [500.0, 1000.0]}, ["window", "outside"],
     "data"),
    ("flat-trace", column(1, "0.0", ",", 1), {}, ["force", "no twitch"], "data"),
    ("pure-noise", column(1, _noise, ",", 1), {}, ["force", "no twitch", "5 x its noise sd"],
     "data"),
    ("inverted-twitch", _negated, {}, ["force", "no twitch"], "data"),
]

# The .ddf's data block: line 23 (0-based 22) is the header "Sample AI0 AI1 AO0 AO1 Stim"; sample s
# is on 0-based line 23 + s and is data row s + 1.
DDF_DATA = 23
DDF_CASES = [
    ("empty-file", whole(""), {}, ["line 1", "DMC"], "data"),
    ("binary-garbage", whole(GARBAGE), {}, ["binary", "NUL byte"], "data"),
    ("truncated-header", cut("Test Comments", 0), {}, ["Test Data in Volts", "no 'Test Data"],
     "data"),
    ("truncated-mid-row", cut("\n200\t", 8), {}, ["data row 201", "fewer"], "data"),
    ("comma-separated", sub("\t", ",", 0), {}, ["Channel", "separated by ','"], "data"),
    ("unknown-force-unit", sub("Units\tmm\tmN", "Units\tmm\tkgf"), {}, ["channel", "AI1 [kgf]"],
     "data"),
    ("named-channel-not-force", None, {"channel": "AI0"}, ["Units", "'mm'", "not a force unit"],
     "data"),
    ("missing-channel", None, {"channel": "AI7"}, ["channel", "no channel 'AI7'"], "data"),
    ("header-short-of-the-rows", sub("AO1\tStim\n", "AO1\n"), {}, ["data row 1", "more"], "data"),
    ("extra-cell-in-a-row", sub("\n26\t", "\n26\t0.5\t"), {}, ["data row 27", "7 cells"], "data"),
    ("nan-volts", column(2, "NaN", "\t", DDF_DATA + 25), {}, ["AI1", "data row 26", "'NaN'"],
     "data"),
    ("infinite-volts", column(2, "inf", "\t", DDF_DATA + 25), {}, ["AI1", "data row 26", "'inf'"],
     "data"),
    ("repeated-sample", sub("\n26\t", "\n25\t"), {}, ["Sample", "data row 27", "increase"], "data"),
    ("sample-frequency-zero", sub("(Hz): 1000", "(Hz): 0"), {},
     ["Sample Frequency (Hz)", "positive"], "data"),
    ("sample-frequency-missing", sub("Sample Frequency (Hz): 1000\n", ""), {},
     ["Sample Frequency (Hz)", "no 'Sample Frequency"], "data"),
    ("scale-not-a-number", sub("Scale (units/V)\t1.000000\t1.000000",
                               "Scale (units/V)\t1.000000\tNaN"), {},
     ["Scale (units/V)", "AI1", "'NaN'"], "data"),
    ("scale-zero", sub("Scale (units/V)\t1.000000\t1.000000", "Scale (units/V)\t1.000000\t0.0"), {},
     ["Scale (units/V)", "scale is 0"], "data"),
    ("no-stim-column", sub("\tStim\n", "\n"), {}, ["data row 1", "more"], "data"),
    ("stimulus-never-on", column(5, "0", "\t", DDF_DATA), {}, ["Stim", "zero in every row"],
     "data"),
    ("stimulus-after-the-record", None, {"stimulus_time": 1000.0}, ["stimulus_time", "outside"],
     "data"),
    ("flat-trace", column(2, "0.000000", "\t", DDF_DATA), {}, ["AI1", "no twitch"], "data"),
    ("csv-keys-on-a-ddf", None, {"time_unit": "ms"},
     ["targets[0].time_unit", "only for format = 'csv'"], "spec"),
]


def _trace_case_params():
    for kind, cases in (("csv", CSV_CASES), ("ddf", DDF_CASES)):
        for case_id, edit, keys, names, whose in cases:
            yield pytest.param(kind, edit, keys, names, whose, id=f"{kind}-{case_id}")


@pytest.mark.parametrize("kind, edit, keys, names, whose", list(_trace_case_params()))
def test_broken_trace(capsys, tmp_path, kind, edit, keys, names, whose):
    base_text = CSV_TEXT if kind == "csv" else DDF_TEXT
    data = write(tmp_path / f"trace.{kind}", base_text if edit is None else edit(base_text))
    spec = trace_spec(tmp_path, "trace_fit", data, keys, base=None if kind == "csv" else DDF_TARGET)
    assert_refused(capsys, tmp_path, ["fit", spec, "--out", tmp_path / "out", "--no-progress"],
                   data if whose == "data" else spec, *names)


@pytest.mark.parametrize("kind", ["csv", "ddf"])
def test_trace_path_is_a_folder_or_the_spec(capsys, tmp_path, kind):
    base = None if kind == "csv" else DDF_TARGET
    folder = tmp_path / f"looks_like.{kind}"
    folder.mkdir()
    spec = trace_spec(tmp_path, "folder_fit", folder, base=base)
    assert_refused(capsys, tmp_path, ["fit", spec, "--out", tmp_path / "out", "--no-progress"],
                   spec, "targets[0].path", "is not a file")
    spec = trace_spec(tmp_path, "self_fit", tmp_path / "self_fit.toml", base=base)
    assert_refused(capsys, tmp_path, ["fit", spec, "--out", tmp_path / "out", "--no-progress"],
                   spec, "targets[0].path", "names this spec file itself")


@pytest.mark.parametrize("kind", ["csv", "ddf"])
def test_trace_unreadable(capsys, tmp_path, unreadable, kind):
    data = write(tmp_path / f"trace.{kind}", CSV_TEXT if kind == "csv" else DDF_TEXT)
    spec = trace_spec(tmp_path, "locked_fit", data, base=None if kind == "csv" else DDF_TARGET)
    unreadable(data)
    assert_refused(capsys, tmp_path, ["fit", spec, "--out", tmp_path / "out", "--no-progress"],
                   data, "path", "Permission denied")


# -- the literature CSV: twitchfit literature --path FILE ------------------------------------------
# (id, edit of the shipped table, what the line must name besides the file)

_LITERATURE_HEADER = LITERATURE_TEXT.split("\n", 1)[0].split(",")
_T_C = _LITERATURE_HEADER.index("t_c_ms")
_FIRST_ROW_T_C = "\n" + LITERATURE_TEXT.split("\n")[1].split(",")[0] + ","


def _literature_cell(row: int, value: str):
    """Set t_c_ms of data row ``row`` (1-based) to ``value`` (the cells before it hold no
    commas)."""
    def edit(text: str) -> str:
        lines = text.split("\n")
        cells = lines[row].split(",", _T_C + 1)
        cells[_T_C] = value
        lines[row] = ",".join(cells)
        return "\n".join(lines)
    return edit


LITERATURE_CASES = [
    ("empty-file", whole(""), ["empty"]),
    ("binary-garbage", whole(GARBAGE), ["not UTF-8"]),
    ("truncated-mid-row", lambda text: text[:len(text) // 2], ["data row", "fewer"]),
    ("semicolon-delimiter", sub(",", ";", 0), ["id", "separated by ';'"]),
    ("missing-column", sub(",t_half_ms,", ",t_half,"), ["t_half_ms", "missing required column"]),
    ("extra-cell-in-a-row", sub(_FIRST_ROW_T_C, _FIRST_ROW_T_C + "x,"), ["data row 1", "more"]),
    ("repeated-column-name", sub("id,muscle,", "id,id,"), ["id", "more than once"]),
    ("nan-time", _literature_cell(3, "nan"), ["t_c_ms (line 4", "finite"]),
    ("infinite-time", _literature_cell(3, "inf"), ["t_c_ms (line 4", "finite"]),
    ("text-for-number", _literature_cell(3, "about 30"), ["t_c_ms (line 4", "'about 30'"]),
    ("zero-time", _literature_cell(2, "0"), ["t_c_ms (line 3", "positive"]),
]


@pytest.mark.parametrize("edit, names", [pytest.param(e, n, id=i) for i, e, n in LITERATURE_CASES])
def test_broken_literature(capsys, tmp_path, edit, names):
    table = write(tmp_path / "table.csv", edit(LITERATURE_TEXT))
    assert_refused(capsys, tmp_path, ["literature", "--path", table], table, *names)


def test_literature_folder_or_unreadable(capsys, tmp_path, unreadable):
    assert_refused(capsys, tmp_path, ["literature", "--path", tmp_path], tmp_path, "Is a directory")
    table = unreadable(write(tmp_path / "table.csv", LITERATURE_TEXT))
    assert_refused(capsys, tmp_path, ["literature", "--json", "--path", table], table,
                   "Permission denied")


# -- result folders: twitchfit report and twitchfit export -----------------------------------------

@pytest.fixture(scope="module")
def result_dir(tmp_path_factory) -> Path:
    """A real result folder: a small features fit (200 steps; convergence does not matter here)."""
    base = tmp_path_factory.mktemp("hostile_result")
    spec = features_spec(base, "small_fit", 36.2, 0.5, 58.4, 0.5, max_steps=200, check_every=100,
                         n_starts=1)
    return write_result(run_fit(spec, progress=False), base / "out")


def _summary_edit(change):
    """An edit of summary.json: parse, ``change(summary)``, write back."""
    def edit(raw: bytes) -> bytes:
        summary = json.loads(raw)
        change(summary)
        return json.dumps(summary).encode("utf-8")
    return edit


def _set(key, value):
    return _summary_edit(lambda summary: summary.__setitem__(key, value))


def _drop(key):
    return _summary_edit(lambda summary: summary.pop(key))


# (id, edit of summary.json's bytes, what the line must name besides summary.json's path)
SUMMARY_CASES = [
    ("empty-file", lambda raw: b"", ["invalid JSON"]),
    ("binary-garbage", lambda raw: GARBAGE, ["not UTF-8"]),
    ("truncated", lambda raw: raw[:len(raw) // 2], ["invalid JSON", "line"]),
    ("nan-constant", lambda raw: raw.replace(f'"format_version": {FORMAT_VERSION}'.encode(),
                                             b'"format_version": NaN', 1),
     ["NaN is not valid JSON"]),
    ("not-an-object", lambda raw: b"[1, 2, 3]", ["(top level)", "JSON object"]),
    ("newer-format", _set("format_version", FORMAT_VERSION + 1),
     ["format_version", f"result format {FORMAT_VERSION + 1}", "upgrade"]),
    ("format-version-text", _set("format_version", "1"), ["format_version", "positive integer"]),
    ("missing-status", _drop("status"), ["status"]),
    ("unknown-status", _set("status", "great"), ["status", "great"]),
    ("nested-past-the-decoder", lambda raw: b"[" * 100_000 + b"]" * 100_000,
     ["invalid JSON", "nested too deeply"]),
    ("nested-65-levels", _set("title", json.loads("[" * 65 + "]" * 65)),
     ["title.0.0", "nested more than 64 levels"]),
    ("integer-beyond-64-bits",
     _summary_edit(lambda summary: summary["condition"].__setitem__("temperature_c", 2**63)),
     ["condition.temperature_c", "beyond 64 bits"]),
    ("lone-surrogate", _set("title", "twitch \ud800"), ["title", "lone surrogate", "'\\ud800'"]),
]


@pytest.fixture
def broken_result(result_dir, tmp_path):
    """``broken_result(edit)``: a copy of the result folder's summary.json, edited, in
    tmp_path/results."""
    def make(edit) -> Path:
        folder = tmp_path / "results" / result_dir.name
        folder.mkdir(parents=True)
        write(folder / SUMMARY_FILE, edit((result_dir / SUMMARY_FILE).read_bytes()))
        return folder
    return make


def _report(folder, tmp_path):
    return ["report", folder]


def _report_out(folder, tmp_path):
    return ["report", folder, "--out", tmp_path / "report.html"]


def _export(folder, tmp_path):
    return ["export", folder, "--db", tmp_path / "params.sqlite", "--csv", tmp_path / "tables",
            "--json", tmp_path / "all.json"]


def _export_parent(folder, tmp_path):
    return ["export", folder.parent]


READERS = [pytest.param(_report, id="report"), pytest.param(_report_out, id="report-out"),
           pytest.param(_export, id="export"),
           pytest.param(_export_parent, id="export-folder-of-results")]


@pytest.mark.parametrize("command", READERS)
@pytest.mark.parametrize("edit, names", [pytest.param(e, n, id=i) for i, e, n in SUMMARY_CASES])
def test_broken_result_folder(capsys, tmp_path, broken_result, command, edit, names):
    folder = broken_result(edit)
    assert_refused(capsys, tmp_path, command(folder, tmp_path), folder / SUMMARY_FILE, *names)


@pytest.mark.parametrize("command", READERS)
def test_result_folder_unreadable(capsys, tmp_path, broken_result, unreadable, command):
    folder = broken_result(lambda raw: raw)
    unreadable(folder / SUMMARY_FILE)
    assert_refused(capsys, tmp_path, command(folder, tmp_path), folder / SUMMARY_FILE, SUMMARY_FILE,
                   "Permission denied")


@pytest.mark.parametrize("command", ["report", "export"])
def test_result_dir_is_a_file_or_missing_or_empty(capsys, tmp_path, command):
    a_file = write(tmp_path / "summary.txt", "{}")
    assert_refused(capsys, tmp_path, [command, a_file], a_file, "RESULT_DIR", "is a file")
    assert_refused(capsys, tmp_path, [command, tmp_path / "missing"], tmp_path / "missing",
                   "RESULT_DIR", "no such result folder")
    (tmp_path / "empty" / SUMMARY_FILE).mkdir(parents=True)  # summary.json that is a folder
    assert_refused(capsys, tmp_path, [command, tmp_path / "empty"], tmp_path / "empty",
                   "RESULT_DIR", "neither a result folder")


# -- a result folder reaches nothing outside itself ------------------------------------------------
# A result folder received from someone else is input: every file a command reads because the
# folder names it (``files.figures.*``, ``posterior.nc``, ``summary.json``) must resolve, symlinks
# followed, inside the folder and be of its kind, or the command refuses it. The reader's own
# "secret" files lie beside the folder; the case passes only if nothing of them reaches an output.

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
SECRET = b"SECRET-OF-THE-READER"


def _copied_result(result_dir: Path, tmp: Path) -> Path:
    """A copy of the module's result folder at tmp/results/<name>, and the reader's secrets in tmp:
    secret.png (PNG signature and a marker), secret.nc (the real posterior.nc), secret.json (the
    real summary)."""
    import shutil

    folder = tmp / "results" / result_dir.name
    shutil.copytree(result_dir, folder)
    write(tmp / "secret.png", PNG_SIGNATURE + SECRET)
    shutil.copyfile(result_dir / "posterior.nc", tmp / "secret.nc")
    shutil.copyfile(result_dir / SUMMARY_FILE, tmp / "secret.json")
    return folder


def _figure_named(key: str, name):
    """Break: summary.json names ``name`` as figure ``key``."""
    def breaks(folder: Path, tmp: Path) -> None:
        summary = json.loads((folder / SUMMARY_FILE).read_bytes())
        summary["files"]["figures"][key] = name(tmp) if callable(name) else name
        write(folder / SUMMARY_FILE, json.dumps(summary))
    return breaks


def _replaced_by(member: str, how):
    """Break: the folder's file ``member`` is replaced by ``how(path, tmp)`` (a link, a FIFO)."""
    def breaks(folder: Path, tmp: Path) -> None:
        (folder / member).unlink()
        how(folder / member, tmp)
    return breaks


def _link_to(target: str):
    return lambda path, tmp: path.symlink_to(tmp / target)


# (id, how the folder is broken, what the line must name: the file in the folder and why)
CONTAINED_CASES = [
    ("figure-absolute-path", _figure_named("fit", lambda tmp: str(tmp / "secret.png")),
     ["summary.json", "files.figures.fit", "outside the result folder"]),
    ("figure-dot-dot", _figure_named("corner", "../../secret.png"),
     ["files.figures.corner", "../../secret.png", "outside the result folder"]),
    ("figure-symlink-leaving", _replaced_by("fit.png", _link_to("secret.png")),
     ["files.figures.fit", "fit.png", "outside the result folder"]),
    ("figure-symlink-loop", _replaced_by("fit.png", lambda path, tmp: path.symlink_to(path)),
     ["files.figures.fit", "fit.png", "symlink loop"]),
    ("figure-not-a-png", _replaced_by("chains.png", lambda path, tmp: write(path, b"<svg/>")),
     ["files.figures.chains", "chains.png", "not a PNG image"]),
    ("figure-is-a-fifo", _replaced_by("chains.png", lambda path, tmp: os.mkfifo(path)),
     ["files.figures.chains", "chains.png", "not a regular file"]),
    ("figure-is-the-folder", _figure_named("fit", "."),
     ["files.figures.fit", "not a regular file"]),
    ("figure-name-not-text", _figure_named("fit", 5),
     ["files.figures.fit", "must be the name of a file"]),
    ("posterior-symlink-leaving", _replaced_by("posterior.nc", _link_to("secret.nc")),
     ["posterior.nc", "outside the result folder"]),
    ("posterior-not-netcdf", _replaced_by("posterior.nc", lambda path, tmp: write(path, GARBAGE)),
     ["posterior.nc", "not a NetCDF (HDF5) file"]),
    ("summary-symlink-leaving", _replaced_by(SUMMARY_FILE, _link_to("secret.json")),
     ["summary.json", "outside the result folder"]),
]


@pytest.mark.parametrize("breaks, names", [pytest.param(b, n, id=i) for i, b, n in CONTAINED_CASES])
def test_report_reads_nothing_outside_the_result_folder(capsys, tmp_path, result_dir, breaks,
                                                        names):
    folder = _copied_result(result_dir, tmp_path)
    breaks(folder, tmp_path)
    assert_refused(capsys, tmp_path, ["report", folder], folder, *names)


def test_export_reads_no_summary_outside_the_result_folder(capsys, tmp_path, result_dir):
    folder = _copied_result(result_dir, tmp_path)
    _replaced_by(SUMMARY_FILE, _link_to("secret.json"))(folder, tmp_path)
    assert_refused(capsys, tmp_path, ["export", folder, "--db", tmp_path / "p.sqlite"],
                   folder / SUMMARY_FILE, "outside the result folder")


def _summary_breaks(edit):
    """Break: summary.json edited by ``edit`` (an edit of SUMMARY_CASES)."""
    return lambda folder, tmp: write(folder / SUMMARY_FILE,
                                     edit((folder / SUMMARY_FILE).read_bytes()))


@pytest.mark.parametrize("breaks, why", [
    pytest.param(_replaced_by("fit.png", _link_to("secret.png")), "outside the result folder",
                 id="figure-leaving"),
    pytest.param(_summary_breaks(_set("title", "\ud800")), "lone surrogate", id="lone-surrogate"),
    pytest.param(_summary_breaks(lambda raw: b"[" * 100_000 + b"]" * 100_000), "nested too deeply",
                 id="deep-nesting")])
def test_report_index_skips_and_lists_a_bad_folder(capsys, tmp_path, result_dir, breaks, why):
    """``report --index``: the bad folder is listed (exit 1) and gets no report; the good one's
    report and the index are written, and no byte of the secret reaches any of them."""
    import base64
    import shutil

    bad = _copied_result(result_dir, tmp_path)
    breaks(bad, tmp_path)
    good = shutil.copytree(result_dir, tmp_path / "results" / "good_fit")
    (good / "chains.png").unlink()  # a link inside the folder is fine
    (good / "chains.png").symlink_to("corner.png")
    assert main(["report", "--index", str(tmp_path / "results")]) == 1
    err = capsys.readouterr().err
    assert f"twitchfit: error: could not write the report of {bad}" in err and why in err
    assert not (bad / "report.html").exists() and (good / "report.html").is_file()
    embedded = base64.b64encode(PNG_SIGNATURE + SECRET).decode("ascii")
    corner = base64.b64encode((good / "corner.png").read_bytes()).decode("ascii")
    report = (good / "report.html").read_text(encoding="utf-8")
    assert report.count(corner) == 2  # the corner plot, and the chains figure linked to it
    for page in (good / "report.html", tmp_path / "results" / "index.html"):
        assert embedded not in page.read_text(encoding="utf-8")


# -- database URLs: twitchfit export --db URL, twitchfit db list --db URL --------------------------
# (id, the URL (a function of the test folder), what the line must name besides --db)

DB_CASES = [
    ("unknown-dialect", lambda tmp: "notadriver://x", ["notadriver://x"]),
    ("unknown-driver", lambda tmp: "postgresql+nosuchdriver://h/db",
     ["postgresql+nosuchdriver://h/db"]),
    ("port-not-a-number", lambda tmp: "postgresql://user@host:notaport/db", ["notaport"]),
    ("empty-url", lambda tmp: "", ["empty"]),
    ("sqlite-folder-missing", lambda tmp: str(tmp / "no" / "such" / "params.sqlite"),
     ["no/such/params.sqlite"]),
    ("sqlite-url-folder-missing", lambda tmp: f"sqlite:///{tmp}/nowhere/params.sqlite",
     ["nowhere/params.sqlite"]),
    ("path-is-a-folder", lambda tmp: str(tmp), ["is a folder"]),
    ("not-a-database", lambda tmp: str(write(tmp / "garbage.sqlite", GARBAGE)), ["garbage.sqlite"]),
]


@pytest.mark.parametrize("url, names", [pytest.param(u, n, id=i) for i, u, n in DB_CASES])
def test_bad_database_url_export(capsys, tmp_path, result_dir, url, names):
    assert_refused(capsys, tmp_path, ["export", result_dir, "--db", url(tmp_path)], "--db", *names)


@pytest.mark.parametrize("url, names", [pytest.param(u, n, id=i) for i, u, n in DB_CASES])
def test_bad_database_url_list(capsys, tmp_path, url, names):
    assert_refused(capsys, tmp_path, ["db", "list", "--db", url(tmp_path)], "--db", *names)


# -- other command-line arguments, output paths above all ------------------------------------------
# (id, the arguments (a function of the test folder), what the line must name)

def _a_file(tmp: Path) -> Path:
    return write(tmp / "a_file.txt", "not a folder")


def _a_folder(tmp: Path) -> Path:
    (tmp / "a_folder").mkdir(exist_ok=True)
    return tmp / "a_folder"


MECHANICS = ["mechanics", "--stiffness", "1", "--dforce-dcalcium", "2"]
ARGUMENT_CASES = [
    ("simulate-out-is-a-folder", lambda tmp: ["simulate", "--out", _a_folder(tmp)],
     ["--out", "is a folder"]),
    ("simulate-out-under-a-file", lambda tmp: ["simulate", "--out", _a_file(tmp) / "x.csv"],
     ["--out", "is a file, not a folder"]),
    ("simulate-plot-unknown-format", lambda tmp: ["simulate", "--plot", tmp / "fig.xyz"],
     ["--plot", "fig.xyz", "unknown figure format 'xyz'"]),
    ("simulate-plot-no-suffix", lambda tmp: ["simulate", "--plot", tmp / "figure"],
     ["--plot", "no suffix"]),
    ("simulate-plot-is-a-folder", lambda tmp: ["simulate", "--plot", _a_folder(tmp)],
     ["--plot", "is a folder"]),
    ("simulate-t-max-infinite", lambda tmp: ["simulate", "--t-max", "inf"], ["--t-max", "inf"]),
    ("simulate-dt-zero", lambda tmp: ["simulate", "--dt", "0"], ["--dt", "'0'"]),
    ("mechanics-plot-unknown-format", lambda tmp: [*MECHANICS, "--plot", tmp / "f.docx"],
     ["--plot", "'docx'"]),
    ("mechanics-plot-is-a-folder", lambda tmp: [*MECHANICS, "--plot", _a_folder(tmp)],
     ["--plot", "is a folder"]),
    ("mechanics-stiffness-zero", lambda tmp: ["mechanics", "--stiffness", "0", "--dforce-dcalcium",
                                              "2"],
     ["--stiffness", "'0'"]),
    ("mechanics-no-stiffness", lambda tmp: ["mechanics", "--dforce-dcalcium", "2"],
     ["--stiffness"]),
    ("feasibility-plot-is-a-folder", lambda tmp: ["feasibility", "--plot", _a_folder(tmp)],
     ["--plot", "is a folder"]),
    ("feasibility-plot-under-a-file", lambda tmp: ["feasibility", "--plot",
                                                   _a_file(tmp) / "map.png"],
     ["--plot", "is a file, not a folder"]),
    ("feasibility-t-half-nan", lambda tmp: ["feasibility", "--t-c", "30", "--t-half", "nan"],
     ["--t-half", "nan"]),
    ("fit-out-is-a-file", lambda tmp: ["fit", features_spec(tmp, "s", 36.2, 0.5, 58.4, 0.5),
                                       "--out", _a_file(tmp)],
     ["--out", "a_file.txt", "is a file"]),
    ("fit-unknown-option", lambda tmp: ["fit", "x.toml", "--walkers", "3"], ["--walkers"]),
    ("literature-unknown-option", lambda tmp: ["literature", "--file", "x.csv"], ["--file"]),
    # sizes and rates beyond what can be computed: refused, not a traceback or terabytes asked for
    ("simulate-dt-tiny", lambda tmp: ["simulate", "--dt", "1e-9"],
     ["--dt", "--t-max", "400000000001 samples", "at most 10000000"]),
    ("simulate-t-max-huge", lambda tmp: ["simulate", "--t-max", "1e308"],
     ["--dt", "--t-max", "samples", "at most 10000000"]),
    ("features-k1-huge", lambda tmp: ["features", "--k1", "1e308"],
     ["--k1", "'1e308'", "between 0.0001 and 1000"]),
    ("features-k3-tiny", lambda tmp: ["features", "--k3", "1e-308"],
     ["--k3", "'1e-308'", "between 0.0001 and 1000"]),
    ("features-p0-huge", lambda tmp: ["features", "--p0", "1e308"], ["--p0", "'1e308'"]),
]


@pytest.mark.parametrize("argv, names", [pytest.param(a, n, id=i) for i, a, n in ARGUMENT_CASES])
def test_bad_argument(capsys, tmp_path, argv, names):
    assert_refused(capsys, tmp_path, argv(tmp_path), *names)


def _export_to(folder: Path, tmp: Path) -> list:
    return ["export", folder, "--db", tmp / "p.sqlite"]


# Output options of report and export that cannot take what they would write: refused before
# anything is written (the database included).
RESULT_OUTPUT_CASES = [
    ("report-out-is-a-folder", lambda folder, tmp: ["report", folder, "--out", _a_folder(tmp)],
     ["--out", "is a folder"]),
    ("report-several-out-is-a-file", lambda folder,
     tmp: ["report", folder, folder, "--out", _a_file(tmp)], ["--out", "is a file, not a folder"]),
    ("export-csv-is-a-file", lambda folder, tmp: [*_export_to(folder, tmp), "--csv", _a_file(tmp)],
     ["--csv", "is a file, not a folder"]),
    ("export-parquet-under-a-file", lambda folder,
     tmp: [*_export_to(folder, tmp), "--parquet", _a_file(tmp) / "pq"],
     ["--parquet", "is a file, not a folder"]),
    ("export-json-is-a-folder", lambda folder,
     tmp: [*_export_to(folder, tmp), "--json", _a_folder(tmp)], ["--json", "is a folder"]),
]


@pytest.mark.parametrize("argv, names", [pytest.param(a, n, id=i)
                                         for i, a, n in RESULT_OUTPUT_CASES])
def test_bad_output_of_results(capsys, tmp_path, result_dir, argv, names):
    assert_refused(capsys, tmp_path, argv(result_dir, tmp_path), *names)


# Outputs that are inputs, or that two results share: refused before anything is written. Each case
# works on copies (tmp/results/small_fit, and tmp/a/small_fit, tmp/b/small_fit for a shared name).

def _two_of_one_name(result_dir: Path, tmp: Path) -> tuple[Path, Path]:
    import shutil

    return tuple(shutil.copytree(result_dir, tmp / side / result_dir.name) for side in "ab")


def _linked(tmp: Path, target: Path) -> Path:
    (tmp / "link.json").symlink_to(target)
    return tmp / "link.json"


OVERWRITE_CASES = [
    ("report-out-is-its-summary", lambda f, tmp: ["report", f, "--out", f / SUMMARY_FILE],
     ["--out", "summary.json", "is an input of this command"]),
    ("report-out-is-its-posterior", lambda f, tmp: ["report", f, "--out", f / "posterior.nc"],
     ["--out", "posterior.nc", "is an input of this command"]),
    ("report-out-is-a-figure", lambda f, tmp: ["report", f, "--out", f / "fit.png"],
     ["--out", "fit.png", "is an input of this command"]),
    ("report-out-links-to-its-summary",
     lambda f, tmp: ["report", f, "--out", _linked(tmp, f / SUMMARY_FILE)],
     ["--out", "link.json", "is an input of this command"]),
    ("export-json-is-its-summary",
     lambda f, tmp: ["export", f, "--db", tmp / "p.sqlite", "--json", f / SUMMARY_FILE],
     ["--json", "summary.json", "is an input of this command"]),
    ("export-db-is-its-summary", lambda f, tmp: ["export", f, "--db", f / SUMMARY_FILE],
     ["--db", "summary.json", "is an input of this command"]),
    ("export-db-url-is-its-summary",
     lambda f, tmp: ["export", f, "--db", f"sqlite:///{f / SUMMARY_FILE}"],
     ["--db", "summary.json", "is an input of this command"]),
    ("report-two-results-one-name",
     lambda f, tmp: ["report", *_two_of_one_name(f, tmp), "--out", tmp / "reports"],
     ["--out", "small_fit.html", "a/small_fit", "b/small_fit", "both"]),
    ("report-one-result-twice", lambda f, tmp: ["report", f, f],
     ["report.html", "small_fit", "given twice"]),
]


@pytest.mark.parametrize("argv, names", [pytest.param(a, n, id=i) for i, a, n in OVERWRITE_CASES])
def test_an_output_that_is_an_input_or_shared_is_refused(capsys, tmp_path, result_dir, argv, names):
    folder = _copied_result(result_dir, tmp_path)
    assert_refused(capsys, tmp_path, argv(folder, tmp_path), *names)


# -- temporary folders: names that cannot collide, cleanup of only what is known to be stale ------

def _dead_pid() -> int:
    """The PID of a process that has exited (and been reaped)."""
    import subprocess
    import sys

    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


def test_cleanup_removes_only_stale_folders_with_their_owner_record(tmp_path):
    """A folder that merely looks like a temporary one is never removed: only one that records its
    owner (PID and token, as in its name) and whose owner has exited."""
    from twitchfit.files import OWNER_FILE, partial_folder, publish_folder

    dead, alive = _dead_pid(), os.getppid()
    foreign = tmp_path / f".x.partial-{dead}"  # an old-style name: no owner record
    foreign.mkdir()
    write(foreign / "keep.txt", "the user's data")
    forged = tmp_path / f".x.old-{dead}-{'0' * 32}"  # a name of the right shape, no record
    forged.mkdir()

    def owned(kind: str, pid: int, token: str) -> Path:
        folder = tmp_path / f".x.{kind}-{pid}-{token}"
        folder.mkdir()
        write(folder / OWNER_FILE, f"{pid} {token}\n")
        return folder

    stale = [owned("partial", dead, "a" * 32), owned("old", dead, "b" * 32)]
    running = owned("partial", alive, "c" * 32)
    mismatched = owned("partial", dead, "d" * 32)
    write(mismatched / OWNER_FILE, f"{dead} {'e' * 32}\n")
    partial = partial_folder(tmp_path / "x")
    assert not any(folder.exists() for folder in stale)
    assert (foreign / "keep.txt").read_text(encoding="utf-8") == "the user's data"
    assert forged.is_dir() and running.is_dir() and mismatched.is_dir()
    write(partial / "summary.json", "{}")
    publish_folder(partial, tmp_path / "x")
    assert sorted(path.name for path in (tmp_path / "x").iterdir()) == ["summary.json"]
    assert sorted(path.name for path in tmp_path.iterdir()) == sorted(
        [foreign.name, forged.name, running.name, mismatched.name, "x"])


def test_publishing_over_a_symlink_replaces_the_link_and_leaves_its_target(tmp_path):
    """An output folder that is a symlink to another folder: the link is replaced by the new folder;
    nothing is written into, or removed from, the folder it pointed to."""
    from twitchfit.files import partial_folder, publish_folder

    target = tmp_path / "elsewhere"
    target.mkdir()
    write(target / "keep.txt", "kept")
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "x").symlink_to(target)
    partial = partial_folder(tmp_path / "out" / "x")
    write(partial / "summary.json", "{}")
    publish_folder(partial, tmp_path / "out" / "x")
    assert [path.name for path in (tmp_path / "out").iterdir()] == ["x"]
    assert not (tmp_path / "out" / "x").is_symlink()
    assert [path.name for path in (tmp_path / "out" / "x").iterdir()] == ["summary.json"]
    assert [path.name for path in target.iterdir()] == ["keep.txt"]


_RACE = """
import sys
from pathlib import Path
from twitchfit import files
final, writer, exchange = Path(sys.argv[1]), sys.argv[2], sys.argv[4] == "exchange"
if not exchange:  # as on a platform or file system without renameat2(RENAME_EXCHANGE)
    files._exchange = lambda first, second: False
for step in range(int(sys.argv[3])):
    partial = files.partial_folder(final)
    for part in range(5):
        (partial / f"part{part}.txt").write_text(f"{writer} {step}")
    files.publish_folder(partial, final)
"""


@pytest.mark.parametrize("how", ["exchange", "two-renames"])
def test_two_writers_publishing_one_folder_both_succeed_and_leave_no_debris(tmp_path, how):
    """Two processes publish the same result folder 100 times each, as fast as they can (about
    1.5 s): no publish fails, and what is left is one whole folder of one writer's last step and
    nothing else. Before the fix, 94 of 200 publishes failed (ENOTEMPTY, FileNotFoundError)."""
    import subprocess
    import sys

    final = tmp_path / "out" / "x"
    writers = [subprocess.Popen([sys.executable, "-c", _RACE, str(final), name, "100", how],
                                stderr=subprocess.PIPE, text=True) for name in ("a", "b")]
    errors = [writer.communicate(timeout=120)[1] for writer in writers]
    assert [writer.returncode for writer in writers] == [0, 0], errors
    assert [path.name for path in (tmp_path / "out").iterdir()] == ["x"]
    texts = {(final / f"part{part}.txt").read_text() for part in range(5)}
    assert texts in ({"a 99"}, {"b 99"}), texts


# -- memory linear in the trace's length -----------------------------------------------------------

def _identifiability_at_start(spec_path: Path):
    """identifiability() at a spec's starting values and the weighted Jacobian it used (every
    fitted parameter of the specs here is on the log scale, so the Jacobian is not rescaled)."""
    from twitchfit.fit.least_squares import _jacobian, identifiability

    problem = build_problem(load_spec(spec_path)).problem
    assert all(parameter.log_scale for parameter in problem.varied)
    coordinates = np.asarray(problem.initial_coordinates(), dtype=float)
    jacobian = _jacobian(problem, coordinates, None)
    return identifiability(problem, coordinates, jacobian=jacobian), jacobian


@pytest.mark.parametrize("spec", ["trace", "features"])
def test_identifiability_equals_the_full_svd(tmp_path, spec):
    """A fit to the shipped trace (a 401 x 4 Jacobian: more data than parameters) and a features fit
    (2 x 3: fewer, so one direction spans the null space): singular values (padded with zeros) and
    directions equal numpy's full SVD's to 1e-12 (directions up to sign)."""
    path = (trace_spec(tmp_path, "small", write(tmp_path / "trace.csv", CSV_TEXT))
            if spec == "trace" else features_spec(tmp_path, "small", 36.2, 0.5, 58.4, 0.5))
    found, jacobian = _identifiability_at_start(path)
    assert jacobian.shape == ((401, 4) if spec == "trace" else (2, 3))
    _, singular, vt = np.linalg.svd(jacobian, full_matrices=True)
    padded = np.zeros(vt.shape[0])
    padded[:singular.size] = singular
    np.testing.assert_allclose(found["singular_values"], padded, rtol=1e-12, atol=0.0)
    weights = np.array([list(direction["weights"].values()) for direction in found["directions"]])
    assert weights.shape == vt.shape
    signs = np.sign(np.sum(weights * vt, axis=1))
    np.testing.assert_allclose(weights, vt * signs[:, None], rtol=0.0, atol=1e-12)


def test_identifiability_of_a_20000_sample_window_builds_no_n_by_n_matrix(tmp_path, monkeypatch):
    """A 20,001-sample trace (50 kHz, 400 ms): the identifiability SVD must not ask for the full
    20,001 x 20,001 U (3.2 GB: what ran out of memory), and its singular values equal numpy's
    computed without U to 1e-12."""
    from twitchfit.inputs.traces import write_trace_csv
    from twitchfit.model.synthetic import synthetic_twitch

    data = tmp_path / "long.csv"
    write_trace_csv(synthetic_twitch(sample_rate_hz=50_000.0, duration_ms=400.0, noise_sd=0.01,
                                     scale=50.0, seed=3), data)
    real_svd = np.linalg.svd
    shapes = []

    def thin_only(matrix, full_matrices=True, **kwargs):
        rows, columns = np.shape(matrix)
        assert not (full_matrices and rows > columns), f"a {rows} x {rows} U would be built"
        shapes.append((rows, columns))
        return real_svd(matrix, full_matrices=full_matrices, **kwargs)

    monkeypatch.setattr(np.linalg, "svd", thin_only)
    found, jacobian = _identifiability_at_start(trace_spec(tmp_path, "long", data))
    assert found["n_data"] == 20_001 and shapes == [(20_001, 4)]
    np.testing.assert_allclose(found["singular_values"], real_svd(jacobian, compute_uv=False),
                               rtol=1e-12, atol=0.0)


# -- the writers are atomic ------------------------------------------------------------------------

def test_a_failing_write_leaves_no_partial_file(capsys, tmp_path, monkeypatch):
    """A CSV writer that dies part-way (disk full) leaves neither the target nor a temporary
    file."""
    import pandas as pd

    def half_then_fail(self, path, *args, **kwargs):
        Path(path).write_text("t,P,C,F\n0,1,", encoding="utf-8")
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr(pd.DataFrame, "to_csv", half_then_fail)
    assert_refused(capsys, tmp_path, ["simulate", "--out", tmp_path / "twitch.csv"],
                   tmp_path / "twitch.csv", "No space left")
    assert list(tmp_path.iterdir()) == []


# -- messages that must not mislead (issue 15 item 10) ---------------------------------------------

def test_an_interrupt_before_sampling_claims_no_chain(capsys, tmp_path, monkeypatch):
    """Ctrl-C during least squares: the message said the chains were kept in out/*.chain.h5, where
    there were none; it now says nothing was kept (exit 130, nothing written)."""
    import twitchfit.fit.pipeline

    def interrupted(*_args, **_kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(twitchfit.fit.pipeline, "fit_least_squares", interrupted)
    spec = features_spec(tmp_path, "stopped", 36.2, 0.5, 58.4, 0.5)
    before = _snapshot(tmp_path)
    status = main(["fit", str(spec), "--out", str(tmp_path / "out"), "--no-progress"])
    line = capsys.readouterr().err.strip()
    assert status == 130 and len(line.splitlines()) == 1, line
    assert "no chain had been sampled yet, so nothing was kept" in line
    assert "--resume" not in line and "chain.h5" not in line
    assert _snapshot(tmp_path) == before


def test_an_output_folder_without_write_permission_is_refused_before_fitting(capsys, tmp_path,
                                                                           monkeypatch):
    """A --out in a folder the user cannot write to was found only when the result was written,
    after least squares and sampling; it is refused first. Root may write anyway, so for root
    ``os.access`` also says no for that folder."""
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    real_access = os.access

    def denied(path, mode, *args, **kwargs):
        if os.path.realpath(path) == str(locked.resolve()) and mode & os.W_OK:
            return False
        return real_access(path, mode, *args, **kwargs)

    if os.geteuid() == 0:
        monkeypatch.setattr(os, "access", denied)
    spec = features_spec(tmp_path, "locked_out", 36.2, 0.5, 58.4, 0.5)
    try:
        assert_refused(capsys, tmp_path, ["fit", spec, "--out", locked / "out", "--no-progress"],
                       "--out", locked / "out", "no permission to create files in")
    finally:
        locked.chmod(0o755)


@pytest.mark.parametrize("url", [
    pytest.param(lambda tmp: f"sqlite:///file:{tmp}/missing.sqlite?uri=true", id="uri-filename"),
    pytest.param(lambda tmp: f"sqlite:///{tmp}/missing.sqlite?mode=ro", id="read-only"),
])
def test_db_list_creates_no_database(capsys, tmp_path, url):
    """``db list`` on a missing SQLite file given as a URI filename created it (and then called it
    "not a twitchfit parameter database"); it is refused like a missing path."""
    assert_refused(capsys, tmp_path, ["db", "list", "--db", url(tmp_path)], "--db",
                   "no database at", "missing.sqlite")


def test_a_read_only_database_is_not_written(capsys, tmp_path, result_dir):
    """``?mode=ro`` was ignored with a warning (pysqlite wants ``uri=true`` too) and the export
    wrote into the read-only database; it is honoured: one line, the file unchanged."""
    import sqlite3

    database = tmp_path / "p.sqlite"
    assert main(["export", str(result_dir), "--db", str(database)]) == 0
    with sqlite3.connect(database) as connection:  # the fit is gone: the export would insert it
        connection.execute("PRAGMA foreign_keys = ON")
        connection.execute("DELETE FROM fits")
    connection.close()
    capsys.readouterr()
    assert_refused(capsys, tmp_path, ["export", result_dir, "--db", f"sqlite:///{database}?mode=ro"],
                   "--db", "?mode=ro", "readonly", "nothing was written")


def test_export_from_an_in_memory_database_writes_the_tables(capsys, tmp_path, result_dir):
    """``export --db sqlite:// --csv DIR`` printed "1 inserted" and then failed: the CSV export
    opened a second, empty in-memory database. One database now serves both: the fits table has the
    one fit."""
    import pandas as pd

    status = main(["export", str(result_dir), "--db", "sqlite://", "--csv", str(tmp_path / "csv")])
    captured = capsys.readouterr()
    assert status == 0, captured.err
    assert "1 inserted" in captured.out and captured.err == ""
    fits = pd.read_csv(tmp_path / "csv" / "fits.csv")
    assert list(fits["name"]) == [json.loads((result_dir / SUMMARY_FILE).read_text())["name"]]


# -- disk full during an HDF5 write (issue 15 item 4) ----------------------------------------------

def _free_bytes(monkeypatch, free: int) -> None:
    """Make ``shutil.disk_usage`` report ``free`` bytes free (a full disk, without filling one)."""
    import collections
    import shutil

    usage = collections.namedtuple("usage", "total used free")
    monkeypatch.setattr(shutil, "disk_usage", lambda _path: usage(10**12, 10**12 - free, free))


def test_a_full_disk_stops_the_chain_checkpoint_before_it_is_written(capsys, tmp_path,
                                                                     monkeypatch):
    """HDF5 on a full disk crashed the process (exit 139) and left ``.NAME.chain.h5.*.partial.h5``;
    the free space is now checked first: one line naming the checkpoint, exit 2, nothing left."""
    spec = features_spec(tmp_path, "full_disk", 36.2, 0.5, 58.4, 0.5, max_steps=200,
                         check_every=100, n_starts=1)
    _free_bytes(monkeypatch, 100_000)
    assert_refused(capsys, tmp_path, ["fit", spec, "--out", tmp_path / "out", "--no-progress"],
                   tmp_path / "out" / "full_disk.chain.h5", "not enough free space",
                   "the chain checkpoint", "0.1 MB are free")


def test_a_full_disk_stops_the_posterior_file_before_it_is_written(tmp_path, monkeypatch):
    """The same for posterior.nc: the result folder is not published and no partial folder is
    left."""
    from twitchfit.errors import DataError

    spec = features_spec(tmp_path, "full_disk_nc", 36.2, 0.5, 58.4, 0.5, max_steps=200,
                         check_every=100, n_starts=1)
    result = run_fit(spec, progress=False)
    out = tmp_path / "out"
    _free_bytes(monkeypatch, 100_000)
    with pytest.raises(DataError, match=r"not enough free space for the posterior file") as caught:
        write_result(result, out)
    assert caught.value.file == str(out / "full_disk_nc" / "posterior.nc")
    assert list(out.iterdir()) == []


@pytest.fixture
def small_disk(tmp_path):
    """A real 1 MB file system (tmpfs) at ``tmp_path/disk``; skipped where it cannot be mounted
    (not root, no mount permission)."""
    import subprocess

    disk = tmp_path / "disk"
    disk.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(disk)],
                             capture_output=True, check=False) if os.geteuid() == 0 else None
    if mounted is None or mounted.returncode != 0:
        pytest.skip("cannot mount a 1 MB tmpfs here")
    yield disk
    subprocess.run(["umount", str(disk)], check=False)


def test_a_fit_onto_a_full_real_disk_is_one_line_and_leaves_nothing(capsys, small_disk):
    """On a real 1 MB disk the chain checkpoint (51 kB of steps at step 100, 20 % more and the
    1 MiB margin: 1.1 MB) does not fit: refused before it is written, nothing left on the disk."""
    spec = features_spec(small_disk.parent, "real_disk", 36.2, 0.5, 58.4, 0.5, max_steps=200,
                         check_every=100, n_starts=1)
    status = main(["fit", str(spec), "--out", str(small_disk / "out"), "--no-progress"])
    line = capsys.readouterr().err.strip()
    assert status == 2 and len(line.splitlines()) == 1, line
    assert "real_disk.chain.h5: not enough free space for the chain checkpoint" in line
    assert list(small_disk.rglob("*")) == []
