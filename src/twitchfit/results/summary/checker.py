"""Typed access to the fields of a summary read from disk: one rule for every check, and failures
that name the file, the dotted field and the value."""
from __future__ import annotations

import math

from ...checks import is_integer, is_number
from ...errors import DataError

#: Keys of a prior entry besides the prior's own arguments.
PRIOR_FIXED_KEYS = ("dist", "mean", "sd", "q05", "q95", "description", "defaulted")
#: Keys of a posterior statistics entry checked as numbers.
STATISTICS_KEYS = ("mean", "sd", "median", "q05", "q95")

_NO_VALUE = object()
_KIND_TEXT = {"number": "a number", "int": "a whole number", "str": "text", "bool": "true or false",
              "dict": "an object", "list": "a list"}



def _short(value, limit: int = 80) -> str:
    """``repr`` of a value, cut to ``limit`` characters for messages."""
    text = repr(value)
    return text if len(text) <= limit else text[:limit - 3] + "..."


class Checker:
    """Typed access to a summary's fields; failures name the file, the dotted field and the
    value."""

    def __init__(self, file: str):
        self.file = file

    def fail(self, message: str, field: str, value=_NO_VALUE):
        if value is not _NO_VALUE:
            message = f"{message} (got {_short(value)})"
        raise DataError(message, file=self.file, field=field,
                        value=None if value is _NO_VALUE else value)

    def get(self, mapping: dict, key: str, where: str, kind: str, *, required: bool = True):
        field = f"{where}.{key}" if where else key
        if key not in mapping:
            if required:
                self.fail("missing field", field)
            return None
        return self.check(mapping[key], field, kind)

    def check(self, value, field: str, kind: str):
        optional = kind.endswith("?")
        kind = kind.rstrip("?")
        if value is None:
            if optional:
                return None
            self.fail(f"must be {_KIND_TEXT[kind]}, not null", field, value)
        if kind == "number":
            if not is_number(value):
                self.fail("must be a number", field, value)
            if not math.isfinite(value):
                self.fail("must be a finite number", field, value)
            return value
        if kind == "int":
            if not is_integer(value):
                self.fail("must be a whole number", field, value)
            return value
        types = {"str": str, "bool": bool, "dict": dict, "list": list}
        if not isinstance(value, types[kind]):
            self.fail(f"must be {_KIND_TEXT[kind]}, not {type(value).__name__}", field, value)
        return value
