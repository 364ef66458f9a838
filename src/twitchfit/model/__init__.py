"""The twitch models: vocabulary, exact solutions, features, reachability, mechanics, references.

A model is one :class:`TwitchModel` object; the spec's ``model = "..."`` names it in the registry
(:func:`get_model`, :func:`register_model`). The paper's cascade (:mod:`.cascade`) is registered as
``"biomimetic"``; its mathematics is in :mod:`.closed_form` (the exact solution), :mod:`.features`
(t_c, t_half, f_peak, impulse by root finding), :mod:`.feasibility` (the reachable cone),
:mod:`.mechanics` (the viscoelastic reading) and :mod:`.reference` (scipy's ODE solution, an
independent check).
"""
from .base import ModelDefinitionError, ParameterInfo, Reachability, TwitchModel
from .registry import get_model, model_names, register_model, unregister_model

__all__ = ["ModelDefinitionError", "ParameterInfo", "Reachability", "TwitchModel", "get_model",
           "model_names", "register_model", "unregister_model"]
