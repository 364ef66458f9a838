"""Tests of twitchfit.results.database: export of real result folders, queries, flat exports,
errors.

Three real result folders are made once per module: the shipped frog spec, a copy renamed to a cat
soleus at 37 °C (``max_steps = 3000`` to keep it fast; not converging is fine here), and an
infeasible cat fit whose literature target (t_c 53 ms, t_half 52 ms, spreads 1 ms) lies outside the
reach of the cascade (posterior null). Values in the database are compared with ``summary.json``
read by ``json`` directly, and database contents with a dump made by the standard ``sqlite3`` module
(independent of SQLAlchemy). Floats are stored as IEEE doubles, so they are compared exactly
(tolerance 0).
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import re
import shutil
import sqlite3
import sys
from pathlib import Path

import pandas as pd
import pytest
from sqlalchemy.exc import OperationalError

from twitchfit.errors import DataError
from twitchfit.fit.pipeline import run_fit
from twitchfit.results import database as db
from twitchfit.results.folder import SUMMARY_FILE, find_result_dirs, write_result

FROG_SPEC = Path(__file__).resolve().parents[1] / "fits" / "frog_tibialis_10C.toml"
FROG, CAT, INFEASIBLE = "frog_tibialis_10C", "cat_soleus_37C", "cat_tibialis_37C_infeasible"
LITERATURE_ID = "cat_anterior_tibialis_37c_ruch1965"


def _cat_spec(text: str) -> str:
    text = text.replace(f'name = "{FROG}"', f'name = "{CAT}"')
    text = re.sub(r"\[condition\]\n.*?\n\n",
                  '[condition]\nmuscle = "soleus"\nspecies = "cat"\ntemperature_c = 37.0\n\n',
                  text, flags=re.DOTALL)
    return text.replace("max_steps = 20000", "max_steps = 3000")


def _infeasible_spec(text: str) -> str:
    text = text.replace(f'name = "{FROG}"', f'name = "{INFEASIBLE}"')
    text = re.sub(r"\[condition\]\n.*?\n\n",
                  '[condition]\nmuscle = "anterior tibialis"\nspecies = "Cat"\n'
                  'temperature_c = 37.0\n\n', text, flags=re.DOTALL)
    text = text.replace("t_c = 36.2\nt_c_sd = 0.5\nt_half = 58.4\nt_half_sd = 0.5\n",
                        f'literature = "{LITERATURE_ID}"\nt_c_sd = 1.0\nt_half_sd = 1.0\n')
    assert LITERATURE_ID in text and CAT not in text
    return text


@pytest.fixture(scope="module")
def results(tmp_path_factory) -> dict:
    """``{name: result folder}`` of the three real fits."""
    base = tmp_path_factory.mktemp("database_results")
    text = FROG_SPEC.read_text(encoding="utf-8")
    specs = {FROG: FROG_SPEC}
    for name, make in ((CAT, _cat_spec), (INFEASIBLE, _infeasible_spec)):
        path = base / f"{name}.toml"
        path.write_text(make(text), encoding="utf-8")
        specs[name] = path
    folders = {}
    for name, spec in specs.items():
        folders[name] = write_result(run_fit(spec, progress=False), base / "out")
    return folders


def _summary(folder) -> dict:
    return json.loads((Path(folder) / SUMMARY_FILE).read_text(encoding="utf-8"))


def _dump(path) -> dict:
    """Every table's rows (ordered by rowid) and the schema, read with the sqlite3 module."""
    connection = sqlite3.connect(path)
    try:
        schema = connection.execute(
            "SELECT type, name, sql FROM sqlite_master ORDER BY type, name").fetchall()
        tables = [name for kind, name, _ in schema if kind == "table"]
        out = {"sqlite_master": schema}
        for table in tables:
            out[table] = connection.execute(f'SELECT * FROM "{table}" ORDER BY rowid').fetchall()
        return out
    finally:
        connection.close()


def _copy_result(folder, parent: Path, edit=None, name: str | None = None) -> Path:
    """Copy a result folder's summary into ``parent/<name>/``, optionally editing it."""
    summary = _summary(folder)
    if name is not None:
        summary["name"] = name
    if edit is not None:
        edit(summary)
    target = parent / summary["name"]
    target.mkdir(parents=True, exist_ok=True)
    (target / SUMMARY_FILE).write_text(json.dumps(summary, indent=2), encoding="utf-8")
    return target


