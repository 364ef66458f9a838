"""Force as stress (force over the muscle's reference cross-sectional area) and length over the
reference length: what a trace target's ``normalise = "stress"`` does when the record is read.

Stress is in kPa (1 mN/mm^2 = 1 kPa exactly): the force is converted to mN
(:data:`FORCE_TO_MILLINEWTON`; gram-force with standard gravity, 1 gf = 9.80665 mN) and divided by
the area in mm^2. The area is a ``.ddf`` file's ``Reference Area`` header line (DMC writes it in
``sq. mm``) or, for a CSV, the target's ``reference_area_mm2``. Where a ``.ddf`` file has a length
channel (an analog input in a length unit, :data:`LENGTH_TO_MILLIMETRE`), its range over the record
divided by the ``Reference Length`` (mm) is recorded too (the fit does not use it: an isometric
twitch is fitted at one length, and ``L/L0`` says which).

Not for reading files (:mod:`.ddf`, :mod:`.csv`) or for fitting.
"""
from __future__ import annotations

import math
from dataclasses import replace

from ...errors import DataError
from .types import Trace

#: The unit of a stress signal.
STRESS_UNIT = "kPa"
#: Force units in mN: SI prefixes exactly, gram-force with standard gravity (9.80665 m/s^2).
FORCE_TO_MILLINEWTON = {"mN": 1.0, "N": 1e3, "uN": 1e-3, "\u00b5N": 1e-3, "\u03bcN": 1e-3,
                        "g": 9.80665, "mg": 9.80665e-3}
#: Area units in mm^2 (DMC writes ``sq. mm``).
AREA_TO_SQUARE_MILLIMETRE = {"sq. mm": 1.0, "mm^2": 1.0, "mm2": 1.0}
#: Length units in mm.
LENGTH_TO_MILLIMETRE = {"mm": 1.0, "um": 1e-3, "\u00b5m": 1e-3, "\u03bcm": 1e-3, "cm": 10.0}


def _reference(trace: Trace, name: str) -> dict:
    return (trace.metadata.get("reference") or {}).get(name) or {}


def _area_mm2(trace: Trace, area_mm2) -> tuple[float, str]:
    """The reference area in mm^2 and where it came from."""
    if trace.metadata.get("format") != "ddf":
        if area_mm2 is None:
            raise DataError("normalise = 'stress' needs the muscle's cross-sectional area: give "
                            "reference_area_mm2 in the trace target (a CSV has no header to take "
                            "it from)", file=trace.source, field="reference_area_mm2", value=None)
        return float(area_mm2), "reference_area_mm2 in the spec"
    area = _reference(trace, "area")
    if area.get("value") is None:
        raise DataError("normalise = 'stress' needs the reference area, but the header gives none "
                        "(DMC writes NaN where no area was entered)", file=trace.source,
                        field="Reference Area", value=area.get("text"))
    unit = area.get("unit")
    if unit not in AREA_TO_SQUARE_MILLIMETRE:
        raise DataError(f"the reference area's unit {unit!r} is not one of "
                        f"{', '.join(AREA_TO_SQUARE_MILLIMETRE)}", file=trace.source,
                        field="Reference Area", value=area.get("text"))
    value = area["value"] * AREA_TO_SQUARE_MILLIMETRE[unit]
    if not value > 0.0:
        raise DataError("the reference area must be positive", file=trace.source,
                        field="Reference Area", value=area.get("text"))
    return value, "the header's Reference Area"


def to_stress(trace: Trace, area_mm2=None) -> Trace:
    """The force trace as stress, kPa: ``force [mN] / area [mm^2]``.

    Parameters
    ----------
    trace : Trace
        A force trace in a unit of :data:`FORCE_TO_MILLINEWTON`.
    area_mm2 : float, optional, mm^2
        The cross-sectional area for a CSV trace (> 0); a ``.ddf`` trace's comes from its header
        (``metadata["reference"]["area"]``).

    Returns
    -------
    Trace
        ``signal`` in kPa, ``unit`` ``"kPa"``, and ``metadata["normalisation"]``: ``kind``
        (``"stress"``), ``force_unit``, ``millinewton_per_unit``, ``area_mm2``, ``area_from``,
        ``factor`` (kPa per force unit) and ``length`` (:func:`normalised_length`).

    Raises
    ------
    DataError
        If the trace is not a force, its unit is not a known force unit, or there is no positive
        reference area (a ``.ddf`` header with ``NaN``, a CSV target without
        ``reference_area_mm2``); one line naming the file, the field and the value.
    """
    if trace.signal_kind != "force":
        raise DataError(f"normalise = 'stress' divides a force by an area, but this is a "
                        f"{trace.signal_kind} trace", file=trace.source, field="normalise",
                        value="stress")
    if trace.unit not in FORCE_TO_MILLINEWTON:
        raise DataError(f"normalise = 'stress' needs the force in a known unit "
                        f"({', '.join(FORCE_TO_MILLINEWTON)}), got {trace.unit!r}",
                        file=trace.source, field="unit", value=trace.unit)
    area, source = _area_mm2(trace, area_mm2)
    per_unit = FORCE_TO_MILLINEWTON[trace.unit]
    factor = per_unit / area
    normalisation = {"kind": "stress", "unit": STRESS_UNIT, "force_unit": trace.unit,
                     "millinewton_per_unit": per_unit, "area_mm2": area, "area_from": source,
                     "factor": factor, "formula": "force [mN] / area [mm^2] = stress [kPa]",
                     "length": normalised_length(trace)}
    return replace(trace, signal=trace.signal * factor, unit=STRESS_UNIT,
                   metadata={**trace.metadata, "normalisation": normalisation})


def normalised_length(trace: Trace) -> dict | None:
    """The length channel of a ``.ddf`` record over its reference length, or None without one.

    Returns
    -------
    dict or None
        ``channel``, ``unit``, ``reference_length_mm``, and ``first``, ``min``, ``max``, ``mean``
        of ``L / L0`` over the record (dimensionless; None where the header gives no reference
        length, as ``note`` then says). None where the file has no analog input in a length unit.
    """
    length = trace.metadata.get("length_channel")
    if not length or length.get("unit") not in LENGTH_TO_MILLIMETRE:
        return None
    reference = _reference(trace, "length")
    value, unit = reference.get("value"), reference.get("unit")
    out = {"channel": length["channel"], "unit": length["unit"], "reference_length_mm": None,
           **{key: None for key in ("first", "min", "max", "mean")}}
    if value is None or unit not in LENGTH_TO_MILLIMETRE or not value > 0.0:
        out["note"] = (f"no reference length to divide by (header: "
                       f"{reference.get('text')!r})")
        return out
    reference_mm = value * LENGTH_TO_MILLIMETRE[unit]
    per_mm = LENGTH_TO_MILLIMETRE[length["unit"]] / reference_mm
    out["reference_length_mm"] = reference_mm
    for key in ("first", "min", "max", "mean"):
        number = length[key]
        out[key] = None if number is None or not math.isfinite(number) else number * per_mm
    return out
