"""What the figures draw, read back from their matplotlib artists (no image comparison).

References are hand-derived: a twitch divided by its own peak is 1 at the peak, and a times-only
target sits at (t_c, 1) and (t_c + t_1/2, 1/2) of that normalised twitch.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg

from twitchfit.fit.problem import Problem
from twitchfit.inputs.priors import LogUniformPrior
from twitchfit.inputs.spec import FeaturesTarget, ParameterSpec
from twitchfit.plots import corner_figure, fit_figure

TRUTH = (0.15, 0.06, 0.02)


@dataclass
class _Posterior:
    """The two members of PosteriorResult that the figures read."""

    names: tuple
    samples: np.ndarray

    def flat_samples(self):
        return self.samples.reshape(-1, self.samples.shape[-1])


def _times_only_problem():
    parameters = tuple(ParameterSpec(name, value, 1e-3, 1.0, True, LogUniformPrior(1e-3, 1.0))
                       for name, value in zip(("k1", "k2", "k3"), TRUTH))
    return Problem(parameters, features=(FeaturesTarget(36.2, 0.5, 58.4, 0.5),))


def _posterior(seed=3, spread=0.3, n=400):
    rng = np.random.default_rng(seed)
    samples = np.exp(np.log(TRUTH) + spread * rng.standard_normal((n, 1, 3)))
    return _Posterior(("k1", "k2", "k3"), samples)


def test_a_times_only_fit_draws_the_normalised_twitch_with_its_targets_at_1_and_half():
    problem = _times_only_problem()
    figure = fit_figure(problem, (), np.array(TRUTH), _posterior())
    ax = figure.axes[0]
    assert ax.get_ylabel() == "force / peak force (F / F_peak)"
    lines = {line.get_label(): line for line in ax.get_lines()}
    least = lines["least squares"].get_ydata()
    assert np.max(least) == pytest.approx(1.0, abs=1e-12)  # divided by its own peak
    # the band: every curve of the posterior divided by its own peak never exceeds 1, and its
    # upper edge reaches the peak within the 600-point grid's resolution
    band = np.concatenate([path.vertices[:, 1] for collection in ax.collections
                           if collection.get_label() == "posterior predictive 5-95 %"
                           for path in collection.get_paths()])
    assert np.max(band) <= 1.0 + 1e-12 and np.max(band) > 0.99
    targets = [line for line in ax.get_lines() if line.get_label().startswith("target")
               or line.get_marker() in ("o", "s")]
    points = {(float(x), float(y)) for line in targets
              for x, y in zip(line.get_xdata(), line.get_ydata())}
    assert (36.2, 1.0) in points and (36.2 + 58.4, 0.5) in points
    assert ax.get_ylim()[1] < 1.5  # the targets and the band on one scale


def test_the_corner_plot_draws_log_scale_parameters_on_log_axes():
    posterior = _posterior(spread=1.5)
    figure = corner_figure(posterior, np.array(TRUTH), {"k1": "1/ms"}, [True, True, False])
    axes = np.array(figure.axes).reshape(3, 3)
    assert axes[2, 0].get_xscale() == "log" and axes[2, 1].get_xscale() == "log"
    assert axes[2, 2].get_xscale() == "linear"
    assert axes[1, 0].get_yscale() == "log" and axes[2, 0].get_yscale() == "linear"
    assert axes[2, 0].get_xlabel() == "k1 (1/ms)"


def test_the_corner_plot_keeps_corners_contour_warning_out_of_the_log(caplog):
    # two identical draws per parameter: corner cannot draw contours and says so on the root
    # logger
    samples = np.tile(np.array(TRUTH), (40, 1, 1)) * np.where(np.arange(40) % 2, 1.0, 1.01)[
        :, None, None]
    handlers = list(logging.getLogger().handlers)
    with caplog.at_level(logging.WARNING):
        corner_figure(_Posterior(("k1", "k2", "k3"), samples))
    assert not [r for r in caplog.records if "Too few points" in r.getMessage()]
    assert logging.getLogger().handlers == handlers


def test_the_corner_plot_labels_log_axes_with_plain_numbers():
    figure = corner_figure(_posterior(spread=0.6), None, None, [True, True, True])
    axes = np.array(figure.axes).reshape(3, 3)
    figure.canvas.draw()
    labels = [tick.get_text() for tick in axes[2, 0].get_xticklabels() if tick.get_text()]
    assert labels and all("10^" not in text and "times" not in text for text in labels)
    assert {float(text) for text in labels} <= {m * 10.0 ** e for m in (1, 2, 5)
                                                 for e in range(-4, 2)}
    assert not [tick.get_text() for tick in axes[1, 1].get_xticklabels() if tick.get_text()]


def test_the_twitch_figure_keeps_its_labels_off_the_curve():
    from dataclasses import asdict

    from twitchfit.model.closed_form import simulate
    from twitchfit.model.features import twitch_features
    from twitchfit.model.parameters import PAPER_PARAMETERS
    from twitchfit.plots import twitch_figure

    parameters = asdict(PAPER_PARAMETERS)
    frame = simulate(np.arange(0.0, 400.05, 0.1), **parameters)
    figure = twitch_figure(frame, twitch_features(**parameters),
                           {"t_c": 36.2, "t_half": 58.4})
    canvas = FigureCanvasAgg(figure)
    canvas.draw()
    ax = figure.axes[1]
    curve = ax.get_lines()[0]
    # the curve densely in display coordinates, between its own samples too
    t = np.linspace(curve.get_xdata()[0], curve.get_xdata()[-1], 20000)
    points = ax.transData.transform(np.column_stack([t, np.interp(t, curve.get_xdata(),
                                                                  curve.get_ydata())]))
    labels = [text for text in ax.texts if text.get_text().startswith(("t_c", "t_1/2"))]
    assert len(labels) == 2
    renderer = canvas.get_renderer()
    for text in labels:
        box = text.get_window_extent(renderer)
        inside = ((points[:, 0] >= box.x0) & (points[:, 0] <= box.x1)
                  & (points[:, 1] >= box.y0) & (points[:, 1] <= box.y1))
        assert not inside.any(), text.get_text()


def test_the_feasibility_map_names_rows_styles_each_once_and_keeps_its_legend_off_the_data():
    from twitchfit.inputs.literature import load_literature
    from twitchfit.plots import feasibility_figure

    table = load_literature()
    points = [{"t_c": 53.0, "t_half": 40.0, "label": f"fit {n}", "landed": (44.35, 47.8)}
              for n in range(25)]
    figure = feasibility_figure(table, points)
    canvas = FigureCanvasAgg(figure)
    canvas.draw()
    ax = figure.axes[0]
    legend = ax.get_legend()
    texts = [text.get_text() for text in legend.get_texts()]
    assert "17  Soleus, Cat, 37 °C (hatcher1985)" in texts
    assert "1  Anterior tibialis, Cat, 37 °C (ruch1965), not reachable" in texts
    assert not [text for text in texts if "_37c_" in text]  # names, not ids
    renderer = canvas.get_renderer()
    assert legend.get_window_extent(renderer).x0 >= ax.get_window_extent(renderer).x1
    # every Table 1 row and every fit its own (marker, colour)
    rows = [container.lines[0] for container in ax.containers]  # the errorbars of Table 1
    fits = [line for line in ax.get_lines() if line.get_label().startswith("fit ")]
    styles = [(line.get_marker(), line.get_color()) for line in rows + fits]
    assert len(styles) == len(table) + len(points) == len(set(styles))
    # hollow where the fit landed: 25 points at (44.35, 47.8) with a white face
    landed = [line for line in ax.get_lines() if line.get_label().startswith("_")
              and list(line.get_xdata()) == [44.35] and line.get_markerfacecolor() == "white"]
    assert len(landed) == len(points)
    for axis in (ax.xaxis, ax.yaxis):
        labels = [tick.get_text() for tick in axis.get_ticklabels() if tick.get_text()]
        assert {"10", "20", "50", "100"} <= set(labels)


def test_sbc_rank_histograms_label_their_counts():
    from twitchfit.plots import sbc_rank_figure

    summary = {"parameters": {"k1": {"histogram": {"band_99": [2, 18], "expected": 10.0,
                                                   "counts": [10] * 10, "p_value": 1.0},
                                     "coverage": {"90": {"observed": 0.9}}}},
               "rank_bins": 10, "rank_draws": 99, "n_ranked": 100}
    figure = sbc_rank_figure(summary)
    assert figure.axes[0].get_ylabel() == "replicates per bin"



def test_a_narrow_log_axis_of_the_corner_plot_still_has_several_labels():
    # a 20 % wide posterior around 0.01 (noise_sd of the synthetic trace): one 1-2-5 tick at
    # most inside it
    rng = np.random.default_rng(5)
    samples = np.exp(np.log([0.15, 0.06, 0.0101]) + 0.03 * rng.standard_normal((400, 1, 3)))
    figure = corner_figure(_Posterior(("k1", "k2", "noise_sd"), samples), None, None,
                           [True, True, True])
    FigureCanvasAgg(figure).draw()
    axes = np.array(figure.axes).reshape(3, 3)
    labels = [tick.get_text() for tick in axes[2, 2].get_xticklabels() if tick.get_text()]
    low, high = axes[2, 2].get_xlim()
    inside = [float(text) for text in labels if low <= float(text) <= high]
    assert len(inside) >= 2


def test_a_trace_fit_has_a_residual_panel_under_its_data():
    """Under each trace's panel, the data minus the least-squares model at the fitted samples."""
    from twitchfit.fit.pipeline import build_problem
    from twitchfit.inputs.spec import load_spec

    prepared = build_problem(load_spec("fits/frog_tibialis_10C_trace.toml"))
    problem = prepared.problem
    values = problem.to_natural(problem.initial_coordinates()[None, :])[0]
    figure = fit_figure(problem, prepared.prepared_traces, values)
    assert len(figure.axes) == 2
    residual_axis = figure.axes[1]
    assert residual_axis.get_ylabel().startswith("residual")
    trace = problem.traces[0]
    x, y = residual_axis.lines[0].get_data()
    expected = trace.signal - problem.predicted_trace(problem.full_parameters(values[None, :]),
                                                      trace)[0]
    np.testing.assert_array_equal(x, trace.time_ms)
    np.testing.assert_allclose(y, expected, rtol=0, atol=1e-15)