@pytest.fixture()
def database(results, tmp_path) -> Path:
    """A fresh SQLite file holding the three fits."""
    path = tmp_path / "params.sqlite"
    report = db.export_results(list(results.values()), path)
    assert report.inserted == (FROG, CAT, INFEASIBLE)
    return path


def _equal_or_both_missing(a, b) -> bool:
    missing_a = a is None or (isinstance(a, float) and math.isnan(a)) or a is pd.NA
    missing_b = b is None or (isinstance(b, float) and math.isnan(b)) or b is pd.NA
    return missing_a and missing_b or (not missing_a and not missing_b and a == b)


# -- the fixtures are what the test needs ----------------------------------------------------------
@pytest.mark.slow
def test_fixture_statuses(results):
    assert _summary(results[FROG])["status"] == "ok"
    assert _summary(results[CAT])["status"] in ("ok", "not_converged")
    infeasible = _summary(results[INFEASIBLE])
    assert infeasible["status"] == "infeasible" and infeasible["posterior"] is None


# -- export ----------------------------------------------------------------------------------------
@pytest.mark.slow
def test_row_counts(results, database):
    dump = _dump(database)
    summaries = [_summary(folder) for folder in results.values()]
    assert len(dump["fits"]) == 3
    assert len(dump["parameters"]) == sum(len(s["parameters"]) for s in summaries)
    assert len(dump["derived"]) == sum(len(set(s["least_squares_derived"]) | set(
        (s["posterior"] or {}).get("derived", {}))) for s in summaries)
    # each features target with f_peak gives three rows (t_c, t_half, f_peak)
    assert len(dump["targets"]) == 3 * 3
    assert dict(dump["schema_meta"])["schema_version"] == str(db.SCHEMA_VERSION)


@pytest.mark.slow
def test_values_equal_summary(results, database):
    for name, folder in results.items():
        raw = (Path(folder) / SUMMARY_FILE).read_bytes()
        summary = json.loads(raw)
        details = db.get_fit(database, name)
        fit = details["fit"].iloc[0]
        assert fit["name"] == name and fit["title"] == summary["title"]
        assert fit["status"] == summary["status"] and bool(fit["feasible"]) == summary["feasible"]
        for key in ("muscle", "species", "temperature_c", "literature"):
            assert _equal_or_both_missing(fit[key], summary["condition"][key]), key
        provenance = summary["provenance"]
        assert fit["spec_sha256"] == provenance["spec_sha256"]
        assert fit["spec_path"] == provenance["spec_path"]
        assert fit["twitchfit_version"] == provenance["twitchfit_version"]
        assert fit["seed"] == provenance["mcmc_seed"]
        assert fit["result_hash"] == hashlib.sha256(raw).hexdigest()
        assert fit["summary_json"] == raw.decode("utf-8")
        assert fit["ls_chisqr"] == summary["least_squares"]["chisqr"]
        assert re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\+00:00", fit["created_at"])

        frame = details["parameters"].set_index("parameter")
        assert list(frame.index) == list(summary["parameters"])  # k1, k2, k3, amplitude
        posterior = summary["posterior"]
        for parameter, entry in summary["parameters"].items():
            row = frame.loc[parameter]
            assert row["unit"] == entry["unit"] and bool(row["vary"]) == entry["vary"]
            assert (row["initial"] == entry["value"]
                    and row["prior"] == entry["prior"]["description"])
            least = summary["least_squares"]["parameters"][parameter]
            assert row["ls_value"] == least["value"]
            assert _equal_or_both_missing(row["ls_stderr"], least["stderr"])
            for statistic in ("mean", "sd", "median", "q05", "q95"):
                expected = (None if posterior is None
                            else posterior["parameters"][parameter][statistic])
                assert _equal_or_both_missing(row[statistic], expected), (name, parameter,
                                                                          statistic)

        frame = details["derived"].set_index("quantity")
        for quantity, value in summary["least_squares_derived"].items():
            assert frame.loc[quantity, "ls_value"] == value
            assert frame.loc[quantity, "unit"] == summary["units"]["derived"][quantity]
            expected = None if posterior is None else posterior["derived"][quantity]["median"]
            assert _equal_or_both_missing(frame.loc[quantity, "median"], expected)

        frame = details["targets"].set_index("quantity")
        target = summary["targets"][0]
        for quantity in ("t_c", "t_half", "f_peak"):
            assert frame.loc[quantity, "value"] == target[quantity]
            assert frame.loc[quantity, "sd"] == target[f"{quantity}_sd"]
            assert frame.loc[quantity, "kind"] == "features"
            assert _equal_or_both_missing(frame.loc[quantity, "literature"], target["literature"])


