"""The one set of rules for numbers a user gives twitchfit.

Spec values, prior arguments, literature cells, trace calibration rows, function arguments and model
parameters are all checked here, by the same rules and with the same messages:

- A number is an ``int`` or a ``float`` (numpy's included). A ``bool`` is not a number, and neither
  is text, even numeric text such as ``"0.1"``; :func:`number_from_text` is the one place text
  (a table cell, a header line) becomes a number.
- A number must be finite; ``positive`` asks for ``> 0`` and ``non_negative`` for ``>= 0``.
- An integer is an ``int`` (numpy's included), never a ``bool`` and never a float such as ``4.0``.

Every failure raises the given :class:`~twitchfit.errors.TwitchfitError` subclass with a one-line
message that names the field and shows the value, e.g. ``spec.toml: targets[0].t_c: must be a
number, got '36.2' (str)``:

======================  =================================================
rule broken             message
======================  =================================================
not a number            ``must be a number, got '36.2' (str)``
not finite              ``must be a finite number, got nan``
not positive            ``must be > 0, got 0.0``
negative                ``must be >= 0, got -1.0``
not an integer          ``must be a positive integer (>= 1), got 2.0 (float)``
integer too small       ``must be an integer >= 2, got 0``
======================  =================================================

An integer's requirement reads ``a positive integer (>= 1)`` (minimum 1), ``a non-negative integer
(>= 0)`` (minimum 0), ``an integer >= n`` or ``an integer``. Array arguments of the model (the hot
paths) are checked vectorised by :func:`number_array` and :func:`check_positive_array`, by the same
rules.

This module depends only on numpy and :mod:`twitchfit.errors`.
"""
from __future__ import annotations

import math
import numbers

import numpy as np

from .errors import SpecError, TwitchfitError


def type_name(value) -> str:
    """The type of ``value`` for a message: ``str``, ``float``, ``NoneType``, ..."""
    return type(value).__name__


def is_number(value) -> bool:
    """Whether ``value`` is a number by the rules of this module (not a bool; maybe not finite).

    A 0-d numpy array of integers or floats counts as the number it holds.
    """
    if isinstance(value, np.ndarray):
        return value.ndim == 0 and value.dtype.kind in "iuf"
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def is_integer(value) -> bool:
    """Whether ``value`` is an integer by the rules of this module (not a bool, not a float)."""
    return isinstance(value, numbers.Integral) and not isinstance(value, (bool, np.bool_))


def _fail(error: type[TwitchfitError], message: str, field, value, file, name):
    text = message if name is None else f"{name} {message}"
    raise error(text, file=file, field=field, value=value)


def check_number(value, field: str | None, *, positive: bool = False, non_negative: bool = False,
                 file=None, error: type[TwitchfitError] = SpecError,
                 name: str | None = None) -> float:
    """Return ``value`` as a finite float, or raise ``error`` naming ``file``, ``field`` and it.

    Parameters
    ----------
    value : object
        The value to check; an int or a float (not a bool, not text).
    field : str or None
        The key, column or argument the value belongs to, named by the error.
    positive : bool
        Require ``value > 0``.
    non_negative : bool
        Require ``value >= 0``.
    file : str or path-like, optional
        The file the value came from, named by the error.
    error : type of TwitchfitError
        The exception raised: :class:`~twitchfit.errors.SpecError` (default),
        :class:`~twitchfit.errors.DataError` or :class:`~twitchfit.errors.ParameterError`.
    name : str, optional
        A name to start the message with (``"sigma must be > 0, got 0.0"``), for messages read
        without the field in front of them.

    Returns
    -------
    float
        ``float(value)``.

    Raises
    ------
    TwitchfitError
        ``error``, if ``value`` is not a number, not finite, or outside the range asked for.
    """
    if not is_number(value):
        _fail(error, f"must be a number, got {value!r} ({type_name(value)})", field, value, file,
              name)
    number = float(value)
    if not math.isfinite(number):
        _fail(error, f"must be a finite number, got {value!r}", field, value, file, name)
    if positive and not number > 0.0:
        _fail(error, f"must be > 0, got {value!r}", field, value, file, name)
    if non_negative and not number >= 0.0:
        _fail(error, f"must be >= 0, got {value!r}", field, value, file, name)
    return number


def integer_requirement(minimum: int | None) -> str:
    """What :func:`check_integer` asks for, in words: ``"a positive integer"``, ..."""
    if minimum is None:
        return "an integer"
    if minimum == 1:
        return "a positive integer (>= 1)"
    if minimum == 0:
        return "a non-negative integer (>= 0)"
    return f"an integer >= {minimum}"


