"""Tests of the shipped literature table (Table 1 of the paper) and its loader.

The expected numbers below were typed by hand from Table 1 of the paper text. They were not taken
from the CSV, so the tests check the transcription independently.
"""
from __future__ import annotations

import csv
import importlib.resources
import math
import re

import numpy as np
import pytest

from twitchfit.errors import DataError
from twitchfit.inputs.literature import (
    COMPUTED_COLUMNS,
    REQUIRED_COLUMNS,
    get_literature_row,
    load_literature,
)

SUN = "frog_anterior_tibialis_rana_temporaria_2_4c_sun1996"
CAT_TA = "cat_anterior_tibialis_37c_ruch1965"

#: Minimum t_half/t_c of the cascade, derived by hand (three equal rates: F ~ t^2 exp(-t), peak at
#: 2, half point tau_h = 4.15592...; (tau_h - 2) / 2). Truncated to 6 digits, so comparisons near it
#: allow 1e-5.
MINIMUM_RATIO = 1.07796

#: (t_c, t_c spread, t_half, t_half spread) in ms, as printed in Table 1, in table order; None =
#: none.
PAPER_TIMES = {
    CAT_TA: (53, None, 52, None),
    "frog_anterior_tibialis_rana_esculenta_4p5c_cecchi1984": (101.54, 4.62, 143.08, 4.62),
    SUN: (73.2, 2.1, 180.0, 10.6),
    "frog_anterior_tibialis_20c_cannell1984": (24.0, 2.0, 18.0, 2.0),
    "frog_anterior_tibialis_rana_temporaria_5_6c_haugen1987": (72.73, 3.6, 127.28, 3.6),
    "human_first_dorsal_interosseus_37c_milnerbrown1973": (45, None, 25, None),
    "rat_edl_27c_posterino2000": (33.33, None, 46.67, None),
    "human_extraocular_37c_marieb1989": (3.80, 0.63, 2.53, 0.63),
    "cat_flexor_digitorum_longus_37c_hatcher1985": (23.3, 3.8, 14.7, 3.9),
    "human_gastrocnemius_37c_marieb1989": (12.66, 0.63, 10.76, 0.63),
    "cat_peroneus_longus_slow_37_38c_kernell1983": (29.6, 5.8, 39.8, 9.1),
    "cat_peroneus_longus_ff_37_38c_kernell1983": (17.4, 2, 17.7, 3.2),
    "cat_peroneus_longus_fr_37_38c_kernell1983": (19.5, 2.9, 20.9, 3.3),
    "cat_peroneus_longus_37_38c_kernell1987": (23, 2, 17, 2),
    "frog_sartorius_0c_carlson1974": (76.47, None, 41.18, None),
    "frog_sartorius_0c_mcmahon1984": (187.3, 2.5, 268.3, 2.5),
    "cat_soleus_37c_hatcher1985": (73.4, 6.2, 84.2, 8.6),
    "human_soleus_37c_marieb1989": (41.14, 0.63, 34.18, 0.63),
}

#: Rows whose printed t_half/t_c is at least 1.07796, worked out by hand from the printed times.
#: 143.08/101.54 = 1.409, 180.0/73.2 = 2.459, 127.28/72.73 = 1.750, 46.67/33.33 = 1.400,
#: 39.8/29.6 = 1.345, 268.3/187.3 = 1.432, 84.2/73.4 = 1.147. All the others are below it; the
#: closest is the fast fatigue-resistant PerL unit, 20.9/19.5 = 1.0718.
REACHABLE = {
    "frog_anterior_tibialis_rana_esculenta_4p5c_cecchi1984", SUN,
    "frog_anterior_tibialis_rana_temporaria_5_6c_haugen1987", "rat_edl_27c_posterino2000",
    "cat_peroneus_longus_slow_37_38c_kernell1983", "frog_sartorius_0c_mcmahon1984",
    "cat_soleus_37c_hatcher1985",
}


@pytest.fixture(scope="module")
def table():
    return load_literature()