@pytest.mark.slow
def test_infeasible_has_literature_data_hash(database):
    fit = db.get_fit(database, INFEASIBLE)["fit"].iloc[0]
    assert fit["data_sha256"] == f"literature:{LITERATURE_ID}"
    assert pd.isna(db.get_fit(database, FROG)["fit"].iloc[0]["data_sha256"])


@pytest.mark.slow
def test_reexport_changes_nothing(results, database):
    before = _dump(database)
    report = db.export_results(list(results.values()), database)
    assert report.unchanged == (FROG, CAT, INFEASIBLE)
    assert report.inserted == () and report.replaced == ()
    assert _dump(database) == before  # row counts, ids and created_at all kept
    assert db.format_export_report(report).splitlines()[1] == (f"  unchanged: {FROG}, {CAT}, "
                                                               f"{INFEASIBLE}")


@pytest.mark.slow
def test_refit_replaces_rows(results, database, tmp_path):
    before = _dump(database)
    old = db.get_fit(database, CAT)

    def edit(summary):
        summary["posterior"]["parameters"]["k1"]["median"] *= 1.01
        summary["title"] = "refit"

    refit = _copy_result(results[CAT], tmp_path / "refit", edit)
    report = db.export_results([refit, results[FROG]], database)
    assert report.replaced == (CAT,) and report.unchanged == (FROG,) and report.inserted == ()
    after = _dump(database)
    for table in ("fits", "parameters", "derived", "targets"):
        assert len(after[table]) == len(before[table]), table
    new = db.get_fit(database, CAT)
    assert new["fit"]["fit_id"].iloc[0] == old["fit"]["fit_id"].iloc[0]
    assert new["fit"]["title"].iloc[0] == "refit"
    expected = _summary(refit)["posterior"]["parameters"]["k1"]["median"]
    assert new["parameters"].set_index("parameter").loc["k1", "median"] == expected
    raw = (refit / SUMMARY_FILE).read_bytes()
    assert new["fit"]["result_hash"].iloc[0] == hashlib.sha256(raw).hexdigest()
    # the other fits' rows are untouched
    frog_id = db.get_fit(database, FROG)["fit"]["fit_id"].iloc[0]
    assert [r for r in after["parameters"] if r[1] == frog_id] == [
        r for r in before["parameters"] if r[1] == frog_id]


@pytest.mark.slow
def test_invalid_third_summary_leaves_database_unchanged(results, database, tmp_path):
    before = _dump(database)
    refit = _copy_result(results[CAT], tmp_path / "a", lambda s: s.update(title="refit"))
    new = _copy_result(results[FROG], tmp_path / "b", name="frog_copy")

    def spoil(summary):
        summary["posterior"]["parameters"]["k2"]["median"] = "abc"

    bad = _copy_result(results[FROG], tmp_path / "c", spoil, name="frog_bad")
    with pytest.raises(DataError) as info:
        db.export_results([refit, new, bad], database)
    error = info.value
    assert error.file == str(bad / SUMMARY_FILE)
    assert error.field == "posterior.parameters.k2.median" and error.value == "abc"
    assert "posterior.parameters.k2.median" in error.one_line() and "'abc'" in error.one_line()
    assert _dump(database) == before


@pytest.mark.slow
def test_failure_during_write_rolls_back(results, database, tmp_path, monkeypatch):
    """A database error after two fits were written leaves the database as it was."""
    before = _dump(database)
    folders = [_copy_result(results[FROG], tmp_path / str(i), name=f"copy_{i}") for i in range(3)]
    from twitchfit.results.database import export as export_module

    real = export_module._insert_children
    calls = []

    def failing(connection, fit_id, item):
        calls.append(item.name)
        if len(calls) == 3:
            raise OperationalError("INSERT", {}, Exception("disk I/O error (simulated)"))
        real(connection, fit_id, item)

    monkeypatch.setattr(export_module, "_insert_children", failing)
    with pytest.raises(DataError, match="nothing was written"):
        db.export_results(folders, database)
    assert calls == ["copy_0", "copy_1", "copy_2"]
    assert _dump(database) == before
    calls.clear()
    fresh = tmp_path / "fresh.sqlite"
    with pytest.raises(DataError):
        db.export_results(folders, fresh)
    assert not fresh.exists()  # no empty file is left behind


