"""Tests of twitchfit.results.summary: summary.json format 2, reading 0.1 result folders (format 1),
the inputs fingerprint, and exporting into a database written by twitchfit 0.1.

The fixtures in ``tests/data/format1`` were written by a pristine twitchfit 0.1 install:
``twitchfit fit fits/frog_tibialis_10C.toml`` (ok, with a posterior; only its summary.json is kept,
as posterior.nc is 400 kB) and ``fits/table1_human_soleus_37c_marieb1989.toml`` (infeasible, no
posterior), and ``params_0.1.sqlite`` is ``twitchfit export`` of both into a new database (table
layout 1).
"""
from __future__ import annotations

import hashlib
import json
import shutil
import sqlite3
from pathlib import Path

import pytest

from twitchfit.cli import main
from twitchfit.errors import DataError
from twitchfit.results import database as db
from twitchfit.results.folder import FORMAT_VERSION, SUMMARY_FILE
from twitchfit.results.report import render_report
from twitchfit.results.summary import (
    Summary,
    combined_data_sha256,
    inputs_fingerprint,
    migrate_format1,
    read_summary,
)

DATA = Path(__file__).parent / "data" / "format1"
ROOT = Path(__file__).parent.parent
FROG = "frog_tibialis_10C"
SOLEUS = "table1_human_soleus_37c_marieb1989"
OLD_DATABASE = DATA / "params_0.1.sqlite"


@pytest.fixture
def old_results(tmp_path) -> Path:
    """A copy of the 0.1 result folders (so that reports written into them stay in tmp_path)."""
    root = tmp_path / "results"
    for name in (FROG, SOLEUS):
        shutil.copytree(DATA / name, root / name)
    return root


def _raw(name: str) -> dict:
    return json.loads((DATA / name / SUMMARY_FILE).read_text(encoding="utf-8"))


def _keys(node, found=None) -> set:
    """Every key anywhere in plain JSON."""
    found = set() if found is None else found
    if isinstance(node, dict):
        for key, value in node.items():
            found.add(key)
            _keys(value, found)
    elif isinstance(node, list):
        for value in node:
            _keys(value, found)
    return found


# -- format 1 read as format 2 ---------------------------------------------------------------------
@pytest.mark.parametrize("name", [FROG, SOLEUS])
def test_format1_summary_is_migrated_on_read(name):
    raw = _raw(name)
    assert raw["format_version"] == 1
    summary = read_summary(DATA / name)
    assert isinstance(summary, Summary) and summary.read_format == 1
    assert summary.format_version == FORMAT_VERSION == 2
    written = summary.to_json()
    assert written["format_version"] == 2
    # the duplicates are gone, the kept keys hold the values 0.1 wrote
    assert "seed" not in written["provenance"]
    assert (written["provenance"]["mcmc_seed"] == raw["provenance"]["mcmc_seed"]
            == raw["provenance"]["seed"])
    assert written["provenance"]["least_squares_seed"] == raw["provenance"]["least_squares_seed"]
    for parameter, entry in written["parameters"].items():
        old = raw["parameters"][parameter]["prior"]
        if old is None:
            continue
        assert "describe" not in entry["prior"] and "interval_90" not in entry["prior"]
        assert entry["prior"]["description"] == old["describe"]
        assert [entry["prior"]["q05"], entry["prior"]["q95"]] == old["interval_90"]
    assert "interval_90" not in _keys(written) and "describe" not in _keys(written)
    # everything else is as written
    for key in ("name", "status", "targets", "least_squares", "posterior", "diagnostics",
                "warnings"):
        assert written[key] == raw[key], key


@pytest.mark.parametrize("name", [FROG, SOLEUS])
def test_summary_round_trips_through_json(name):
    summary = read_summary(DATA / name)
    again = Summary.from_json(json.loads(json.dumps(summary.to_json())), "again.json")
    assert again == summary and again.read_format == 2
    assert migrate_format1(summary.to_json()) == summary.to_json() | {"format_version": 2}


