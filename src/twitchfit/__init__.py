"""twitchfit: parameters of the biomimetic twitch model (Neidhard-Doll et al. 2004) from data.

Time is in ms and rates in 1/ms everywhere. The Python interface does what the command line does::

    import twitchfit

    twitchfit.simulate()                    # the paper's twitch, 0-300 ms at 0.1 ms: t, P, C, F
    twitchfit.simulate(t, k3=0.03)          # ... with one rate changed, at the times t (ms)
    twitchfit.twitch_features()             # t_c, t_half (ms), f_peak, impulse of that twitch
    twitchfit.twitch_features(parameters)   # a dict, ModelParameters, Series or DataFrame
    twitchfit.twitch_features().to_frame()  # one row per parameter set: parameters, features
    twitchfit.feasibility(t_c, t_half)      # can the linear cascade reach this twitch?
    twitchfit.load_literature()             # the paper's Table 1

    result = twitchfit.run_fit("fits/FILE.toml")  # least squares, then the emcee posterior
    result.summary()                        # what summary.json holds
    result.idata                            # the posterior as ArviZ InferenceData
    result.plot()                           # the fit figure (fit.png), a matplotlib Figure
    result.write("results")                 # the result folder results/<name>/

Errors a user can cause are :class:`TwitchfitError` subclasses (:class:`SpecError`,
:class:`DataError`, :class:`FitError`, :class:`ParameterError`, ...), each naming the file, field
and value at fault.

``twitchfit.feasibility`` is the function; its module is :mod:`twitchfit.model.feasibility` (which
also holds :data:`MINIMUM_RATIO` and :class:`Feasibility`). The model, fitting and results code is
imported on first use (PEP 562): ``import twitchfit`` loads neither lmfit, emcee, ArviZ, matplotlib
nor SQLAlchemy.
"""
from importlib import import_module

from .errors import DataError, FitError, ParameterError, SpecError, TwitchfitError
from .model.parameters import PAPER_FEATURES, PAPER_PARAMETERS, PARAMETER_NAMES, ModelParameters
from .version import __version__

#: Public names imported on first use: name -> module that defines it.
_LAZY = {
    "MINIMUM_RATIO": ".model.feasibility",
    "Feasibility": ".model.feasibility",
    "feasibility": ".model.feasibility",
    "TwitchFeatures": ".model.features",
    "twitch_features": ".model.features",
    "simulate": ".model.closed_form",
    "get_literature_row": ".inputs.literature",
    "load_literature": ".inputs.literature",
    "load_spec": ".inputs.spec",
    "run_fit": ".fit.pipeline",
    "FitResult": ".fit.pipeline",
    "write_result": ".results.folder",
    "OptionalDependencyError": ".results.database",
}


def __getattr__(name):
    """Import a public name's module on first use (PEP 562) and keep the name."""
    try:
        module = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module 'twitchfit' has no attribute {name!r}") from None
    value = getattr(import_module(module, __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY))


__all__ = [
    "PAPER_FEATURES",
    "PAPER_PARAMETERS",
    "PARAMETER_NAMES",
    "DataError",
    "FitError",
    "ModelParameters",
    "ParameterError",
    "SpecError",
    "TwitchfitError",
    "__version__",
    *_LAZY,
]
