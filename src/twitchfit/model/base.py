"""What a twitch model is to the rest of twitchfit: one object with a fixed interface.

Everything outside :mod:`twitchfit.model` (the spec reader, the objective, the pipeline, the plots,
the report and the database) asks the model object named by the spec's ``model = "..."`` for its
parameter vocabulary, its symmetries, its predictions and its reachable region, and names no
parameter of its own. A new model is a subclass of :class:`TwitchModel` registered with
:func:`twitchfit.model.registry.register_model`.

Conventions. Time in ms. A model's force is ``gain * shape(t)`` with ``shape`` the force per unit
gain, so that the fit's nuisance parameters apply the same way to every model: the fitted signal is
``scale * gain * shape(t - onset) + baseline``. Parameter values are passed as a mapping from name
to a float or an array of shape (m,) (an ensemble of m parameter sets, e.g. emcee's walkers).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ParameterInfo:
    """One parameter a spec may declare.

    Attributes
    ----------
    name : str
        Name in specs, files and outputs.
    unit : str
        Unit, e.g. ``"1/ms"``.
    meaning : str
        One line for people, shown in reports.
    positive : bool
        The parameter must be > 0 (its ``min`` too).
    log_scale : bool
        Fitted and sampled in its logarithm (natural for positive quantities spanning decades).
    default : float or None
        Value used when a spec does not declare the parameter (None: it must be declared).
    """

    name: str
    unit: str
    meaning: str
    positive: bool = True
    log_scale: bool = True
    default: float | None = None


@dataclass(frozen=True)
class Reachability:
    """Whether a model can produce a twitch with given times, and the closest one it can.

    Attributes
    ----------
    feasible : bool
    summary : dict
        Plain-JSON description (the keys of :meth:`twitchfit.model.feasibility.Feasibility.summary`:
        ``ratio``, ``minimum_ratio``, ``closest_t_c``, ``closest_t_half``, ``distance_sd`` ...).
    description : str
        One sentence for people.
    distance_sd : float
        Distance to the reachable region in units of the stated spreads (0 inside; inf if unknown).
    """

    feasible: bool
    summary: dict
    description: str
    distance_sd: float


class ModelDefinitionError(Exception):
    """A parameter set that the model cannot accept; ``field`` names the parameter (e.g.
    ``parameters.k1.vary``), ``value`` the offending value. The spec reader adds the file."""

    def __init__(self, message: str, field: str, value=None):
        super().__init__(message)
        self.message = message
        self.field = field
        self.value = value


class TwitchModel:
    """Interface of a twitch model (see the module docstring). Subclasses set the class attributes
    and implement :meth:`shape_matrix` and :meth:`shape_features`; the rest has defaults.

    Attributes
    ----------
    name : str
        The spec's ``model = "..."``.
    title : str
        One line for people.
    equations : str
        The model's equations as plain text, for reports.
    parameters : tuple of ParameterInfo
        Every model parameter a spec may declare (nuisance parameters are the fit's, see
        :mod:`twitchfit.model.vocabulary`).
    signals : tuple of str
        The signals it predicts (``"force"``, and ``"calcium"`` where it has one).
    symmetric : dict
        For each signal, the set of parameters whose permutations leave its shape unchanged (an
        order constraint on them is then a choice of copy, not information).
    default_order : tuple of str
        The order constraint a spec usually imposes (larger first).
    order_names : tuple of str
        Parameters an order constraint may name.
    derived_units : dict
        Units of the model's own derived quantities beyond ``t_c, t_half, f_peak, impulse``.
    derived_meanings : dict
        One line for people per derived quantity.
    mechanics : bool
        Whether the model has a viscoelastic reading (a spec's ``[mechanics]`` table).
    """

    name: str = ""
    title: str = ""
    equations: str = ""
    parameters: tuple = ()
    signals: tuple = ("force",)
    symmetric: dict = {}
    default_order: tuple = ()
    order_names: tuple = ()
    derived_units: dict = {}
    derived_meanings: dict = {}
    mechanics: bool = False
    short_title: str = "model"
    boundary_description: str = ""
    #: How starter specs describe :meth:`reference_values` (``"... to t_c 36 ms"``).
    reference_words: str = "the model's reference shape"
    #: Shape parameters that are not time scales, with their own log-normal prior for starter and
    #: Table 1 specs: ``{name: (sigma_log, minimum, maximum)}`` around the reference value. The
    #: other shape parameters get the prior class's sigma(log), the uncertainty of the twitch's
    #: time scale, which says nothing about e.g. a Hill coefficient.
    dimensionless_priors: dict = {}
    #: The parameters of the cascade's compiled kernels (features by root finding, the trace's
    #: residual sums on an even grid) in their order, and the force's gain, where the model's
    #: force is the cascade's shape times that gain: then a fit's log posterior can be one
    #: compiled function (:mod:`twitchfit.fit.compiled_posterior`). Empty for every other
    #: model (a subclass that changes the shape must empty them).
    compiled_shape: tuple = ()
    compiled_gain: str = ""

    # -- vocabulary --------------------------------------------------------------------------------
    @property
    def parameter_names(self) -> tuple[str, ...]:
        """Names of the model parameters, in display order."""
        return tuple(p.name for p in self.parameters)

    def info(self, name: str) -> ParameterInfo | None:
        """The :class:`ParameterInfo` of a model parameter, or None."""
        return next((p for p in self.parameters if p.name == name), None)

    def check_declared(self, declared: dict, signals: set) -> None:
        """Check which parameters a spec declares.

        Parameters
        ----------
        declared : dict
            ``{name: vary}`` for every model parameter the spec declares.
        signals : set of str
            The signals of the spec's trace targets.

        Raises
        ------
        ModelDefinitionError
            Naming the first parameter that is missing or may not vary.
        """
        for info in self.parameters:
            if info.default is None and info.name not in declared:
                raise ModelDefinitionError(f"parameter {info.name} must be declared "
                                           f"([parameters.{info.name}])", f"parameters.{info.name}")

    def complete(self, values: dict) -> dict:
        """Add what the model computes from declared parameters (e.g. a product) to ``values``.

        ``values`` holds every declared and defaulted parameter; the returned mapping also holds
        whatever :meth:`gain` and :meth:`shape_matrix` read.
        """
        return values

    def defaults(self) -> dict:
        """Values of the parameters with a default, for those a spec does not declare."""
        return {p.name: p.default for p in self.parameters if p.default is not None}

    # -- predictions -------------------------------------------------------------------------------
    def gain(self, values: dict, signal: str = "force"):
        """The factor multiplying the shape of ``signal`` (model units), float or array (m,)."""
        raise NotImplementedError

    def shape_matrix(self, time, values: dict, onset, signal: str = "force") -> np.ndarray:
        """The signal per unit gain at ``time - onset`` for every parameter set.

        Parameters
        ----------
        time : array (n,)
            Time after the stimulus, ms.
        values : dict
            Parameters, arrays of shape (m,) or floats.
        onset : array (m,)
            Latency of the model's start after the stimulus, ms.
        signal : str

        Returns
        -------
        array (m, n)
            Zero before the onset.
        """
        raise NotImplementedError

    def shape_matrix_uniform(self, time, step, values: dict, onset, signal: str = "force",
                             out=None) -> np.ndarray:
        """:meth:`shape_matrix` on an evenly spaced grid, where a model can be faster there.

        Parameters
        ----------
        time : array (n,)
            Evenly spaced times after the stimulus, ms.
        step : float
            Their spacing, ms.
        values, onset, signal
            As for :meth:`shape_matrix`.
        out : array (m, n), optional
            A buffer the model may write into.

        Returns
        -------
        array (m, n)
            Equal to :meth:`shape_matrix` to 1e-12 relative. This default returns
            :meth:`shape_matrix` itself.
        """
        return self.shape_matrix(time, values, onset, signal)

    def sum_of_squares_uniform(self, time, step, values: dict, onset, gain, baseline, data,
                               phi=None, signal: str = "force"):
        """Sums of the squared residuals ``data - (gain shape + baseline)`` of
        :meth:`shape_matrix_uniform`'s shape, whitened for AR(1) noise, in one pass without
        storing the shape, where a model has such a pass.

        Parameters
        ----------
        time, step, values, onset, signal
            As for :meth:`shape_matrix_uniform` (``onset``: a C-contiguous float64 array (m,)).
        gain, baseline : array (m,)
            Signal units (gain: per unit shape); C-contiguous float64.
        data : array (n,)
            The recorded signal at ``time``, C-contiguous float64.
        phi : array (m,), optional
            AR(1) coefficients (:func:`twitchfit.fit.noise.whiten`); None: white noise.

        Returns
        -------
        array (m,) or None
            Signal units squared, equal to the sums over the stored shape to rounding (the
            cascade's: bit for bit). This default returns None: the caller stores the shape and
            sums it.
        """
        return None

    def shape_features(self, values: dict) -> dict:
        """``t_c`` (ms from the model's start), ``t_half`` (ms after the peak), ``f_peak`` and
        ``impulse`` (per unit gain) of the force, arrays (m,)."""
        raise NotImplementedError

    def train_matrix(self, time, values: dict, onset, stimulus_times, signal: str = "force"):
        """The signal per unit gain after a train of identical stimuli at ``stimulus_times`` (ms).

        The default is superposition, exact for a linear model: the sum of the single-twitch shape
        started at each stimulus. Nonlinear models override it.
        """
        total = 0.0
        onset = np.asarray(onset, dtype=float)
        for start in np.atleast_1d(np.asarray(stimulus_times, dtype=float)):
            total = total + self.shape_matrix(time, values, onset + start, signal)
        return total

    def reachability(self, t_c: float, t_half: float, t_c_sd=None, t_half_sd=None) -> Reachability:
        """Whether the model can produce a twitch with these times (t_c from the model's start).

        The default says yes with an unknown distance; models with a bounded reachable region
        override.
        """
        return Reachability(True, {"feasible": True, "ratio": t_half / t_c if t_c > 0 else None},
                            f"{self.name} can produce t_c {t_c:g} ms and t_1/2 {t_half:g} ms", 0.0)

    def reachable_boundary(self):
        """The reachable region's boundary as ``(minimum, maximum)`` of ``t_half / t_c``, for plots
        (``None`` where unknown or unbounded)."""
        return (None, None)

    def reference_values(self, t_c: float, t_half: float | None = None) -> dict:
        """Values of the shape parameters whose twitch has contraction time ``t_c`` (ms, from the
        model's start) and, where given, half-relaxation time ``t_half`` (as nearly as the model
        reaches it): the medians of the log-normal priors ``twitchfit init`` and the Table 1
        specs give them (:mod:`twitchfit.inputs.starter`).

        Returns
        -------
        dict of str to float
            Every shape parameter (not the force scale, see :meth:`gain_for_peak`).
        """
        raise NotImplementedError(f"model {self.name!r} has no reference shape")

    def gain_for_peak(self, values: dict, f_peak: float) -> dict:
        """Values of the force-scale parameters whose twitch with the shape ``values`` peaks at
        ``f_peak`` (the force is linear in them)."""
        raise NotImplementedError(f"model {self.name!r} has no force scale for a peak")

    def ratio_lines(self) -> dict:
        """Lines of constant ``t_half / t_c`` worth drawing on the reachability map, ``{label:
        ratio}`` (e.g. a power of the Raikova twitch); none by default."""
        return {}

    def derived(self, values: dict, mechanics: dict | None = None) -> dict:
        """The model's own derived quantities (beyond the twitch features), arrays (m,)."""
        return {}

    def notes(self, values: dict, varied: tuple, mechanics: dict | None = None) -> list[str]:
        """Warnings about what a fit of this model can and cannot tell (e.g. an assumed fixed
        value)."""
        return []
