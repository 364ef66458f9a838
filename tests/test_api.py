"""Tests of the Python interface in :mod:`twitchfit`: defaults, parameter-set forms, tables, lazy
imports and the fit result's methods.

References: the positional form of :func:`twitchfit.twitch_features` and :func:`twitchfit.simulate`
(checked against the high-precision reference in ``test_features.py`` and
``test_closed_form.py``); every other form must give exactly the same numbers.
"""
from __future__ import annotations

import inspect
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

import twitchfit
from spec_writers import features_spec
from twitchfit import PAPER_PARAMETERS, ModelParameters, simulate, twitch_features

PAPER = PAPER_PARAMETERS.as_dict()
HEAVY = ("lmfit", "emcee", "arviz", "matplotlib", "sqlalchemy")


def _run(code: str) -> str:
    """Standard output of ``python -c code`` in a fresh interpreter."""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return done.stdout.strip()


def _positional(parameters: dict):
    return twitch_features(*(parameters[name] for name in twitchfit.PARAMETER_NAMES))


def test_import_loads_no_heavy_dependency():
    code = ("import sys, twitchfit; twitchfit.PAPER_PARAMETERS; "
            f"print(','.join(m for m in {HEAVY!r} if m in sys.modules))")
    assert _run(code) == ""


def test_command_line_parser_loads_no_model_or_fitting_dependency():
    """``twitchfit --help`` builds every sub-command's parser: none of them may import the models
    (numba) or the fitting libraries to do so (an option's choices from the registry did)."""
    code = ("import sys; from twitchfit.cli.main import build_parser; build_parser(); "
            f"print(','.join(m for m in {HEAVY + ('numba',)!r} if m in sys.modules))")
    assert _run(code) == ""


@pytest.mark.slow
def test_model_functions_load_no_fitting_dependency():
    code = ("import sys, twitchfit; twitchfit.simulate(); twitchfit.twitch_features(); "
            "twitchfit.feasibility(36.0, 58.0); "
            f"print(','.join(m for m in {HEAVY!r} if m in sys.modules))")
    assert _run(code) == ""


def test_public_names_resolve_and_unknown_names_raise():
    for name in twitchfit.__all__:
        assert getattr(twitchfit, name) is not None, name
    assert set(twitchfit.__all__) <= set(dir(twitchfit))
    with pytest.raises(AttributeError, match="no_such_name"):
        twitchfit.no_such_name  # noqa: B018


def test_feasibility_is_the_function_and_the_module_is_separate():
    from twitchfit.model import feasibility as module

    assert callable(twitchfit.feasibility)
    assert twitchfit.feasibility is module.feasibility
    assert twitchfit.MINIMUM_RATIO == module.MINIMUM_RATIO
    assert twitchfit.feasibility(36.0, 58.0).feasible


def test_error_classes_are_exported():
    from twitchfit import errors

    for name in ("TwitchfitError", "SpecError", "DataError", "FitError", "ParameterError"):
        assert getattr(twitchfit, name) is getattr(errors, name)
        assert issubclass(getattr(twitchfit, name), twitchfit.TwitchfitError)


def test_run_fit_is_the_pipeline_function_with_its_signature():
    from twitchfit.fit import pipeline

    assert twitchfit.run_fit is pipeline.run_fit
    assert list(inspect.signature(twitchfit.run_fit).parameters) == [
        "spec", "progress", "progress_callback", "checkpoint_dir", "resume"]
    assert twitchfit.FitResult is pipeline.FitResult
    from twitchfit.inputs import spec

    assert twitchfit.load_spec is spec.load_spec


def test_features_default_to_the_paper_parameters():
    assert twitch_features() == _positional(PAPER)


@pytest.mark.parametrize("form", ["dict", "ModelParameters", "Series", "keywords"])
def test_features_accept_every_parameter_set_form(form):
    changed = dict(PAPER, k1=0.2, k3=0.03, p0=1.5)
    argument = {"dict": changed, "ModelParameters": ModelParameters(**changed),
                "Series": pd.Series(changed)}.get(form)
    features = twitch_features(**changed) if argument is None else twitch_features(argument)
    assert features == _positional(changed)


def test_features_overrides_replace_the_parameter_set():
    base = ModelParameters(**dict(PAPER, k1=0.2))
    assert twitch_features(base, k3=0.03) == _positional(dict(PAPER, k1=0.2, k3=0.03))
    assert twitch_features(k3=0.03) == _positional(dict(PAPER, k3=0.03))
    assert twitch_features(parameters={"k2": 0.05}) == _positional(dict(PAPER, k2=0.05))


def test_features_positional_forms_are_kept():
    k1 = pd.Series([0.2, 0.3])
    np.testing.assert_array_equal(twitch_features(k1, 0.29, 0.06, 0.0572, 0.02).t_c,
                                  twitch_features(k1.to_numpy(), 0.29, 0.06, 0.0572, 0.02).t_c)
    five = twitch_features(0.2, 0.29, 0.06, 0.0572, 0.02)  # p0 defaults to 1
    assert five == twitch_features(0.2, 0.29, 0.06, 0.0572, 0.02, 1.0)
    assert twitch_features(0.2, 0.29, 0.06, 0.0572, 0.02, p0=2.0).f_peak == pytest.approx(
        2.0 * five.f_peak, rel=1e-15)


