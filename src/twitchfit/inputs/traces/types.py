"""The trace types: :class:`Trace` (a record as read) and :class:`PreparedTrace` (ready to fit).

Also the kinds of signal a trace can hold and the units each may be in. Times are in ms.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ...errors import DataError

#: Units recognised as force; a ``.ddf`` force channel is found by these (case-sensitive: ``mN`` is
#: not ``MN``). ``g`` and ``mg`` are gram-force, as many force transducers are calibrated.
FORCE_UNITS = ("mN", "N", "uN", "\u00b5N", "\u03bcN", "g", "mg")

#: Units recognised as a calcium signal: concentrations, fluorescence ratios, or a photometer's
#: output.
CALCIUM_UNITS = ("nM", "uM", "\u00b5M", "\u03bcM", "mM", "ratio", "F/F0", "dF/F0", "a.u.", "V",
                 "mV")

#: The kinds of signal a trace can hold.
SIGNAL_KINDS = ("force", "calcium")

#: The units each kind of signal may be in.
SIGNAL_UNITS = {"force": FORCE_UNITS, "calcium": CALCIUM_UNITS}


@dataclass(frozen=True)
class Trace:
    """One recorded signal (force or calcium) on the record's clock, in physical units.

    Attributes
    ----------
    time_ms : ndarray, shape (n,), ms
        Sample times on the record's clock, strictly increasing. For a ``.ddf`` file this is
        ``sample / sample_rate``, so 0 is the record's first sample. For a CSV it is the file's time
        column, converted to ms.
    signal : ndarray, shape (n,)
        The signal in ``unit``.
    unit : str
        Physical unit of ``signal``, e.g. ``"mN"``. ``"unspecified"`` where a CSV does not say.
    signal_kind : str
        ``"force"`` or ``"calcium"``.
    stimulus_ms : float or None, ms
        Stimulus time on the record's clock (first rising edge of the marker), or None if the file
        has no marker.
    sample_rate_hz : float or None, Hz
        The sampling rate, or None where the samples are not evenly spaced.
    source : str
        Path of the file read.
    sha256 : str
        SHA-256 of the file's bytes, hex.
    channel : str
        The channel (``.ddf``) or column (CSV) the signal came from.
    metadata : dict
        Plain-JSON details: format, header, calibration, protocol, where the stimulus came from
        (``"stimulus_from"``), all stimulus times (``"stimulus_times_ms"``), and so on.
    """

    time_ms: np.ndarray
    signal: np.ndarray
    unit: str
    signal_kind: str
    stimulus_ms: float | None
    sample_rate_hz: float | None
    source: str
    sha256: str
    channel: str
    metadata: dict = field(default_factory=dict)

    def __post_init__(self):
        time = np.array(self.time_ms, dtype=np.float64)
        signal = np.array(self.signal, dtype=np.float64)
        if time.ndim != 1 or signal.shape != time.shape:
            raise DataError("time and signal must be 1-D arrays of one length, got shapes "
                            f"{time.shape} and {signal.shape}", file=self.source, field="signal",
                            value=signal.shape)
        if self.signal_kind not in SIGNAL_KINDS:
            raise DataError(f"signal kind must be one of {', '.join(SIGNAL_KINDS)}",
                            file=self.source, field="signal", value=self.signal_kind)
        time.setflags(write=False)
        signal.setflags(write=False)
        object.__setattr__(self, "time_ms", time)
        object.__setattr__(self, "signal", signal)

    @property
    def n_samples(self) -> int:
        """Number of samples."""
        return int(self.time_ms.shape[0])

    def summary(self) -> dict:
        """Plain-JSON description (no sample arrays)."""
        return {
            "source": self.source, "sha256": self.sha256, "channel": self.channel,
            "unit": self.unit, "signal_kind": self.signal_kind, "n_samples": self.n_samples,
            "start_ms": float(self.time_ms[0]), "end_ms": float(self.time_ms[-1]),
            "stimulus_ms": self.stimulus_ms, "sample_rate_hz": self.sample_rate_hz,
            "metadata": self.metadata,
        }


@dataclass(frozen=True)
class PreparedTrace:
    """A trace ready for fitting: time zero at the stimulus, baseline subtracted, windowed.

    Attributes
    ----------
    time_ms : ndarray, shape (m,), ms
        Time after the stimulus (negative before it).
    signal : ndarray, shape (m,)
        Signal minus ``baseline``, in ``trace.unit``.
    baseline : float
        The subtracted baseline, in ``trace.unit``: the mean of the pre-stimulus segment (for force,
        the passive force), or 0 when no baseline was subtracted.
    baseline_sd : float or None
        Sample standard deviation (ddof 1) of the pre-stimulus segment, a noise estimate for the
        original (not down-sampled) samples. None when no baseline was estimated.
    stimulus_ms : float, ms
        The stimulus time on the record's clock that became time zero.
    steps : list of dict
        What was done, in order. Each dict has a ``"step"`` key: ``stimulus``, ``baseline``,
        ``window`` and ``downsample``.
    trace : Trace
        The trace this was prepared from.
    """

    time_ms: np.ndarray
    signal: np.ndarray
    baseline: float
    baseline_sd: float | None
    stimulus_ms: float
    steps: list
    trace: Trace

    def __post_init__(self):
        for name in ("time_ms", "signal"):
            array = np.array(getattr(self, name), dtype=np.float64)
            array.setflags(write=False)
            object.__setattr__(self, name, array)

    @property
    def n_samples(self) -> int:
        """Number of prepared samples."""
        return int(self.time_ms.shape[0])

    @property
    def downsample_factor(self) -> int:
        """The block-averaging factor applied (1 if none)."""
        for step in self.steps:
            if step["step"] == "downsample":
                return int(step["factor"])
        return 1

    def summary(self) -> dict:
        """Plain-JSON description (no sample arrays)."""
        return {
            "source": self.trace.source, "sha256": self.trace.sha256, "channel": self.trace.channel,
            "unit": self.trace.unit, "signal_kind": self.trace.signal_kind,
            "n_samples": self.n_samples, "stimulus_ms": self.stimulus_ms,
            "baseline": self.baseline, "baseline_sd": self.baseline_sd,
            "steps": [dict(step) for step in self.steps],
        }


def check_signal_kind(signal, label) -> None:
    """Raise :class:`~twitchfit.errors.DataError` unless ``signal`` is one of :data:`SIGNAL_KINDS`.

    Parameters
    ----------
    signal : object
        The kind asked for, ``"force"`` or ``"calcium"``.
    label : str
        The file the reader was given, named by the error.
    """
    if signal not in SIGNAL_KINDS:
        raise DataError(f"signal must be one of {', '.join(SIGNAL_KINDS)}", file=label,
                        field="signal", value=signal)