@pytest.mark.slow
def test_duplicate_names_in_one_export(results, tmp_path):
    copy = _copy_result(results[FROG], tmp_path / "copy")
    with pytest.raises(DataError) as info:
        db.export_results([results[FROG], copy], tmp_path / "x.sqlite")
    assert info.value.field == "name" and info.value.value == FROG
    assert not (tmp_path / "x.sqlite").exists()


@pytest.mark.slow
def test_trace_target_and_fixed_parameter(results, tmp_path):
    """A summary with a trace target and a fixed parameter (hand-edited from a real one)."""
    digest = hashlib.sha256(b"a trace file").hexdigest()

    def edit(summary):
        summary["targets"].append({
            "kind": "trace", "path": "/data/trace.csv", "signal": "force", "noise_sd": None,
            "data": {"source": "/data/trace.csv", "sha256": digest, "unit": "mN"}})
        summary["parameters"]["onset"] = {"value": 2.5, "min": None, "max": None, "vary": False,
                                          "unit": "ms", "prior": None}

    folder = _copy_result(results[FROG], tmp_path / "in", edit, name="with_trace")
    path = tmp_path / "trace.sqlite"
    db.export_results([folder], path)
    details = db.get_fit(path, "with_trace")
    trace = details["targets"].set_index("quantity").loc["trace"]
    assert trace["kind"] == "trace" and trace["target_index"] == 1
    assert trace["path"] == "/data/trace.csv" and trace["sha256"] == digest
    assert trace["unit"] == "mN" and trace["signal"] == "force" and pd.isna(trace["sd"])
    assert trace["sd_origin"] == "fitted"
    assert details["fit"]["data_sha256"].iloc[0] == digest  # one item: the file's own hash
    onset = details["parameters"].set_index("parameter").loc["onset"]
    assert not onset["vary"] and onset["ls_value"] == 2.5 and pd.isna(onset["median"])


def test_data_sha256_rule():
    files = [hashlib.sha256(text).hexdigest() for text in (b"one", b"two")]

    def trace(digest):
        return {"kind": "trace", "data": {"sha256": digest}}

    typed = {"kind": "features", "t_c": 36.2, "literature": None}
    literature = {"kind": "features", "literature": "row_a"}
    assert db.data_sha256({"targets": [typed]}) is None
    assert db.data_sha256({"targets": [typed, trace(files[0])]}) == files[0]
    assert db.data_sha256({"targets": [literature]}) == "literature:row_a"
    combined = hashlib.sha256(f"{files[0]}\n{files[1]}\nliterature:row_a\n".encode()).hexdigest()
    assert db.data_sha256({"targets": [trace(files[0]), trace(files[1]), literature]}) == combined


# -- queries ---------------------------------------------------------------------------------------
@pytest.mark.slow
def test_list_fits_filters(database):
    everything = db.list_fits(database)
    assert list(everything["name"]) == sorted([FROG, CAT, INFEASIBLE])
    assert "summary_json" not in everything.columns
    assert set(db.list_fits(database, species="cat")["name"]) == {CAT, INFEASIBLE}
    assert set(db.list_fits(database, species="CAT")["name"]) == {CAT, INFEASIBLE}
    assert list(db.list_fits(database, species="fro")["name"]) == [FROG]
    assert list(db.list_fits(database, status="infeasible")["name"]) == [INFEASIBLE]
    assert list(db.list_fits(database, muscle="Sole")["name"]) == [CAT]
    assert set(db.list_fits(database, temperature_c=(30, 40))["name"]) == {CAT, INFEASIBLE}
    assert list(db.list_fits(database, temperature_c=10)["name"]) == [FROG]
    assert list(db.list_fits(database, feasible=False)["name"]) == [INFEASIBLE]
    assert db.list_fits(database, species="horse").empty
    with pytest.raises(DataError) as info:
        db.list_fits(database, status="okay")
    assert info.value.field == "status" and "'okay'" in info.value.one_line()


