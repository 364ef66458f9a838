"""The noise model of trace targets in the parameter database (table ``trace_noise``, layout 3):
export, queries, flat copies and the upgrades from layouts 1 and 2.

Two short real fits (300 steps; converging does not matter here): the shipped AR(0.9) trace and the
shipped white-noise trace, both with ``noise = "auto"``. Database values are compared exactly with
``summary.json`` read by ``json`` (IEEE doubles, tolerance 0), and database contents with dumps made
by the standard ``sqlite3`` module.
"""
from __future__ import annotations

import json
import shutil
import sqlite3
from pathlib import Path

import pandas as pd
import pytest

from spec_writers import trace_spec
from twitchfit.files import write_json
from twitchfit.fit.pipeline import run_fit
from twitchfit.results import database as db
from twitchfit.results.database.rows import UNRECORDED_NOISE_REASON
from twitchfit.results.folder import SUMMARY_FILE

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "data"
OLD_DATABASE = Path(__file__).parent / "data" / "format1" / "params_0.1.sqlite"
AR1, WHITE = "ar1_trace", "white_trace"


@pytest.fixture(scope="module")
def folders(tmp_path_factory) -> dict:
    base = tmp_path_factory.mktemp("noise_db")
    out = {}
    for name, csv in ((AR1, "synthetic_frog_tibialis_10C_ar1.csv"),
                      (WHITE, "synthetic_frog_tibialis_10C.csv")):
        spec = trace_spec(base, name, DATA / csv, {"window": [0.0, 400.0], "noise": "auto"},
                          max_steps=300, check_every=100)
        folder = base / "out" / name  # summary.json is all an export reads: no figures
        folder.mkdir(parents=True)
        write_json(run_fit(spec, progress=False).summary(), folder / SUMMARY_FILE)
        out[name] = folder
    return out


def _summary(folder) -> dict:
    return json.loads((Path(folder) / SUMMARY_FILE).read_text(encoding="utf-8"))


def _rows(path, table: str) -> list:
    with sqlite3.connect(path) as connection:
        return connection.execute(f"SELECT * FROM {table} ORDER BY 1").fetchall()


@pytest.fixture()
def database(folders, tmp_path) -> Path:
    path = tmp_path / "params.sqlite"
    db.export_results([folders[AR1], folders[WHITE]], path)
    return path


def test_noise_models_are_exported_exactly(folders, database):
    table = db.noise_table(database).set_index("name")
    assert list(table.index) == [AR1, WHITE]
    for name, model in ((AR1, "ar1"), (WHITE, "white")):
        summary = _summary(folders[name])
        noise = summary["targets"][0]["noise"]
        row = table.loc[name]
        assert noise["model"] == model == row["model"]
        assert row["target_index"] == 0 and row["requested"] == "auto"
        assert row["reason"] == noise["reason"]
        assert row["pre_stimulus_lag1"] == noise["pre_stimulus_lag1"]
        assert row["pre_stimulus_n"] == noise["n"] and row["threshold"] == noise["threshold"]
    ar1 = table.loc[AR1]
    summary = _summary(folders[AR1])
    posterior = summary["posterior"]["parameters"]["noise_ar1"]
    assert ar1["ar1_ls_value"] == summary["least_squares"]["parameters"]["noise_ar1"]["value"]
    for key in ("mean", "sd", "median", "q05", "q95"):
        assert ar1[f"ar1_{key}"] == posterior[key]
    assert 0.8 < ar1["ar1_median"] < 0.95  # the shipped trace's coefficient is 0.9
    white = table.loc[WHITE]
    assert all(pd.isna(white[f"ar1_{key}"]) for key in ("ls_value", "mean", "median", "q95"))


def test_noise_table_filters_and_get_fit(database):
    assert list(db.noise_table(database, noise_model="ar1")["name"]) == [AR1]
    assert list(db.noise_table(database, noise_model=["white"])["name"]) == [WHITE]
    assert db.noise_table(database, species="cat").empty
    details = db.get_fit(database, AR1)
    assert list(details["trace_noise"]["model"]) == ["ar1"]
    text = db.format_fit(details)
    assert "noise model ar1, noise_ar1 median" in text


def test_flat_copies_hold_the_noise_table(database, tmp_path):
    written = db.export_csv(database, tmp_path / "csv")
    assert tmp_path / "csv" / "trace_noise.csv" in written
    frame = pd.read_csv(tmp_path / "csv" / "trace_noise.csv")
    assert list(frame["name"]) == [AR1, WHITE] and list(frame["model"]) == ["ar1", "white"]
    payload = json.loads(db.export_json(database, tmp_path / "all.json").read_text("utf-8"))
    assert [fit["trace_noise"][0]["model"] for fit in payload] == ["ar1", "white"]


def test_layout_2_database_is_upgraded_from_its_summaries(database):
    """A layout-2 database (made here by dropping the table and the version) gets ``trace_noise``
    back, row for row, from each fit's stored summary_json."""
    before = _rows(database, "trace_noise")
    assert len(before) == 2
    with sqlite3.connect(database) as connection:
        connection.execute("DROP TABLE trace_noise")
        connection.execute("UPDATE schema_meta SET value = '2' WHERE key = 'schema_version'")
    assert set(db.list_fits(database)["name"]) == {AR1, WHITE}  # reading upgrades
    assert dict(_rows(database, "schema_meta"))["schema_version"] == str(db.SCHEMA_VERSION) == "5"
    assert _rows(database, "trace_noise") == before


def test_layout_3_without_the_table_is_refused(database):
    from twitchfit.errors import DataError

    with sqlite3.connect(database) as connection:
        connection.execute("DROP TABLE trace_noise")
    with pytest.raises(DataError, match="no table 'trace_noise'"):
        db.list_fits(database)


def test_layout_1_database_is_upgraded_and_takes_trace_fits(folders, tmp_path):
    """The twitchfit 0.1 database (no trace fits): upgraded to layout 5 with an empty
    ``trace_noise``, its rows kept; a trace fit exported into it afterwards has its noise row."""
    path = tmp_path / "old.sqlite"
    shutil.copyfile(OLD_DATABASE, path)
    fits_before = _rows(path, "fits")
    assert db.noise_table(path).empty
    assert dict(_rows(path, "schema_meta"))["schema_version"] == "5"
    assert [new[:len(old)] for new, old in zip(_rows(path, "fits"), fits_before)] == fits_before
    db.export_results([folders[AR1]], path)
    assert list(db.noise_table(path)["model"]) == ["ar1"]


def test_summary_without_noise_record_reads_as_white(folders, tmp_path):
    """A trace target without a ``noise`` entry (as twitchfit 0.1 wrote): white, reason says so."""
    folder = tmp_path / "old_trace"
    shutil.copytree(folders[WHITE], folder)
    summary = _summary(folder)
    del summary["targets"][0]["noise"]
    summary["name"] = "old_trace"
    (folder / SUMMARY_FILE).write_text(json.dumps(summary), encoding="utf-8")
    path = tmp_path / "p.sqlite"
    db.export_results([folder], path)
    (row,) = db.noise_table(path).itertuples(index=False)
    assert row.model == "white" and row.reason == UNRECORDED_NOISE_REASON
    assert pd.isna(row.requested) and pd.isna(row.pre_stimulus_lag1)