def test_typed_fields():
    summary = read_summary(DATA / FROG)
    assert summary.name == FROG and summary.status == "ok" and summary.model == "biomimetic"
    assert summary.condition.species == "frog" and summary.condition.temperature_c == 10.0
    first = next(iter(summary.parameters.values()))
    assert first.prior is not None and first.prior.table()["dist"] == first.prior.dist
    assert first.prior.make("parameters.x.prior", summary.file).dist == first.prior.dist
    assert summary.lookup("targets.0.t_c") == 36.2
    assert summary.lookup("no.such.key", "absent") == "absent"
    infeasible = read_summary(DATA / SOLEUS)
    assert infeasible.status == "infeasible" and infeasible.posterior is None


def test_a_malformed_field_is_one_data_error(tmp_path):
    raw = _raw(FROG)
    raw["condition"]["temperature_c"] = "cold"
    folder = tmp_path / FROG
    folder.mkdir()
    (folder / SUMMARY_FILE).write_text(json.dumps(raw), encoding="utf-8")
    with pytest.raises(DataError) as info:
        read_summary(folder)
    assert info.value.file == str(folder / SUMMARY_FILE)
    assert info.value.field == "condition.temperature_c" and info.value.value == "cold"


# -- reports and exports of 0.1 folders ------------------------------------------------------------
def test_twitchfit_report_of_format1_folders(old_results, capsys):
    from twitchfit.results.report.javascript import shared

    assert main(["report", str(old_results / FROG), str(old_results / SOLEUS)]) == 0
    for name, status in ((FROG, "ok"), (SOLEUS, "infeasible")):
        text = (old_results / name / "report.html").read_text(encoding="utf-8")
        assert f"badge-{status}" in text and 'id="provenance"' in text
        assert text == render_report(old_results / name, shared(1))
    frog = (old_results / FROG / "report.html").read_text(encoding="utf-8")
    # the figures and draws of the 0.1 folder were not kept: the report says so instead of failing
    assert "posterior.nc missing" in frog and "is missing from the result folder" in frog
    # the data-value of a number is the summary's number
    assert 'data-key="targets.0.t_c" data-value="36.2"' in frog
    assert main(["report", "--index", str(old_results)]) == 0
    assert (old_results / "index.html").is_file()


def test_twitchfit_export_of_format1_folders(old_results, tmp_path, capsys):
    database = tmp_path / "x.sqlite"
    assert main(["export", str(old_results), "--db", str(database)]) == 0
    listed = db.list_fits(database)
    assert list(listed["name"]) == sorted([FROG, SOLEUS])
    fit = db.get_fit(database, FROG)["fit"].iloc[0]
    raw = _raw(FROG)
    assert fit["seed"] == raw["provenance"]["mcmc_seed"]
    assert fit["least_squares_seed"] == raw["provenance"]["least_squares_seed"]
    assert fit["summary_format"] == 1
    assert fit["summary_json"] == (DATA / FROG / SUMMARY_FILE).read_text(encoding="utf-8")
    parameters = db.get_fit(database, FROG)["parameters"].set_index("parameter")
    for name, entry in raw["parameters"].items():
        assert parameters.loc[name, "prior"] == entry["prior"]["describe"]
    assert db.get_fit(database, SOLEUS)["fit"].iloc[0]["data_sha256"] == f"literature:{SOLEUS[7:]}"


# -- the database layout ---------------------------------------------------------------------------
def _sqlite_rows(path, table):
    with sqlite3.connect(path) as connection:
        return connection.execute(f"SELECT * FROM {table} ORDER BY 1").fetchall()