@pytest.mark.slow
def test_parameters_table_long_and_wide(results, database):
    long = db.parameters_table(database, species="cat")
    assert set(long["name"]) == {CAT, INFEASIBLE} and len(long) == 8
    assert {"species", "muscle", "temperature_c", "status", "median", "q05", "prior"} <= set(long)
    only = db.parameters_table(database, statistic="q95", status="ok")
    assert list(only.columns) == ["name", "species", "muscle", "temperature_c", "status",
                                  "parameter", "unit", "q95"]

    wide = db.parameters_table(database, species="cat", wide=True, statistic="median")
    assert list(wide.columns) == ["name", "species", "muscle", "temperature_c", "status",
                                  "k1", "k2", "k3", "amplitude"]
    assert list(wide["name"]) == sorted([CAT, INFEASIBLE])
    cat = wide.set_index("name").loc[CAT]
    medians = _summary(results[CAT])["posterior"]["parameters"]
    for parameter in ("k1", "k2", "k3", "amplitude"):
        assert cat[parameter] == medians[parameter]["median"]
    assert wide.set_index("name").loc[INFEASIBLE, ["k1", "k2", "k3", "amplitude"]].isna().all()
    assert wide.attrs["units"]["k1"] == "1/ms" and wide.attrs["statistic"] == "median"

    least = db.parameters_table(database, wide=True, statistic="ls_value", name=INFEASIBLE)
    expected = _summary(results[INFEASIBLE])["least_squares"]["parameters"]["k3"]["value"]
    assert least["k3"].iloc[0] == expected
    with pytest.raises(DataError) as info:
        db.parameters_table(database, statistic="mode")
    assert info.value.field == "statistic"


@pytest.mark.slow
def test_derived_table(results, database):
    wide = db.derived_table(database, wide=True, statistic="ls_value")
    assert list(wide.columns[5:]) == ["t_c", "t_half", "f_peak", "impulse"]
    frog = wide.set_index("name").loc[FROG]
    assert frog["t_c"] == _summary(results[FROG])["least_squares_derived"]["t_c"]


# -- flat exports ----------------------------------------------------------------------------------
def _assert_frames_equal(read: pd.DataFrame, expected: pd.DataFrame):
    assert list(read.columns) == list(expected.columns)
    assert len(read) == len(expected)
    for column in expected.columns:
        for a, b in zip(read[column].tolist(), expected[column].tolist()):
            if _equal_or_both_missing(a, b):
                continue
            assert str(a) == str(b), (column, a, b)  # CSV booleans read back as text or bool


@pytest.mark.slow
def test_csv_export(database, tmp_path):
    tables = db.read_tables(database)
    paths = db.export_csv(database, tmp_path / "csv")
    assert sorted(p.name for p in paths) == sorted(f"{name}.csv" for name in tables)
    for name, frame in tables.items():
        _assert_frames_equal(pd.read_csv(tmp_path / "csv" / f"{name}.csv"), frame)
    assert "summary_json" not in pd.read_csv(tmp_path / "csv" / "fits.csv").columns


@pytest.mark.slow
def test_parquet_export(database, tmp_path):
    pytest.importorskip("pyarrow")
    tables = db.read_tables(database, include_summary=True)
    db.export_parquet(database, tmp_path / "pq", include_summary=True)
    for name, frame in tables.items():
        pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "pq" / f"{name}.parquet"), frame)


@pytest.mark.slow
def test_parquet_without_pyarrow(database, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "pyarrow", None)  # import pyarrow now raises ImportError
    with pytest.raises(ImportError, match=re.escape('pip install "twitchfit[parquet]"')):
        db.export_parquet(database, tmp_path / "pq")
    assert not (tmp_path / "pq").exists()


