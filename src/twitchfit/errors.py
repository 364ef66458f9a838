"""The project's exceptions.

Every error a user can cause carries what they need to act on it: the file (where there is one), the
field or argument, and the offending value. The CLI turns these into one line and exit status 2.
"""
from __future__ import annotations


class TwitchfitError(Exception):
    """Base class of all errors raised deliberately by twitchfit.

    Parameters
    ----------
    message : str
        What is wrong and, where useful, what is allowed.
    file : str, optional
        The file the problem was found in.
    field : str, optional
        The key, column or argument at fault.
    value : object, optional
        The offending value, shown with ``repr``.
    """

    def __init__(self, message: str, *, file: str | None = None, field: str | None = None,
                 value: object = None):
        self.message = message
        self.file = None if file is None else str(file)
        self.field = field
        self.value = value
        super().__init__(self.one_line())

    def one_line(self) -> str:
        """Return the error as a single human-readable line."""
        where = []
        if self.file is not None:
            where.append(self.file)
        if self.field is not None:
            where.append(self.field)
        prefix = ": ".join(where)
        text = self.message if not prefix else f"{prefix}: {self.message}"
        return text.replace("\n", " ")

    def lines(self) -> list[str]:
        """Every problem as its own line (one for most errors; see :class:`SpecErrors`)."""
        return [self.one_line()]


class ParameterError(TwitchfitError, ValueError):
    """A model parameter (rate, amplitude) is not a finite positive number."""


class DataError(TwitchfitError, ValueError):
    """A data file (literature table, trace) is missing, unreadable or malformed."""


class SpecError(TwitchfitError, ValueError):
    """A fit specification is invalid."""


class SpecErrors(SpecError):
    """Several problems of one spec file, found in one reading so that all are fixed at once.

    Parameters
    ----------
    errors : sequence of TwitchfitError
        At least two, in reading order. ``file``, ``field`` and ``value`` are the first's;
        :meth:`one_line` is the first with the number of the others, :meth:`lines` all of them.
    """

    def __init__(self, errors):
        self.errors = tuple(errors)
        first = self.errors[0]
        others = len(self.errors) - 1
        super().__init__(f"{first.message} (and {others} more problem{'s' if others > 1 else ''} "
                         "in this file)", file=first.file, field=first.field, value=first.value)

    def lines(self) -> list[str]:
        return [line for error in self.errors for line in error.lines()]


class FitError(TwitchfitError, RuntimeError):
    """A fit could not be carried out (no optimiser start succeeded, no valid walker start)."""


#: Exit statuses of the ``twitchfit`` command (one place for all sub-commands).
#: Success.
EXIT_OK = 0
#: The work ran and failed (a fit that could not be carried out, a report that could not be
#: written).
EXIT_FAILED = 1
#: Bad input: an argument, spec, data file or output path (any :class:`TwitchfitError`).
EXIT_USAGE = 2
#: Stopped by Ctrl-C or SIGTERM (128 + SIGINT), after saving what can be continued.
EXIT_INTERRUPTED = 130
