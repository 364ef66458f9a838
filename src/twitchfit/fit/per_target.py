"""Predicting every target with parameters of its own: the part that temperature and pooled fits
share.

:class:`PerTargetParameters` is a mixin for :class:`~twitchfit.fit.problem.Problem` subclasses
that define ``target_parameters(full, label)`` (the parameters of the target ``label`` from the
fit's, e.g. its rates moved to its temperature, or its recording's rates): every features target
and every trace is then predicted, and its likelihood evaluated, with its own. Not a problem by
itself.
"""
from __future__ import annotations

import numpy as np


class PerTargetParameters:
    """Features, traces and their likelihood with each target's own parameters (see the module
    docstring); mixed in before :class:`~twitchfit.fit.problem.Problem`."""

    #: True where targets are predicted at conditions of their own.
    multi_condition = True

    def features_per_target(self, full) -> list[dict]:
        """The features of each features target with its own parameters."""
        return [self.predicted_features(self.target_parameters(full, target.label))
                for target in self.features]

    def predicted_trace(self, full, trace, step=None) -> np.ndarray:
        """The model signal of a trace with its own parameters."""
        return super().predicted_trace(self.target_parameters(full, trace.label), trace, step)

    def _uniform_trace_log_likelihood(self, full, index: int, m: int) -> np.ndarray:
        label = self.traces[index].label
        return super()._uniform_trace_log_likelihood(self.target_parameters(full, label), index, m)