def check_integer(value, field: str | None, *, minimum: int | None = None, file=None,
                  error: type[TwitchfitError] = SpecError, name: str | None = None) -> int:
    """Return ``value`` as an int, or raise ``error`` naming ``file``, ``field`` and it.

    Parameters
    ----------
    value : object
        The value to check; an int (not a bool, not a float such as ``4.0``).
    field : str or None
        The key or argument the value belongs to.
    minimum : int, optional
        The smallest value allowed.
    file, error, name
        As for :func:`check_number`.

    Returns
    -------
    int
        ``int(value)``.

    Raises
    ------
    TwitchfitError
        ``error``, if ``value`` is not an integer or is below ``minimum``.
    """
    requirement = integer_requirement(minimum)
    if not is_integer(value):
        _fail(error, f"must be {requirement}, got {value!r} ({type_name(value)})", field, value,
              file, name)
    if minimum is not None and value < minimum:
        _fail(error, f"must be {requirement}, got {value!r}", field, value, file, name)
    return int(value)


def parse_number(text) -> float | None:
    """The finite number ``text`` spells (white space around it ignored), else None.

    The one rule by which text becomes a number; :func:`number_from_text` adds the error.
    """
    number = _float_or_none(text)
    return number if number is not None and math.isfinite(number) else None


def _float_or_none(text) -> float | None:
    """``float(text)`` (maybe infinite or NaN), or None where the text is not a number."""
    try:
        return float(str(text).strip())
    except ValueError:
        return None


def number_from_text(text, field: str | None, *, positive: bool = False, file=None,
                     error: type[TwitchfitError] = SpecError, what: str = "a number",
                     value=None) -> float:
    """Parse text (a table cell, a header value) as a finite number, by the rules of this module.

    Parameters
    ----------
    text : str
        The text, e.g. ``"36.2"``; surrounding white space is ignored.
    field : str or None
        The column, row or key the text belongs to.
    positive : bool
        Require the number to be ``> 0``.
    file, error
        As for :func:`check_number`.
    what : str
        What the text must be, for the message (``"a number or empty"``).
    value : object, optional
        The value the error carries (default: ``text``).

    Returns
    -------
    float

    Raises
    ------
    TwitchfitError
        ``error``, if the text is not a number, the number is not finite or (``positive``) not
        above 0. The message shows the text as written.
    """
    shown = text if value is None else value
    number = _float_or_none(text)
    if number is None:
        _fail(error, f"must be {what}, got {text!r}", field, shown, file, None)
    if not math.isfinite(number):
        _fail(error, f"must be a finite number, got {text!r}", field, shown, file, None)
    if positive and not number > 0.0:
        _fail(error, f"must be > 0, got {text!r}", field, shown, file, None)
    return number


def number_array(value, field: str | None, *, error: type[TwitchfitError] = SpecError,
                 file=None) -> np.ndarray:
    """``value`` as a float64 array: numbers only, by the rules of this module.

    Text (even numeric text such as ``"0.1"``), booleans and arrays of them are refused, as is an
    object array holding anything but numbers. Finiteness is not checked here.

    Parameters
    ----------
    value : float or array_like
        A number or an array of numbers.
    field : str or None
        The argument the value belongs to.
    error, file
        As for :func:`check_number`.

    Returns
    -------
    ndarray of float64

    Raises
    ------
    TwitchfitError
        ``error``, if ``value`` is not a number or an array of numbers.
    """
    kind = np.asarray(value).dtype.kind
    refused = isinstance(value, (str, bytes, bool, np.bool_)) or kind in "USOb"
    if refused and not (kind == "O" and _all_numbers(value)):
        raise error(f"must be a number, got {value!r}", file=file, field=field, value=value)
    try:
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise error(f"must be a number, got {value!r}", file=file, field=field,
                    value=value) from None


def _all_numbers(value) -> bool:
    return all(is_number(item) for item in np.asarray(value, dtype=object).ravel())


def not_positive_message(value: float, unit: str | None = None) -> str:
    """The message for an array element that is not a finite positive number (``unit``: "ms")."""
    of_unit = "" if unit is None else f" of {unit}"
    return f"must be a finite positive number{of_unit}, got {value!r}"


def check_positive_array(value, field: str | None, *, unit: str | None = None,
                         error: type[TwitchfitError] = SpecError, file=None) -> np.ndarray:
    """``value`` as a float64 array of finite positive numbers (vectorised; for the model's inputs).

    Parameters
    ----------
    value : float or array_like
        A number or an array of numbers.
    field : str or None
        The argument the value belongs to.
    unit : str, optional
        The unit the message names (``"must be a finite positive number of ms"``).
    error, file
        As for :func:`check_number`.

    Returns
    -------
    ndarray of float64
        The values, of ``value``'s shape.

    Raises
    ------
    TwitchfitError
        ``error``, if ``value`` is not a number or an array of numbers (:func:`number_array`), or an
        element is not finite or not above 0; the message shows the first such element.
    """
    array = number_array(value, field, error=error, file=file)
    bad = ~(np.isfinite(array) & (array > 0.0))
    if bad.any():
        first = float(array[bad].flat[0]) if array.ndim else float(array)
        raise error(not_positive_message(first, unit), file=file, field=field, value=first)
    return array