@pytest.mark.slow
def test_json_export(results, database, tmp_path):
    path = db.export_json(database, tmp_path / "params.json")
    payload = json.loads(path.read_text(encoding="utf-8"))
    assert isinstance(payload, list) and [f["name"] for f in payload] == sorted(results)
    tables = db.read_tables(database)
    for fit in payload:
        summary = _summary(results[fit["name"]])
        assert fit["species"] == summary["condition"]["species"]
        assert [p["parameter"] for p in fit["parameters"]] == list(summary["parameters"])
        for row in fit["parameters"]:
            expected = summary["least_squares"]["parameters"][row["parameter"]]["value"]
            assert row["ls_value"] == expected
            if summary["posterior"] is None:
                assert row["median"] is None
            else:
                assert (row["median"]
                        == summary["posterior"]["parameters"][row["parameter"]]["median"])
        assert (len(fit["targets"]) == 3
                and len(fit["derived"]) == len(summary["least_squares_derived"]))
    assert sum(len(f["parameters"]) for f in payload) == len(tables["parameters"])
    with_summary = json.loads(db.export_json(database, tmp_path / "full.json",
                                             include_summary=True).read_text(encoding="utf-8"))
    assert with_summary[0]["summary"] == _summary(results[with_summary[0]["name"]])


# -- URLs ------------------------------------------------------------------------------------------
@pytest.mark.slow
def test_plain_path_and_default_url_are_sqlite(results, tmp_path, monkeypatch):
    path = tmp_path / "plain.sqlite"
    db.export_results([results[FROG]], str(path))
    assert path.read_bytes()[:16] == b"SQLite format 3\x00"
    monkeypatch.chdir(tmp_path)
    report = db.export_results([results[FROG]])
    assert (tmp_path / "params.sqlite").is_file() and report.inserted == (FROG,)
    assert list(db.list_fits()["name"]) == [FROG]


@pytest.mark.slow
def test_url_forms(results, database):
    url = f"sqlite:///{database}"
    assert list(db.list_fits(url)["name"]) == list(db.list_fits(database)["name"])
    engine = db.connect("sqlite://")  # in memory: lives as long as the engine
    try:
        report = db.export_results(list(results.values()), engine)
        assert len(report.inserted) == 3
        assert len(db.parameters_table(engine)) == len(db.parameters_table(database))
        assert db.get_fit(engine, FROG)["fit"]["result_hash"].iloc[0] == \
            db.get_fit(url, FROG)["fit"]["result_hash"].iloc[0]
    finally:
        engine.dispose()


# -- errors ----------------------------------------------------------------------------------------
def test_folder_without_summary(tmp_path):
    with pytest.raises(DataError) as info:
        db.export_results([tmp_path], tmp_path / "x.sqlite")
    assert info.value.file == str(tmp_path) and info.value.field == SUMMARY_FILE


@pytest.mark.parametrize("text, field", [
    ("{not json", SUMMARY_FILE),
    ("[1, 2]", "(top level)"),
    ('{"name": "x", "status": "ok", "posterior": NaN}', SUMMARY_FILE),
])
def test_malformed_summary_text(tmp_path, text, field):
    folder = tmp_path / "bad"
    folder.mkdir()
    (folder / SUMMARY_FILE).write_text(text, encoding="utf-8")
    with pytest.raises(DataError) as info:
        db.export_results([folder], tmp_path / "x.sqlite")
    assert info.value.file == str(folder / SUMMARY_FILE) and info.value.field == field


@pytest.mark.slow
@pytest.mark.parametrize("edit, field, value", [
    (lambda s: s.pop("provenance"), "provenance", None),
    (lambda s: s.update(status="done"), "status", "done"),
    (lambda s: s["condition"].update(temperature_c="warm"), "condition.temperature_c", "warm"),
    (lambda s: s["least_squares"]["parameters"]["k1"].update(value=True),
     "least_squares.parameters.k1.value", True),
    (lambda s: s["targets"][0].update(kind="image"), "targets[0].kind", "image"),
])
def test_malformed_summary_fields(results, tmp_path, edit, field, value):
    folder = _copy_result(results[FROG], tmp_path, edit)
    with pytest.raises(DataError) as info:
        db.export_results([folder], tmp_path / "x.sqlite")
    assert info.value.file == str(folder / SUMMARY_FILE)
    assert info.value.field == field and info.value.value == value
    assert field in info.value.one_line()


@pytest.mark.slow
def test_unknown_fit_name(database):
    with pytest.raises(DataError) as info:
        db.get_fit(database, "frog_tibialis_10c")
    assert info.value.field == "name" and info.value.value == "frog_tibialis_10c"
    assert repr(FROG) in info.value.one_line()  # the close match is suggested


@pytest.mark.parametrize("url", ["://nowhere", "nosuchdialect://host/db",
                                 "postgresql://user@host:notaport/db"])