def test_features_of_a_data_frame_give_one_row_per_parameter_set():
    frame = pd.DataFrame({"k1": [0.1578, 0.2, 0.3], "k3": [0.0172, 0.02, 0.025]})
    features = twitch_features(frame)
    for i in range(3):
        single = twitch_features(k1=frame.k1[i], k3=frame.k3[i])
        assert features.t_c[i] == single.t_c and features.f_peak[i] == single.f_peak


@pytest.mark.parametrize("call, field", [
    (lambda: twitch_features(k_1=0.2), "k_1"),
    (lambda: twitch_features({"amplitude": 1.0}), "amplitude"),
    (lambda: twitch_features(0.2, 0.29, 0.06, 0.0572, 0.02, 1.0, 7.0), "parameters"),
    (lambda: twitch_features(0.2, k1=0.3), "k1"),
    (lambda: twitch_features({"k1": 0.2}, 0.29), "k1"),
    (lambda: twitch_features(k1=-1.0), "k1"),
    (lambda: twitch_features({"k2": "fast"}), "k2"),
    (lambda: simulate(k3=0.0), "k3"),
    (lambda: simulate(None, {"nope": 1.0}), "nope"),
])
def test_bad_parameters_name_the_field(call, field):
    with pytest.raises(twitchfit.ParameterError) as caught:
        call()
    assert caught.value.field == field


def test_as_dict_and_to_frame():
    features = twitch_features()
    assert features.as_dict() == {"t_c": features.t_c, "t_half": features.t_half,
                                  "f_peak": features.f_peak, "impulse": features.impulse}
    frame = features.to_frame()
    assert list(frame.columns) == [*twitchfit.PARAMETER_NAMES, "t_c", "t_half", "f_peak", "impulse"]
    assert len(frame) == 1
    assert frame.loc[0, "t_c"] == features.t_c and frame.loc[0, "k3"] == PAPER["k3"]
    assert frame.attrs["units"]["t_c"] == "ms" and frame.attrs["units"]["k1"] == "1/ms"


def test_to_frame_flattens_broadcast_parameters():
    k1 = np.array([[0.1578], [0.2]])
    k3 = np.array([0.0172, 0.02, 0.03])
    features = twitch_features(k1=k1, k3=k3)
    frame = features.to_frame()
    assert len(frame) == 6
    np.testing.assert_array_equal(frame["t_c"], features.t_c.ravel())
    np.testing.assert_array_equal(frame["k1"], np.broadcast_to(k1, (2, 3)).ravel())
    np.testing.assert_array_equal(frame["k3"], np.broadcast_to(k3, (2, 3)).ravel())
    round_trip = twitch_features(frame[list(twitchfit.PARAMETER_NAMES)])
    np.testing.assert_array_equal(round_trip.t_half, frame["t_half"])


def test_simulate_defaults_to_the_paper_twitch_on_the_documented_grid():
    frame = simulate()
    assert list(frame.columns) == ["t", "P", "C", "F"]
    assert len(frame) == 3001 and frame.t.iloc[0] == 0.0 and frame.t.iloc[-1] == 300.0
    np.testing.assert_allclose(np.diff(frame.t), 0.1, rtol=1e-9)
    pd.testing.assert_frame_equal(frame, simulate(frame.t.to_numpy(), **PAPER))


def test_simulate_forms_agree():
    t = np.linspace(0.0, 200.0, 101)
    changed = dict(PAPER, k2=0.05)
    reference = simulate(t, **changed)
    pd.testing.assert_frame_equal(simulate(t, changed), reference)
    pd.testing.assert_frame_equal(simulate(t, ModelParameters(**changed)), reference)
    pd.testing.assert_frame_equal(simulate(t, pd.Series(changed)), reference)
    pd.testing.assert_frame_equal(simulate(t, k2=0.05), reference)
    pd.testing.assert_frame_equal(simulate(t, *changed.values()), reference)
    pd.testing.assert_frame_equal(simulate(t, parameters=PAPER_PARAMETERS, k2=0.05), reference)


@pytest.fixture(scope="module")
def small_fit(tmp_path_factory):
    folder = tmp_path_factory.mktemp("api_spec")
    spec = features_spec(folder, "api_fit", 36.2, 2.0, 58.4, 3.0, max_steps=400, check_every=200,
                         n_starts=2)
    return twitchfit.run_fit(spec, progress=False)


@pytest.mark.slow
def test_fit_result_write_idata_and_plot(small_fit, tmp_path):
    from matplotlib.figure import Figure

    assert isinstance(small_fit, twitchfit.FitResult)
    idata = small_fit.idata
    assert set(small_fit.posterior.names) <= set(idata.posterior.data_vars)
    assert idata.posterior.sizes["chain"] == small_fit.posterior.samples.shape[1]
    figure = small_fit.plot()
    assert isinstance(figure, Figure) and figure.axes
    folder = small_fit.write(tmp_path)
    assert folder == tmp_path / "api_fit"
    assert (folder / "summary.json").is_file() and (folder / "fit.png").is_file()
    assert (folder / "posterior.nc").is_file()
