"""twitchfit: parameters of the biomimetic twitch model (Neidhard-Doll et al. 2004) from twitch data.

Time is in ms and rates in 1/ms everywhere. The public functions::

    twitchfit.simulate(t, k1=..., k1_star=..., k2=..., k2_star=..., k3=..., p0=1.0)   # DataFrame t,P,C,F
    twitchfit.twitch_features(k1=..., ...)      # t_c, t_half, f_peak, impulse (broadcasting)
    twitchfit.model.feasibility(t_c, t_half)          # can the linear cascade reach this twitch?
    twitchfit.load_literature()                 # the paper's Table 1
    twitchfit.load_spec(path); twitchfit.run_fit(spec)   # the fitting pipeline

Note that ``twitchfit.model.feasibility`` is the function; the module of the same name is
``sys.modules["twitchfit.model.feasibility"]`` (``from twitchfit.model.feasibility import MINIMUM_RATIO`` works).
"""
from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("twitchfit")
except PackageNotFoundError:  # pragma: no cover - running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

from .model.feasibility import MINIMUM_RATIO, Feasibility
from .model.feasibility import feasibility as feasibility
from .model.features import TwitchFeatures, twitch_features
from .inputs.literature import get_literature_row, load_literature
from .model.closed_form import simulate
from .model.parameters import (
    PAPER_FEATURES,
    PAPER_PARAMETERS,
    PARAMETER_NAMES,
    ModelParameters,
)


def load_spec(path):
    """Read and check a fit specification (see :func:`twitchfit.inputs.spec.load_spec`)."""
    from .inputs.spec import load_spec as _load_spec

    return _load_spec(path)


def run_fit(spec, progress=None):
    """Run least squares and the posterior for a spec or spec path (see :func:`twitchfit.fit.pipeline.run_fit`)."""
    from .fit.pipeline import run_fit as _run_fit

    return _run_fit(spec, progress=progress)


__all__ = [
    "MINIMUM_RATIO",
    "PAPER_FEATURES",
    "PAPER_PARAMETERS",
    "PARAMETER_NAMES",
    "Feasibility",
    "ModelParameters",
    "TwitchFeatures",
    "__version__",
    "feasibility",
    "get_literature_row",
    "load_literature",
    "load_spec",
    "run_fit",
    "simulate",
    "twitch_features",
]
