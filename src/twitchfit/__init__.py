"""twitchfit: parameters of the biomimetic twitch model (Neidhard-Doll et al. 2004) from twitch data.

Time is in ms and rates in 1/ms everywhere.
"""
from importlib.metadata import PackageNotFoundError, version

from .features import TwitchFeatures, twitch_features
from .model import simulate
from .parameters import PAPER_FEATURES, PAPER_PARAMETERS, PARAMETER_NAMES, ModelParameters

try:
    __version__ = version("twitchfit")
except PackageNotFoundError:  # pragma: no cover - running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

__all__ = [
    "PAPER_FEATURES",
    "PAPER_PARAMETERS",
    "PARAMETER_NAMES",
    "ModelParameters",
    "TwitchFeatures",
    "__version__",
    "simulate",
    "twitch_features",
]