@pytest.fixture(scope="module")
def rows():
    """The shipped CSV as raw text rows (header, data rows), for writing broken copies."""
    text = (importlib.resources.files("twitchfit.data") / "literature_table1.csv").read_text(
        encoding="utf-8")
    parsed = list(csv.reader(text.splitlines()))
    return parsed[0], parsed[1:]


def write_csv(path, header, data):
    with open(path, "w", encoding="utf-8", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(header)
        writer.writerows(data)
    return path


def broken_copy(tmp_path, rows, row_index, column, value):
    """Write the shipped CSV with one cell changed, return the path."""
    header, data = rows
    data = [list(row) for row in data]
    data[row_index][header.index(column)] = value
    return write_csv(tmp_path / "broken.csv", header, data)


# --- package data and schema ---------------------------------------------------------------------

def test_csv_is_package_data():
    resource = importlib.resources.files("twitchfit.data") / "literature_table1.csv"
    assert resource.is_file()
    assert resource.read_text(encoding="utf-8").startswith("id,muscle,species,")
    readme = importlib.resources.files("twitchfit.data") / "README.md"
    assert "literature_table1.csv" in readme.read_text(encoding="utf-8")


def test_schema(table):
    assert len(table) == 18
    assert table["id"].is_unique
    assert all(re.fullmatch(r"[a-z0-9][a-z0-9_-]*", row_id) for row_id in table["id"])
    for column in REQUIRED_COLUMNS + COMPUTED_COLUMNS:
        assert column in table.columns, column
    for column in ("t_c_ms", "t_half_ms", "t_c_sd_ms", "f_peak", "temp_min_c", "ratio"):
        assert table[column].dtype == np.float64, column
    assert table["in_vivo"].dtype == bool
    assert table["feasible"].dtype == bool
    assert (table["t_c_ms"] > 0).all() and (table["t_half_ms"] > 0).all()
    assert (table["temp_min_c"] <= table["temp_max_c"]).all()
    assert list(table["id"]) == list(PAPER_TIMES)  # the paper's order
    # Every source number resolves to a reference text mentioning the first author's name in the id.
    for row_id, source in zip(table["id"], table["source"]):
        author = re.search(r"_([a-z]+)\d{4}$", row_id).group(1)
        assert author in source.lower().replace("-", ""), row_id


def test_times_match_the_paper(table):
    for row_id, (t_c, sd_c, t_half, sd_h) in PAPER_TIMES.items():
        row = table.set_index("id").loc[row_id]
        assert row["t_c_ms"] == t_c and row["t_half_ms"] == t_half, row_id
        for column, expected in (("t_c_sd_ms", sd_c), ("t_half_sd_ms", sd_h)):
            if expected is None:
                assert math.isnan(row[column]), (row_id, column)
            else:
                assert row[column] == expected, (row_id, column)


def test_spot_checks_against_the_paper(table):
    sun = get_literature_row(SUN, table)
    assert (sun["t_c_ms"], sun["t_c_sd_ms"], sun["t_half_ms"], sun["t_half_sd_ms"]) == (
        73.2, 2.1, 180.0, 10.6)
    assert (sun["temp_min_c"], sun["temp_max_c"], sun["temp_mid_c"]) == (2, 4, 3)
    assert (sun["f_peak"], sun["f_peak_sd"], sun["f_peak_unit"]) == (0.67, 0.02, "F_0")
    assert sun["species"] == "Frog (Rana temporaria)" and sun["genus_species"] == "Rana temporaria"
    assert sun["source_number"] == 13 and sun["source"].startswith("Y.B. Sun, F. Lou, A.P. Edman")
    assert sun["notes"] == "2–4°C; F_0 = max tetanic force"
    assert not sun["in_vivo"]

    cat = get_literature_row(CAT_TA, table)
    assert (cat["fast_fraction"], cat["slow_fraction"]) == (0.81, 0.19)
    assert math.isnan(cat["f_peak"]) and cat["f_peak_unit"] == ""
    assert (cat["temp_min_c"], cat["temp_max_c"]) == (37, 37)

    edl = get_literature_row("rat_edl_27c_posterino2000", table)
    assert (edl["temp_min_c"], edl["temp_max_c"]) == (25, 29)  # printed 27 ± 2 °C
    assert "25–29" in edl["transcription_notes"]
    assert edl["fast_fraction"] == pytest.approx(0.97, abs=1e-12)  # 59% FOG + 38% FG
    assert edl["slow_fraction"] == pytest.approx(0.03, abs=1e-12)  # 3% SO
    assert (edl["f_peak"], edl["f_peak_unit"]) == (0.275, "mN")

    assert get_literature_row("frog_anterior_tibialis_20c_cannell1984",
                              table)["f_peak_unit"] == "mg"
    assert get_literature_row("cat_soleus_37c_hatcher1985", table)["f_peak_unit"] == "N"
    assert get_literature_row("human_first_dorsal_interosseus_37c_milnerbrown1973",
                              table)["f_peak_unit"] == "g"
    slow_unit = get_literature_row("cat_peroneus_longus_slow_37_38c_kernell1983", table)
    assert math.isnan(slow_unit["fast_fraction"]) and math.isnan(slow_unit["slow_fraction"])
    assert slow_unit["f_peak_unit"] == ""  # printed without a unit
    human_soleus = get_literature_row("human_soleus_37c_marieb1989", table)
    assert human_soleus["slow_fraction"] == 0.80 and math.isnan(human_soleus["fast_fraction"])
    assert get_literature_row("frog_anterior_tibialis_rana_esculenta_4p5c_cecchi1984",
                              table)["temp_mid_c"] == 4.5
    assert sorted(table.loc[table["in_vivo"], "id"]) == sorted(
        ["human_first_dorsal_interosseus_37c_milnerbrown1973", "human_extraocular_37c_marieb1989",
         "human_gastrocnemius_37c_marieb1989", "human_soleus_37c_marieb1989"])


# --- feasibility flags ---------------------------------------------------------------------------

def test_feasible_flags_match_hand_derivation(table):
    for row in table.itertuples():
        t_c, _, t_half, _ = PAPER_TIMES[row.id]
        assert row.ratio == pytest.approx(t_half / t_c, rel=1e-12)
        assert (t_half / t_c >= MINIMUM_RATIO) == (row.id in REACHABLE), row.id
        assert row.feasible == (row.id in REACHABLE), row.id
    assert int((~table["feasible"]).sum()) == 11
    assert not get_literature_row(CAT_TA, table)["feasible"]  # 52 / 53 = 0.981
    assert get_literature_row(SUN, table)["feasible"]  # 180.0 / 73.2 = 2.459


def test_closest_pair_and_distance(table):
    # Feasible rows: the pair itself and distance 0.
    sun = get_literature_row(SUN, table)
    assert (sun["closest_t_c_ms"], sun["closest_t_half_ms"], sun["distance_sd"]) == (73.2, 180.0, 0)
    # Cannell & Allen, 24.0 ± 2.0 / 18.0 ± 2.0: in spread units (12, 9), distance to the line
    # v = m u with m = 1.07796 * 2.0 / 2.0 is |m*12 - 9| / hypot(1, m) = 2.6765.
    cannell = get_literature_row("frog_anterior_tibialis_20c_cannell1984", table)
    slope = MINIMUM_RATIO
    assert cannell["distance_sd"] == pytest.approx(abs(slope * 12 - 9) / math.hypot(1, slope),
                                                   rel=1e-5)
    assert cannell["closest_t_half_ms"] / cannell["closest_t_c_ms"] == pytest.approx(MINIMUM_RATIO,
                                                                                    rel=1e-5)
    # Without spreads (cat anterior tibialis 53 / 52) both times move by the same factor
    # sqrt(1.07796 / (52/53)) and no distance in spreads exists.
    cat = get_literature_row(CAT_TA, table)
    factor = math.sqrt(MINIMUM_RATIO / (52 / 53))
    assert math.isnan(cat["distance_sd"])
    assert cat["closest_t_c_ms"] == pytest.approx(53 / factor, rel=1e-5)
    assert cat["closest_t_half_ms"] == pytest.approx(52 * factor, rel=1e-5)


def test_latency_needed_columns(table):
    # Hand-derived: the cat anterior tibialis (53 / 52 ms, no spreads) needs 53 - 52 / 1.07796 =
    # 4.7608 ms; Cannell & Allen (24.0 +- 2.0 / 18.0 +- 2.0) 24 - 18 / 1.07796 = 7.3018 ms, and
    # within 2 spreads 7.3018 - 2 hypot(2.0, 2.0 / 1.07796) = 1.8457 ms.
    cat = get_literature_row(CAT_TA, table)
    assert cat["latency_needed_ms"] == pytest.approx(4.7608, abs=1e-3)
    assert math.isnan(cat["latency_needed_2sd_ms"])
    cannell = get_literature_row("frog_anterior_tibialis_20c_cannell1984", table)
    assert cannell["latency_needed_ms"] == pytest.approx(7.3018, abs=1e-3)
    assert cannell["latency_needed_2sd_ms"] == pytest.approx(1.8457, abs=1e-3)
    # Reachable rows need none; every unreachable one needs some, and less within 2 spreads.
    assert (table.loc[table["feasible"], "latency_needed_ms"] == 0.0).all()
    unreachable = table.loc[~table["feasible"]]
    assert (unreachable["latency_needed_ms"] > 0.0).all()
    assert (unreachable["latency_needed_ms"] < unreachable["t_c_ms"]).all()
    within = unreachable["latency_needed_2sd_ms"].dropna()
    assert (within <= unreachable.loc[within.index, "latency_needed_ms"]).all()
    # With that latency subtracted, every row lies on or above the boundary.
    ratio = table["t_half_ms"] / (table["t_c_ms"] - table["latency_needed_ms"])
    assert (ratio >= MINIMUM_RATIO * (1 - 1e-5)).all()


# --- schema check rejects broken files ------------------------------------------------------------

def assert_names(error: DataError, path, column, value):
    text = str(error)
    assert str(path) in text
    assert column in text
    assert repr(value) in text or str(value) in text
    assert error.file == str(path)
    assert error.field is not None and column in error.field


def test_rejects_missing_column(tmp_path, rows):
    header, data = rows
    keep = [i for i, name in enumerate(header) if name != "t_half_ms"]
    path = write_csv(tmp_path / "missing.csv", [header[i] for i in keep],
                     [[row[i] for i in keep] for row in data])
    with pytest.raises(DataError, match="missing required column") as caught:
        load_literature(path)
    assert str(path) in str(caught.value) and caught.value.field == "t_half_ms"


def test_rejects_negative_contraction_time(tmp_path, rows):
    path = broken_copy(tmp_path, rows, 2, "t_c_ms", "-73.2")
    with pytest.raises(DataError, match="positive") as caught:
        load_literature(path)
    assert_names(caught.value, path, "t_c_ms", "-73.2")
    assert SUN in caught.value.field and "line 4" in caught.value.field


def test_rejects_non_numeric_value(tmp_path, rows):
    path = broken_copy(tmp_path, rows, 0, "t_half_ms", "52 ms")
    with pytest.raises(DataError, match="must be a number") as caught:
        load_literature(path)
    assert_names(caught.value, path, "t_half_ms", "52 ms")
    assert CAT_TA in caught.value.field


def test_rejects_duplicate_id(tmp_path, rows):
    path = broken_copy(tmp_path, rows, 5, "id", SUN)
    with pytest.raises(DataError, match="duplicate id") as caught:
        load_literature(path)
    assert_names(caught.value, path, "id", SUN)
    assert "line 4" in str(caught.value)  # where the id first appears


@pytest.mark.parametrize("column, value, message", [
    ("id", "Cat Soleus", "lowercase"),
    ("id", "cat/soleus", "lowercase"),
    ("id", "", "lowercase"),
    ("t_half_ms", "", "positive"),
    ("t_c_sd_ms", "-2.1", "non-negative"),
    ("t_c_ms", "inf", "finite"),
    ("slow_fraction", "1.5", r"\[0, 1\]"),
    ("fast_fraction", "0.9", "exceeds 1"),  # cat anterior tibialis: 0.9 + 0.19
    ("temp_min_c", "40", "must not exceed"),
    ("temp_max_c", "", "both"),
    ("in_vivo", "yes", "true or false"),
    ("source_number", "eleven", "reference number"),
])
def test_rejects_bad_cells(tmp_path, rows, column, value, message):
    path = broken_copy(tmp_path, rows, 0, column, value)
    with pytest.raises(DataError, match=message) as caught:
        load_literature(path)
    field = "slow_fraction" if message == "exceeds 1" else column
    assert_names(caught.value, path, field, value if message != "exceeds 1" else "0.19")


def test_rejects_computed_column_in_input(tmp_path, rows):
    header, data = rows
    path = write_csv(tmp_path / "with_ratio.csv", header + ["ratio"], [row + ["1"] for row in data])
    with pytest.raises(DataError, match="computed on load") as caught:
        load_literature(path)
    assert caught.value.field == "ratio"


def test_rejects_unreadable_files(tmp_path, rows):
    with pytest.raises(DataError, match="not found") as caught:
        load_literature(tmp_path / "absent.csv")
    assert "absent.csv" in str(caught.value)
    empty = tmp_path / "empty.csv"
    empty.write_text("", encoding="utf-8")
    with pytest.raises(DataError, match="empty"):
        load_literature(empty)
    header_only = write_csv(tmp_path / "header.csv", rows[0], [])
    with pytest.raises(DataError, match="no rows"):
        load_literature(header_only)
    latin = tmp_path / "latin1.csv"
    latin.write_bytes("id\n37\xb0C\n".encode("latin-1"))
    with pytest.raises(DataError, match="UTF-8"):
        load_literature(latin)


def test_user_csv_round_trip(tmp_path, rows):
    header, data = rows
    path = write_csv(tmp_path / "two.csv", header, data[:2])
    table = load_literature(str(path))
    assert list(table["id"]) == [CAT_TA, "frog_anterior_tibialis_rana_esculenta_4p5c_cecchi1984"]
    assert table.attrs["file"] == str(path)
    assert list(table["feasible"]) == [False, True]


# --- get_literature_row ---------------------------------------------------------------------------

def test_get_row_returns_named_series(table):
    row = get_literature_row(SUN)
    assert row.name == SUN and row["id"] == SUN and row["source_number"] == 13


def test_get_row_unknown_id_lists_nearest(table):
    with pytest.raises(DataError, match="unknown literature row id") as caught:
        get_literature_row("frog_anterior_tibialis_sun1996", table)
    error = caught.value
    assert error.field == "id" and error.value == "frog_anterior_tibialis_sun1996"
    assert SUN in str(error)
    with pytest.raises(DataError) as caught:
        get_literature_row("cat_soleus", table)
    assert "cat_soleus_37c_hatcher1985" in str(caught.value)


def test_get_row_rejects_non_string_id(table):
    with pytest.raises(DataError, match="must be a string"):
        get_literature_row(13, table)


def test_literature_command_prints_the_latency(capsys):
    import json

    from twitchfit.cli.main import main

    assert main(["literature"]) == 0
    out = capsys.readouterr().out
    assert "latency_needed_ms" in out and "latency_needed_2sd_ms" in out
    assert main(["literature", "--json"]) == 0
    records = {record["id"]: record for record in json.loads(capsys.readouterr().out)}
    assert records[CAT_TA]["latency_needed_ms"] == pytest.approx(4.7608, abs=1e-3)
    assert records[CAT_TA]["latency_needed_2sd_ms"] is None
    assert records[SUN]["latency_needed_ms"] == 0.0
