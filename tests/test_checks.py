"""Tests of twitchfit.checks, the one set of number rules: what is a number, and the messages."""
from __future__ import annotations

import math

import numpy as np
import pytest

from twitchfit.checks import (
    check_integer,
    check_number,
    check_positive_array,
    number_array,
    number_from_text,
    parse_number,
)
from twitchfit.errors import DataError, ParameterError, SpecError


@pytest.mark.parametrize("value", [1, 2.5, -3.0, np.float64(0.1), np.int64(7), np.array(4.0)])
def test_numbers_pass_as_floats(value):
    number = check_number(value, "x")
    assert isinstance(number, float) and number == float(value)


@pytest.mark.parametrize("value, text", [
    ("0.1", "must be a number, got '0.1' (str)"),
    (True, "must be a number, got True (bool)"),
    (None, "must be a number, got None (NoneType)"),
    ([1.0], "must be a number, got [1.0] (list)"),
    (math.nan, "must be a finite number, got nan"),
    (-math.inf, "must be a finite number, got -inf"),
])
def test_non_numbers_are_refused_with_one_message(value, text):
    with pytest.raises(SpecError) as caught:
        check_number(value, "targets[0].t_c", file="spec.toml")
    assert caught.value.one_line() == f"spec.toml: targets[0].t_c: {text}"
    assert caught.value.field == "targets[0].t_c" and caught.value.file == "spec.toml"


def test_ranges_and_error_class():
    assert check_number(0.0, "x", non_negative=True) == 0.0
    with pytest.raises(ParameterError, match=r"must be > 0, got 0\.0"):
        check_number(0.0, "x", positive=True, error=ParameterError)
    with pytest.raises(DataError, match=r"must be >= 0, got -1"):
        check_number(-1, "x", non_negative=True, error=DataError)
    with pytest.raises(SpecError, match=r"^sigma: sigma must be > 0, got 0\.0$"):
        check_number(0.0, "sigma", positive=True, name="sigma")


@pytest.mark.parametrize("value, minimum, text", [
    (4.0, 1, "must be a positive integer (>= 1), got 4.0 (float)"),
    (0, 1, "must be a positive integer (>= 1), got 0"),
    (-1, 0, "must be a non-negative integer (>= 0), got -1"),
    (1, 2, "must be an integer >= 2, got 1"),
    (True, None, "must be an integer, got True (bool)"),
    ("16", None, "must be an integer, got '16' (str)"),
])
def test_integers(value, minimum, text):
    with pytest.raises(SpecError) as caught:
        check_integer(value, "n", minimum=minimum)
    assert caught.value.message == text
    assert check_integer(np.int64(3), "n", minimum=1) == 3


def test_text_becomes_a_number_by_one_rule():
    assert parse_number(" 36.2 ") == 36.2
    assert parse_number("inf") is None and parse_number("52 ms") is None
    assert number_from_text("1e3", "c", error=DataError) == 1000.0
    with pytest.raises(DataError, match=r"c: must be a number or empty, got '52 ms'$"):
        number_from_text("52 ms", "c", error=DataError, what="a number or empty")
    with pytest.raises(DataError, match=r"must be a finite number, got 'nan'"):
        number_from_text("nan", "c", error=DataError)


def test_arrays_share_the_rules():
    assert number_array([1, 2.5], "t").dtype == np.float64
    assert number_array(np.array([1.0, 2.0], dtype=object), "t").tolist() == [1.0, 2.0]
    for bad in ("0.1", True, np.array([True]), np.array(["1"]), np.array([1.0, "a"], dtype=object)):
        with pytest.raises(ParameterError, match="must be a number"):
            number_array(bad, "k1", error=ParameterError)
    with pytest.raises(ParameterError, match=r"must be a finite positive number of ms, got -2\.0"):
        check_positive_array([1.0, -2.0, 0.0], "t_c", unit="ms", error=ParameterError)
    np.testing.assert_array_equal(check_positive_array(2.0, "k1"), np.array(2.0))