def test_bad_url(url):
    with pytest.raises(DataError) as info:
        db.list_fits(url)
    assert info.value.field == "url"
    assert url.split("://")[0] in info.value.one_line()


def test_missing_or_foreign_database(tmp_path):
    missing = tmp_path / "missing.sqlite"
    with pytest.raises(DataError) as info:
        db.list_fits(missing)
    assert str(missing) in info.value.one_line() and not missing.exists()
    foreign = tmp_path / "foreign.sqlite"
    connection = sqlite3.connect(foreign)
    connection.execute("CREATE TABLE other (x INTEGER)")
    connection.commit()
    connection.close()
    with pytest.raises(DataError, match="not a twitchfit parameter database"):
        db.list_fits(foreign)


@pytest.mark.slow
def test_export_into_missing_folder(results, tmp_path):
    with pytest.raises(DataError) as info:
        db.export_results([results[FROG]], tmp_path / "no" / "such" / "x.sqlite")
    assert info.value.field == "url"


# -- text ------------------------------------------------------------------------------------------
@pytest.mark.slow
def test_format_helpers(database):
    listing = db.format_fit_list(db.list_fits(database))
    for name in (FROG, CAT, INFEASIBLE):
        assert name in listing
    assert "infeasible" in listing and listing.endswith("3 fits")
    assert db.format_fit_list(db.list_fits(database, species="horse")) == "no fits"
    text = db.format_fit(db.get_fit(database, INFEASIBLE))
    assert text.startswith(f"{INFEASIBLE}: ") and LITERATURE_ID in text
    for parameter in ("k1", "k2", "k3", "amplitude", "t_c", "t_half"):
        assert re.search(rf"^\s+{parameter}\s", text, flags=re.MULTILINE), parameter


@pytest.mark.slow
def test_find_result_dirs(results, tmp_path):
    parent = Path(results[FROG]).parent
    assert find_result_dirs(parent) == sorted(Path(p) for p in results.values())
    shutil.copytree(results[FROG], tmp_path / ".hidden")
    (tmp_path / "empty").mkdir()
    assert find_result_dirs(tmp_path) == []


@pytest.mark.slow
def test_infeasible_fit_with_a_posterior_is_exported(results, tmp_path):
    # A target just outside the reachable region, within the tolerance: status infeasible, and the
    # posterior of the closest reachable twitches is sampled. Its statistics are stored like any
    # other.
    def make_infeasible(summary):
        summary["status"] = "infeasible"
        summary["feasible"] = False

    folder = _copy_result(results[FROG], tmp_path, edit=make_infeasible, name="near_boundary")
    path = tmp_path / "params.sqlite"
    report = db.export_results([folder], path)
    assert report.inserted == ("near_boundary",)
    stored = db.get_fit(path, "near_boundary")
    assert stored["fit"]["status"].iloc[0] == "infeasible"
    k3 = stored["parameters"].set_index("parameter").loc["k3"]
    assert k3["median"] == _summary(folder)["posterior"]["parameters"]["k3"]["median"]


@pytest.mark.slow
@pytest.mark.skipif(not os.environ.get("TWITCHFIT_TEST_DATABASE_URL"),
                    reason="set TWITCHFIT_TEST_DATABASE_URL (e.g. "
                           "postgresql+psycopg://user@host/db) to test a server database")
def test_export_to_a_server_database(results, tmp_path):
    url = os.environ["TWITCHFIT_TEST_DATABASE_URL"]
    name = f"server_check_{os.getpid()}"
    folder = _copy_result(results[FROG], tmp_path, name=name)
    first = db.export_results([folder], url)
    again = db.export_results([folder], url)
    assert name in first.inserted and name in again.unchanged
    stored = db.get_fit(url, name)
    k3 = stored["parameters"].set_index("parameter").loc["k3"]
    assert k3["median"] == _summary(folder)["posterior"]["parameters"]["k3"]["median"]


