"""The ``[pooling]`` table of a spec fitting several recordings, and each target's recording.

A spec with ``[pooling]`` fits targets (traces or twitch times) from several recordings (twitches,
animals) of one muscle; each target names its recording (``recording = "twitch_1"``). The table
says how the rates named in ``rates`` (default: every varied rate of the model, unit 1/ms) differ
between recordings:

- ``mode = "partial"``: each recording's rate is log-normal around the population value declared
  in ``[parameters]`` with the spread ``spread_k`` (sd of ``log k`` between recordings) fitted
  under a half-normal prior of scale ``spread_prior_sd`` (log units, default 0.3).
  ``parameterisation`` says what is sampled: ``"centred"`` (default) each recording's rate
  ``k_r`` itself, ``log k_r ~ Normal(log k, spread_k)``; ``"non_centred"`` standard-normal
  offsets ``z_r`` with ``log k_r = log k + spread_k * z_r``. Both are the same model;
- ``mode = "none"``: independent rates per recording, each with the declared rate's bounds and
  prior;
- ``mode = "complete"``: one set of rates for every recording.

Every other parameter (amplitude, onset, baseline, noise) is shared by all targets. Read by
:func:`twitchfit.inputs.spec.load_spec`; the parameters the modes add are built by
:mod:`twitchfit.fit.pooling`. Not for temperatures (``[temperature]``), with which it cannot be
combined yet.
"""
from __future__ import annotations

import re
from dataclasses import dataclass

from .spec_conditions import read_rates
from .spec_schema import section_keys

_POOLING_KEYS = section_keys("pooling")
#: How rates are pooled across recordings.
MODES = ("partial", "none", "complete")
#: Default scale of the half-normal prior on a spread, log units (see :class:`PoolingSpec`).
DEFAULT_SPREAD_PRIOR_SD = 0.3
#: What partial pooling samples: each recording's rates, or standard-normal offsets.
PARAMETERISATIONS = ("centred", "non_centred")
#: The default: with well-measured recordings (each twitch pins its rates far tighter than the
#: spread between them) the centred form mixes and the non-centred one does not (README,
#: "Pooling recordings", measured on fits/frog_tibialis_pooled.toml).
DEFAULT_PARAMETERISATION = "centred"
_RECORDING = re.compile(r"^[A-Za-z][A-Za-z0-9_]{0,39}$")


@dataclass(frozen=True)
class PoolingSpec:
    """The checked ``[pooling]`` table and the recording of every target.

    Attributes
    ----------
    mode : str
        ``"partial"``, ``"none"`` or ``"complete"``.
    rates : tuple of str
        The pooled rates, in the model's order.
    spread_prior_sd : float, log units
        Scale of the half-normal prior on each rate's spread (partial pooling). 0.3 puts 95 % of
        the prior below a spread of 0.59 (a factor 1.8 between recordings) and has its mode at
        zero, so complete pooling stays possible; between-animal spreads of twitch times are
        typically 0.1-0.3 in log units.
    target_recordings : tuple of str
        One recording id per target, in file order.
    parameterisation : str
        ``"centred"`` or ``"non_centred"`` (what partial pooling samples; the same model).
    """

    mode: str
    rates: tuple
    spread_prior_sd: float
    target_recordings: tuple
    parameterisation: str = DEFAULT_PARAMETERISATION

    @property
    def centred(self) -> bool:
        """Partial pooling sampling each recording's rates themselves."""
        return self.mode == "partial" and self.parameterisation == "centred"

    @property
    def recordings(self) -> tuple[str, ...]:
        """The distinct recording ids, in the order of their first target."""
        return tuple(dict.fromkeys(self.target_recordings))

    def summary(self) -> dict:
        """Plain-JSON summary."""
        return {"mode": self.mode, "rates": list(self.rates),
                "spread_prior_sd": self.spread_prior_sd, "recordings": list(self.recordings),
                "target_recordings": list(self.target_recordings),
                "parameterisation": self.parameterisation}

    @classmethod
    def from_summary(cls, summary: dict) -> PoolingSpec:
        """The object whose :meth:`summary` is ``summary`` (as a result folder stores it; one
        written before ``parameterisation`` existed was non-centred)."""
        return cls(summary["mode"], tuple(summary["rates"]), float(summary["spread_prior_sd"]),
                   tuple(summary["target_recordings"]),
                   summary.get("parameterisation", "non_centred"))


def read_pooling(reader, data: dict, model) -> PoolingSpec | None:
    """The ``[pooling]`` table of a spec (None without one).

    Parameters
    ----------
    reader : twitchfit.inputs.spec._Reader
        The spec's reader (its checks name the file and the key).
    data : dict
        The parsed TOML.
    model : twitchfit.model.base.TwitchModel

    Raises
    ------
    SpecError
        An unknown key, mode or parameterisation (or one with a mode other than partial), a name
        in ``rates`` that is not a rate of the model, a target
        without a recording (or with one but no ``[pooling]``), a malformed recording id, fewer
        than two recordings, or ``[pooling]`` together with ``[temperature]``.
    """
    table = reader.table(data, "pooling", "")
    raw_targets = [entry for entry in (data.get("targets") or []) if isinstance(entry, dict)]
    if table is None:
        for index, entry in enumerate(raw_targets):
            if "recording" in entry:
                reader.fail("a target's recording needs a [pooling] table saying how the rates "
                            "differ between recordings", f"targets[{index}].recording",
                            entry["recording"])
        return None
    reader.check_keys(table, _POOLING_KEYS, "pooling", "[pooling]")
    if "temperature" in data:
        reader.fail("cannot be combined with [temperature] yet; fit one temperature", "pooling",
                    "")
    mode = reader.string(table, "mode", "pooling", choices=MODES)
    spread = reader.number(table, "spread_prior_sd", "pooling", required=False,
                           default=DEFAULT_SPREAD_PRIOR_SD, positive=True)
    parameterisation = reader.string(table, "parameterisation", "pooling", required=False,
                                     default=DEFAULT_PARAMETERISATION, choices=PARAMETERISATIONS)
    if "parameterisation" in table and mode != "partial":
        reader.fail(f"only partial pooling has a parameterisation (mode is {mode!r})",
                    "pooling.parameterisation", parameterisation)
    rates = read_rates(reader, table, "pooling", data, model)
    declared = data.get("parameters") if isinstance(data.get("parameters"), dict) else {}
    for name in rates:
        entry = declared.get(name)
        if not isinstance(entry, dict) or entry.get("vary", True) is False:
            reader.fail(f"the pooled rate {name} must be declared and varied in [parameters]",
                        "pooling.rates", list(rates))
    recordings = []
    for index, entry in enumerate(raw_targets):
        key = f"targets[{index}].recording"
        if "recording" not in entry:
            reader.fail("with [pooling] every target needs its recording (an id such as "
                        "\"twitch_1\")", key, None)
        value = entry["recording"]
        if not isinstance(value, str) or not _RECORDING.match(value):
            reader.fail("must be a letter followed by at most 39 letters, digits or _, got "
                        f"{value!r}", key, value)
        recordings.append(value)
    if len(set(recordings)) < 2:
        reader.fail(f"pooling needs targets from at least two recordings, got "
                    f"{sorted(set(recordings))!r}", "pooling", mode)
    return PoolingSpec(mode, rates, spread, tuple(recordings), parameterisation)
