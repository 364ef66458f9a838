"""The objective of a fit with parameters per condition: each target with its own copies.

A spec's ``per`` (:mod:`twitchfit.inputs.spec_per_condition`) replaces a declared parameter, say
``amplitude``, by one copy per target (``amplitude_target0``, ...), per temperature or per
recording, each with the declared value, bounds and prior (:func:`per_condition_parameters`).
Every target is predicted with its own copies in place of the declared parameter, then, in a
temperature or pooled fit, moved to its condition as before (:mod:`twitchfit.fit.conditions`,
:mod:`twitchfit.fit.pooling`). The likelihood of a spec whose every parameter is per target is
thus the sum of the single-target problems' (``tests/test_per_condition.py``).

What is not any one target's (the features and derived quantities a fit reports, a figure's
probe) uses the declared name with the mean of its copies: geometric for a parameter fitted in
its logarithm, arithmetic otherwise, as no pooling does for its rates. The order constraint
holds for every target's copies.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .conditions import TemperatureProblem
from .per_target import PerTargetParameters
from .pooling import PooledProblem
from .problem import Problem


def per_condition_parameters(parameters: dict, per_condition) -> dict:
    """The parameter set with every per-condition parameter replaced by its copies.

    Parameters
    ----------
    parameters : dict of str to ParameterSpec
        The spec's (or the pipeline's effective) parameters.
    per_condition : twitchfit.inputs.spec_per_condition.PerConditionSpec

    Returns
    -------
    dict of str to ParameterSpec
        In declaration order; each copy where its parameter was, with that parameter's value,
        bounds and prior under the copy's name.
    """
    out = {}
    for name, parameter in parameters.items():
        if name not in per_condition.per:
            out[name] = parameter
            continue
        for copy in per_condition.copies(name):
            out[copy] = replace(parameter, name=copy)
    return out


def copy_means(values: dict, per_condition) -> dict:
    """What stands for each per-condition parameter outside any one target: the geometric mean
    of its copies in ``values`` (for a parameter fitted in its logarithm) or the arithmetic mean
    (arrays (m,) or floats, as the copies)."""
    out = {}
    for name in per_condition.per:
        copies = np.array([values[copy] for copy in per_condition.copies(name)], dtype=float)
        out[name] = (np.exp(np.mean(np.log(copies), axis=0)) if per_condition.geometric[name]
                     else np.mean(copies, axis=0))
    return out


class _Copies:
    """Each target's copies in place of the declared parameters (see the module docstring);
    mixed in before a problem with per-target parameters."""

    def __post_init__(self):
        super().__post_init__()
        spec = self.per_condition
        by_label = {f"targets[{index}]": spec.target_parameters(index)
                    for index in range(len(next(iter(spec.target_copies.values()))))}
        raw_keys = self._index.get("raw_keys",
                                   set(self._index["fixed"]) | set(self._index["column"]))
        sample = {name: 1.0 for name in (*self._index["fixed"], *self._index["column"], *spec.per)}
        self._index.update({
            "copies_by_label": by_label,
            "raw_keys": raw_keys | set(spec.per),
            "completed": set(self.model.complete(dict(sample))) - set(sample),
            "copy_order": [(a, b) for a, b in zip(self.order[:-1], self.order[1:])
                           if a in spec.per or b in spec.per],
        })

    @property
    def copied_parameters(self) -> frozenset:
        """The declared parameters that are fitted as copies."""
        return frozenset(self.per_condition.per)

    def _with_values(self, full: dict, values: dict) -> dict:
        """``full`` with ``values`` in place, and what the model computes from them redone."""
        raw = {name: value for name, value in full.items()
               if name not in self._index["completed"]}
        raw.update(values)
        return self.model.complete(raw)

    def own_parameters(self, full: dict, label: str) -> dict:
        """``full`` with the copies of the target ``label`` in place of their parameters
        (``full`` itself for anything that is no target)."""
        copies = self._index["copies_by_label"].get(label)
        if not copies:
            return full
        return self._with_values(full, {name: full[copy] for name, copy in copies.items()})

    def full_parameters(self, theta) -> dict:
        """The parent's, with each per-condition parameter the mean of its copies
        (:func:`copy_means`)."""
        full = super().full_parameters(theta)
        return self._with_values(full, copy_means(full, self.per_condition))

    def target_parameters(self, full: dict, label: str) -> dict:
        """The target's copies, then the parent's mapping (its temperature or recording)."""
        return super().target_parameters(self.own_parameters(full, label), label)

    def trace_noise(self, full, trace, noise_sd=None, m=None):
        """:meth:`Problem.trace_noise` with the trace's own copies (e.g. ``noise_sd`` per
        recording)."""
        return super().trace_noise(self.own_parameters(full, trace.label), trace, noise_sd, m)

    def inside(self, theta) -> np.ndarray:
        """:meth:`Problem.inside`, and every target's copies in the order constraint."""
        ok = super().inside(theta)
        if not self._index["copy_order"]:
            return ok
        full = self.full_parameters(theta)
        for label in self._index["copies_by_label"]:
            own = self.own_parameters(full, label)
            for faster, slower in self._index["copy_order"]:
                ok &= np.asarray(own[faster] >= own[slower])
        return ok


@dataclass(frozen=True)
class PerConditionProblem(_Copies, PerTargetParameters, Problem):
    """A :class:`Problem` with parameters per condition and no other condition model.

    Attributes
    ----------
    per_condition : twitchfit.inputs.spec_per_condition.PerConditionSpec
    """

    per_condition: object = None

    def target_parameters(self, full: dict, label: str) -> dict:
        """The target's copies in place of their parameters."""
        return self.own_parameters(full, label)


@dataclass(frozen=True)
class PerConditionTemperatureProblem(_Copies, TemperatureProblem):
    """A :class:`~twitchfit.fit.conditions.TemperatureProblem` with parameters per condition."""

    per_condition: object = None


@dataclass(frozen=True)
class PerConditionPooledProblem(_Copies, PooledProblem):
    """A :class:`~twitchfit.fit.pooling.PooledProblem` with parameters per condition."""

    per_condition: object = None


def per_condition_kind(kind):
    """The problem class of a spec with per-condition parameters, given the one without."""
    return {TemperatureProblem: PerConditionTemperatureProblem,
            PooledProblem: PerConditionPooledProblem}.get(kind, PerConditionProblem)
