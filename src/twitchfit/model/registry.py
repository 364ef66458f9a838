"""The twitch models a spec may name: ``model = "biomimetic"`` and whatever else is registered."""
from __future__ import annotations

from .base import TwitchModel

_MODELS: dict[str, TwitchModel] = {}


def register_model(model: TwitchModel, *, replace: bool = False) -> TwitchModel:
    """Make ``model`` available to specs as ``model = "<model.name>"``.

    Parameters
    ----------
    model : TwitchModel
        An instance (one object per model).
    replace : bool
        Allow replacing a model of the same name (otherwise a ``ValueError``).
    """
    if not isinstance(model, TwitchModel) or not model.name:
        raise ValueError(f"not a named TwitchModel: {model!r}")
    if model.name in _MODELS and not replace and _MODELS[model.name] is not model:
        raise ValueError(f"a model named {model.name!r} is already registered")
    _MODELS[model.name] = model
    return model


def unregister_model(name: str) -> None:
    """Remove a registered model (tests register their own)."""
    _MODELS.pop(name, None)


def model_names() -> tuple[str, ...]:
    """Names of the registered models."""
    _ensure_builtin()
    return tuple(_MODELS)


def get_model(name: str) -> TwitchModel:
    """The registered model ``name``; ``KeyError`` if there is none."""
    _ensure_builtin()
    return _MODELS[name]


#: The models shipped with twitchfit: ``model = "<name>"`` -> (module in this package, class).
#: Imported on first use, so that ``import twitchfit`` stays quick.
BUILTIN_MODELS: dict[str, tuple[str, str]] = {
    "biomimetic": ("cascade", "Cascade"),
    "cooperative": ("cooperative", "Cooperative"),
    "ding2003": ("ding2003", "Ding2003"),
    **{f"chain_{n}": ("chain", f"Chain{n}") for n in range(2, 9)},
    "two_component": ("two_component", "TwoComponent"),
    "raikova": ("raikova", "Raikova"),
    "fuglevand": ("fuglevand", "Fuglevand"),
}


def _ensure_builtin() -> None:
    from importlib import import_module

    for name, (module, cls) in BUILTIN_MODELS.items():
        if name not in _MODELS:
            _MODELS[name] = getattr(import_module(f".{module}", __package__), cls)()