@pytest.mark.slow
def test_export_waits_for_another_writer_instead_of_failing(results, database, tmp_path):
    """The lock order that made two exports fail: another connection reads, then starts writing,
    while the export is under way; it commits only after the export has had the chance to read. A
    deferred BEGIN lets the export take a read lock and then deadlock against the writer ("database
    is locked"); BEGIN IMMEDIATE makes the export wait for the write lock and succeed once the other
    commits."""
    import threading

    other = sqlite3.connect(database, timeout=30.0, isolation_level=None)
    other.execute("BEGIN")
    other.execute("SELECT COUNT(*) FROM fits").fetchone()
    other.execute("UPDATE fits SET title = title")          # holds the write (RESERVED) lock now
    renamed = _copy_result(results[FROG], tmp_path / "more", name="frog_again")
    outcome = {}

    def export():
        try:
            outcome["report"] = db.export_results([renamed], database)
        except Exception as error:  # noqa: BLE001 - the assertion below shows it
            outcome["error"] = error

    worker = threading.Thread(target=export)
    worker.start()
    worker.join(timeout=1.0)
    assert worker.is_alive(), outcome  # waiting for the lock, neither failed nor done
    # with a deferred BEGIN the export would hold a read lock: deadlock here
    other.execute("COMMIT")
    worker.join(timeout=60.0)
    other.close()
    assert "error" not in outcome, outcome.get("error")
    assert outcome["report"].inserted == ("frog_again",)
    with sqlite3.connect(database) as connection:
        assert connection.execute("PRAGMA integrity_check").fetchone() == ("ok",)
        assert connection.execute("SELECT COUNT(*) FROM fits").fetchone() == (4,)


@pytest.fixture(scope="module")
def fixed_parameter_database(tmp_path_factory):
    """A database of two small fits whose k1_star, k2_star and p0 are fixed (0.29, 0.0572, 1.0):
    one cut short (max_steps 100: status not_converged) and one infeasible (t_c 80 ms > t_half
    20 ms, far outside the reachable region: no posterior)."""
    from spec_writers import features_spec

    base = tmp_path_factory.mktemp("fixed_db")
    folders = []
    for name, t_c, t_half in (("fixed_short", 36.2, 58.4), ("fixed_far", 80.0, 20.0)):
        spec = features_spec(base, name, t_c, 0.5, t_half, 0.5, max_steps=100, check_every=100,
                             n_starts=2)
        folders.append(write_result(run_fit(spec, progress=False), base / "out"))
    path = base / "params.sqlite"
    db.export_results(folders, path)
    return path, folders


@pytest.mark.parametrize("statistic,expected", [
    ("median", {"k1_star": 0.29, "k2_star": 0.0572, "p0": 1.0}),
    ("q05", {"k1_star": 0.29, "k2_star": 0.0572, "p0": 1.0}),
    ("ls_value", {"k1_star": 0.29, "k2_star": 0.0572, "p0": 1.0}),
    ("sd", {"k1_star": 0.0, "k2_star": 0.0, "p0": 0.0}),
    ("ls_stderr", {"k1_star": 0.0, "k2_star": 0.0, "p0": 0.0}),
])
def test_wide_table_shows_fixed_parameters_as_their_value(fixed_parameter_database, statistic,
                                                          expected):
    """Issue 16: the wide table left fixed parameters NaN (no posterior statistics are stored for
    them); a fixed parameter's posterior is a point mass at its spec value, so its location
    statistics are that value and its spreads 0, with or without a posterior. Varied ones keep
    summary.json's numbers (NaN where it has none)."""
    path, folders = fixed_parameter_database
    wide = db.parameters_table(path, wide=True, statistic=statistic).set_index("name")
    for name, folder in zip(("fixed_short", "fixed_far"), folders):
        for parameter, value in expected.items():
            assert wide.loc[name, parameter] == value
        summary = json.loads((Path(folder) / SUMMARY_FILE).read_text(encoding="utf-8"))
        if statistic.startswith("ls_"):
            stored = summary["least_squares"]["parameters"]["k1"][statistic[3:]]
        else:
            stored = (summary["posterior"] or {"parameters": {"k1": {statistic: None}}})[
                "parameters"]["k1"][statistic]
        assert (math.isnan(wide.loc[name, "k1"]) if stored is None
                else wide.loc[name, "k1"] == stored)


def test_wide_table_can_leave_out_fits_of_other_statuses(fixed_parameter_database):
    path, _ = fixed_parameter_database
    statuses = dict(db.list_fits(path)[["name", "status"]].values)
    assert statuses == {"fixed_short": "not_converged", "fixed_far": "infeasible"}
    wide = db.parameters_table(path, wide=True, status=("not_converged",))
    assert list(wide["name"]) == ["fixed_short"]
    assert db.parameters_table(path, wide=True, status=("ok",)).empty