def test_export_into_a_0_1_database_upgrades_it_and_keeps_its_rows(old_results, tmp_path):
    database = tmp_path / "old.sqlite"
    shutil.copyfile(OLD_DATABASE, database)
    assert dict(_sqlite_rows(database, "schema_meta"))["schema_version"] == "1"
    before = {table: _sqlite_rows(database, table) for table in ("fits", "parameters", "derived",
                                                                  "targets")}
    copy = old_results / "frog_copy"
    raw = _raw(FROG)
    raw["name"] = "frog_copy"
    copy.mkdir()
    (copy / SUMMARY_FILE).write_text(json.dumps(raw), encoding="utf-8")
    report = db.export_results([copy, old_results / FROG], database)
    assert report.inserted == ("frog_copy",) and report.unchanged == (FROG,)
    assert dict(_sqlite_rows(database,
                             "schema_meta"))["schema_version"] == str(db.SCHEMA_VERSION) == "5"
    after = {table: _sqlite_rows(database, table) for table in before}
    # the old rows are kept, with the new columns filled from their summaries
    old_fits = [row for row in after["fits"] if row[1] in (FROG, SOLEUS)]
    assert len(old_fits) == len(before["fits"]) == 2
    for old, new in zip(before["fits"], old_fits):
        assert new[:len(old)] == old
    frog = db.get_fit(database, FROG)["fit"].iloc[0]
    assert frog["least_squares_seed"] == raw["provenance"]["least_squares_seed"]
    assert frog["summary_format"] == 1
    for table in ("parameters", "derived", "targets"):
        # (layout 4 added targets.temperature_c: the old rows are the new ones' first columns)
        width = len(before[table][0])
        assert set(before[table]) <= {row[:width] for row in after[table]}, table
        assert len(after[table]) > len(before[table]), table


def test_reading_a_0_1_database_upgrades_it(tmp_path):
    database = tmp_path / "old.sqlite"
    shutil.copyfile(OLD_DATABASE, database)
    assert set(db.list_fits(database)["name"]) == {FROG, SOLEUS}
    assert dict(_sqlite_rows(database, "schema_meta"))["schema_version"] == str(db.SCHEMA_VERSION)
    assert not db.parameters_table(database, wide=True).empty


def test_a_newer_database_layout_is_refused(tmp_path):
    database = tmp_path / "new.sqlite"
    shutil.copyfile(OLD_DATABASE, database)
    with sqlite3.connect(database) as connection:
        connection.execute("UPDATE schema_meta SET value = '99' WHERE key = 'schema_version'")
    with pytest.raises(DataError) as info:
        db.list_fits(database)
    assert (info.value.field == "schema_meta.schema_version"
            and "upgrade twitchfit" in info.value.message)


# -- the inputs fingerprint and fit --resume -------------------------------------------------------
def test_combined_data_sha256_rule():
    assert combined_data_sha256([]) is None
    assert combined_data_sha256(["abc"]) == "abc"
    assert (combined_data_sha256(["a", "literature:b"])
            == hashlib.sha256(b"a\nliterature:b\n").hexdigest())
    assert inputs_fingerprint("s", ["a"], "9") == {"spec_sha256": "s", "data_sha256": "a",
                                                   "twitchfit_version": "9"}


def test_resume_refits_a_format1_result(tmp_path):
    """A 0.1 result folder made from the same spec is not up to date: its format is older."""
    from twitchfit import __version__
    from twitchfit.fit.batch import _up_to_date_summary
    from twitchfit.inputs.spec import load_spec
    from twitchfit.results.fingerprint import spec_data_items

    spec = load_spec(ROOT / "fits" / f"{FROG}.toml")
    folder = tmp_path / FROG
    shutil.copytree(DATA / FROG, folder)
    summary = read_summary(folder)
    same_inputs = summary.inputs_fingerprint() == inputs_fingerprint(spec.sha256,
                                                                     spec_data_items(spec),
                                                                     __version__)
    assert _up_to_date_summary(folder, spec) is None
    # with the same inputs, a format-2 copy of the same summary is up to date
    (folder / SUMMARY_FILE).write_text(json.dumps(summary.to_json()), encoding="utf-8")
    kept = _up_to_date_summary(folder, spec)
    assert (getattr(kept, "status", None) == "ok") == same_inputs


def test_a_summary_of_an_unknown_model_renders_with_its_own_names(tmp_path):
    raw = _raw(FROG)
    raw["model"] = "not_registered"
    folder = tmp_path / FROG
    folder.mkdir()
    (folder / SUMMARY_FILE).write_text(json.dumps(raw), encoding="utf-8")
    text = render_report(folder)
    names = list(raw["parameters"])
    positions = [text.index(f"<th>{name}</th>") for name in names]
    assert positions == sorted(positions)  # summary order
    assert "not_registered" in text
    database = tmp_path / "x.sqlite"
    db.export_results([folder], database)
    assert set(db.get_fit(database, FROG)["parameters"]["parameter"]) == set(names)
