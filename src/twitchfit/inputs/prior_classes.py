"""Weakly informative prior classes for literature twitch times: one per species and temperature
class, with its sources (``data/table1_prior_classes.csv``, columns in ``data/README.md``).

A class states, from class-level literature values and never from a single row:

- the range of contraction times its muscles span (``t_c_low_ms`` .. ``t_c_high_ms``, from the
  stimulus), whose geometric middle is the class's typical contraction time;
- the log-normal sigma of every rate of the model (their medians are the model's reference shape
  stretched to the typical contraction time, see
  :func:`twitchfit.model.scaled.reference_rates_for_contraction_time`);
- a truncated-normal prior on the electromechanical latency ``onset`` (ms) on ``[0, onset_max_ms]``;
- a log-uniform prior on the force amplitude (signal unit per ms^2; no class-level value exists,
  the unit is the recording's).

:func:`load_prior_classes` reads and checks the table; :func:`class_for_row` picks the one class a
literature row (:func:`twitchfit.inputs.literature.load_literature`) belongs to; and
:func:`onset_upper_bound` caps the latency at :data:`LATENCY_FRACTION_OF_T_C` of the row's t_c, the
README's limit of a plausible latency. Not for fitting: the spec writer turns a class into priors.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources

import numpy as np

from ..checks import number_from_text
from ..errors import DataError
from .tables import delimiter_hint, read_text_table

#: Name of the shipped CSV inside the package ``twitchfit.data``.
PRIOR_CLASSES_FILE = "table1_prior_classes.csv"

#: Columns of the table, in the shipped file's order.
COLUMNS = ("class", "description", "species", "fibre", "in_vivo", "temp_min_c", "temp_max_c",
           "t_c_low_ms", "t_c_high_ms", "rate_sigma", "onset_mu_ms", "onset_sigma_ms",
           "onset_max_ms", "amplitude_lower", "amplitude_upper", "sources", "reasoning")

#: Numeric columns and their sign rule: True must be > 0, False >= 0, None any finite number.
_NUMBERS = {"temp_min_c": None, "temp_max_c": None, "t_c_low_ms": True, "t_c_high_ms": True,
            "rate_sigma": True, "onset_mu_ms": False, "onset_sigma_ms": True,
            "onset_max_ms": True, "amplitude_lower": True, "amplitude_upper": True}

#: Fibre types a class may name.
FIBRES = ("fast", "slow", "any")

#: A latency longer than this fraction of a row's t_c is implausible (README, "What the model can
#: and cannot do"): the onset's upper bound never exceeds it.
LATENCY_FRACTION_OF_T_C = 1.0 / 3.0


@dataclass(frozen=True)
class PriorClass:
    """One species/temperature class of priors (all times ms, temperatures degrees C).

    Attributes
    ----------
    name : str
        The class id, e.g. ``"mammal_fast_35_38c"``.
    description : str
    species : tuple of str
        Lowercase species words a literature row's species must start with (``"cat"``).
    fibre : str
        ``"fast"``, ``"slow"`` or ``"any"``.
    in_vivo : bool
    temp_min_c, temp_max_c : float
        A row belongs to the class when its mid temperature lies in this closed range.
    t_c_low_ms, t_c_high_ms : float, ms
        Range of contraction times (from the stimulus) of the class's muscles in the literature.
    rate_sigma : float
        sigma of log of every rate's log-normal prior.
    onset_mu_ms, onset_sigma_ms, onset_max_ms : float, ms
        The latency's truncated-normal prior on ``[0, onset_max_ms]``.
    amplitude_lower, amplitude_upper : float, signal unit / ms^2
        The amplitude's log-uniform prior.
    sources, reasoning : str
        Where the numbers come from and how they were derived.
    """

    name: str
    description: str
    species: tuple
    fibre: str
    in_vivo: bool
    temp_min_c: float
    temp_max_c: float
    t_c_low_ms: float
    t_c_high_ms: float
    rate_sigma: float
    onset_mu_ms: float
    onset_sigma_ms: float
    onset_max_ms: float
    amplitude_lower: float
    amplitude_upper: float
    sources: str
    reasoning: str

    @property
    def typical_t_c_ms(self) -> float:
        """The class's typical contraction time from the stimulus, ms: the geometric middle of
        its range."""
        return math.sqrt(self.t_c_low_ms * self.t_c_high_ms)

    @property
    def typical_cascade_t_c_ms(self) -> float:
        """The typical contraction time less the latency's prior mean, ms: what the model's
        rates have to produce."""
        return self.typical_t_c_ms - self.onset_mu_ms


def prior_classes_resource():
    """The shipped CSV as an :mod:`importlib.resources` traversable (``twitchfit.data``)."""
    return resources.files("twitchfit.data") / PRIOR_CLASSES_FILE


def load_prior_classes(path=None) -> tuple[PriorClass, ...]:
    """Read and check the prior classes.

    Parameters
    ----------
    path : str or path-like, optional
        A UTF-8 CSV with exactly the columns :data:`COLUMNS`. Default: the shipped
        ``twitchfit.data/table1_prior_classes.csv``.

    Returns
    -------
    tuple of PriorClass
        In file order.

    Raises
    ------
    DataError
        Naming the file, the column (with line and class) and the value, if a column is missing or
        unknown, a class id repeats or is empty, a number is not finite or not positive where it
        must be, ``fibre`` is not fast/slow/any, ``in_vivo`` not true/false, a range is reversed
        (temperatures, t_c, amplitude), the latency's mean lies outside ``[0, onset_max_ms]``, or
        ``sources`` or ``reasoning`` is empty.
    """
    frame, label = read_text_table(path, prior_classes_resource(), "prior class table")
    missing = [name for name in COLUMNS if name not in frame.columns]
    if missing:
        raise DataError(f"missing column(s) {', '.join(missing)}; required are "
                        f"{', '.join(COLUMNS)}{delimiter_hint(frame.columns, ',')}", file=label,
                        field=missing[0], value=None)
    extra = [name for name in frame.columns if name not in COLUMNS]
    if extra:
        raise DataError(f"unknown column {extra[0]!r}; allowed are {', '.join(COLUMNS)}",
                        file=label, field=extra[0], value=extra[0])
    if len(frame) == 0:
        raise DataError("the table has a header but no rows", file=label, value=None)
    classes, seen = [], {}
    for line, cells in zip(range(2, len(frame) + 2), frame.to_dict("records")):
        item = _read_class(cells, line, label)
        if item.name in seen:
            raise DataError(f"duplicate class {item.name!r} (also on line {seen[item.name]})",
                            file=label, field=f"class (line {line})", value=item.name)
        seen[item.name] = line
        classes.append(item)
    return tuple(classes)


def _read_class(cells: dict, line: int, label: str) -> PriorClass:
    """One checked class from the text cells of one line."""
    name = cells["class"].strip()

    def fail(column, message, value):
        raise DataError(message, file=label, field=f"{column} (line {line}, class {name!r})",
                        value=value)

    if not name:
        fail("class", "the class id must not be empty", cells["class"])
    numbers = {}
    for column, positive in _NUMBERS.items():
        where = f"{column} (line {line}, class {name!r})"
        value = number_from_text(cells[column], where, positive=bool(positive), file=label,
                                 error=DataError)
        if positive is False and value < 0.0:
            fail(column, f"must be >= 0, got {cells[column]!r}", cells[column])
        numbers[column] = value
    fibre = cells["fibre"].strip().lower()
    if fibre not in FIBRES:
        fail("fibre", f"must be one of {', '.join(FIBRES)}, got {cells['fibre']!r}",
             cells["fibre"])
    in_vivo = cells["in_vivo"].strip().lower()
    if in_vivo not in ("true", "false"):
        fail("in_vivo", f"must be true or false, got {cells['in_vivo']!r}", cells["in_vivo"])
    species = tuple(word.strip().lower() for word in cells["species"].split(";") if word.strip())
    if not species:
        fail("species", "name at least one species (words separated by ';')", cells["species"])
    for low, high in (("temp_min_c", "temp_max_c"), ("t_c_low_ms", "t_c_high_ms"),
                      ("amplitude_lower", "amplitude_upper")):
        if not numbers[low] < numbers[high]:
            fail(low, f"must be less than {high} = {numbers[high]:g}, got {cells[low]!r}",
                 cells[low])
    if not numbers["onset_mu_ms"] <= numbers["onset_max_ms"]:
        fail("onset_mu_ms", f"the latency's mean must not exceed onset_max_ms = "
             f"{numbers['onset_max_ms']:g}, got {cells['onset_mu_ms']!r}", cells["onset_mu_ms"])
    for column in ("sources", "reasoning"):
        if not cells[column].strip():
            fail(column, "must not be empty: every prior says where it comes from", "")
    return PriorClass(name=name, description=cells["description"].strip(), species=species,
                      fibre=fibre, in_vivo=in_vivo == "true", sources=cells["sources"].strip(),
                      reasoning=cells["reasoning"].strip(), **numbers)


def row_fibre(row) -> str | None:
    """The fibre type of a literature row: ``"fast"`` or ``"slow"`` where the row's fractions
    (at least half) or, without them, its fibre-type text say so; None where neither does."""
    for fibre in ("fast", "slow"):
        fraction = float(row[f"{fibre}_fraction"])
        if np.isfinite(fraction) and fraction >= 0.5:
            return fibre
    text = str(row["fibre_type"]).lower()
    named = [fibre for fibre in ("fast", "slow") if fibre in text]
    return named[0] if len(named) == 1 else None


def _matches(item: PriorClass, row) -> bool:
    species = str(row["species"]).strip().lower()
    temperature = float(row["temp_mid_c"])
    return (any(species.split(" ")[0] == word for word in item.species)
            and item.temp_min_c <= temperature <= item.temp_max_c
            and bool(row["in_vivo"]) == item.in_vivo
            and (item.fibre == "any" or row_fibre(row) == item.fibre))


def class_for_row(row, classes=None) -> PriorClass:
    """The one prior class a literature row belongs to.

    Parameters
    ----------
    row : pandas.Series
        A row of :func:`~twitchfit.inputs.literature.load_literature` (uses ``id``, ``species``,
        ``temp_mid_c``, ``in_vivo``, ``fast_fraction``, ``slow_fraction``, ``fibre_type``).
    classes : sequence of PriorClass, optional
        Default: the shipped classes.

    Returns
    -------
    PriorClass

    Raises
    ------
    DataError
        If no class or more than one matches (naming the row's id and the candidates).
    """
    if classes is None:
        classes = load_prior_classes()
    found = [item for item in classes if _matches(item, row)]
    if len(found) != 1:
        which = ", ".join(item.name for item in found) or "none"
        raise DataError(f"literature row {row['id']!r} ({row['species']}, "
                        f"{float(row['temp_mid_c']):g} °C, in vivo {bool(row['in_vivo'])}, fibre "
                        f"{row_fibre(row)}) must match exactly one prior class; matching: {which}",
                        field="id", value=row["id"])
    return found[0]


def onset_upper_bound(item: PriorClass, t_c: float) -> float:
    """The latency's upper bound for a twitch of contraction time ``t_c`` (ms): the class's
    ``onset_max_ms``, but never more than :data:`LATENCY_FRACTION_OF_T_C` of ``t_c``."""
    return min(item.onset_max_ms, LATENCY_FRACTION_OF_T_C * float(t_c))
