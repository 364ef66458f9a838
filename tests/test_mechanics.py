"""Tests of the energetic-viscoelastic reading of the force equation (twitchfit.model.mechanics).

References are independent of twitchfit: the viscoelastic constants are derived by hand in exact
rational arithmetic (:class:`fractions.Fraction`) from the paper's eqs. 18-29; the states come from
the 40-digit ``mpmath.expm`` reference of ``conftest.py``; the calcium peak from its closed form
``t = ln(k1/k2) / (k1 - k2)``; the ODE identity is checked by central differences.
"""
from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest

from twitchfit import PAPER_PARAMETERS
from twitchfit.errors import ParameterError
from twitchfit.model.features import twitch_features
from twitchfit.model.mechanics import (
    internal_forces,
    lead_lag,
    viscoelastic_constants,
    viscoelastic_constants_array,
)

PAPER = PAPER_PARAMETERS.as_dict()
#: dF/dC used for the paper's lead/lag claim (force units per calcium unit); above k2*/k3 = 3.33.
DFORCE_DCALCIUM = 10.0
#: Series stiffness used throughout (force per length).
STIFFNESS = 2.0


def _hand_derived(k2_star: str, k3: str, stiffness: str, dforce_dcalcium: str) -> dict:
    """The constants of eqs. 18-29 in exact rational arithmetic from decimal strings."""
    k2_star, k3 = Fraction(k2_star), Fraction(k3)
    k, dfdc = Fraction(stiffness), Fraction(dforce_dcalcium)
    tau3 = 1 / k3
    tau2_star = dfdc / k2_star
    c1 = k * tau2_star
    c12 = k * tau3
    c2 = c1 * c12 / (c1 - c12)
    return {"tau3": tau3, "tau2_star": tau2_star, "c1": c1, "c12": c12, "c2": c2}


@pytest.mark.parametrize("inputs", [
    ("0.0572", "0.0172", "2.0", "10.0"),   # the paper's rates
    ("0.3", "0.01", "0.5", "100"),
    ("1.5", "0.2", "7.25", "12.5"),
])
def test_viscoelastic_constants_match_hand_derivation(inputs):
    """tau3 = 1/k3, tau2* = dFdC/k2*, c1 = k tau2*, c12 = k tau3, c2 = c1 c12/(c1-c12); rel
    1e-14."""
    reference = _hand_derived(*inputs)
    result = viscoelastic_constants(*(float(x) for x in inputs))
    for name, exact in reference.items():
        assert getattr(result, name) == pytest.approx(float(exact), rel=1e-14, abs=0.0), name
    assert result.positive_dashpot
    assert result.warning is None
    assert result.stiffness == float(inputs[2])
    assert result.dforce_dcalcium == float(inputs[3])


def test_paper_constants_by_hand():
    """The paper's k2* = 0.0572, k3 = 0.0172 with k = 2, dF/dC = 10, against numbers worked out by
    hand.

    tau3 = 1/0.0172 = 2500/43 ms, tau2* = 10/0.0572 = 25000/143 ms, c1 = 2 tau2* = 50000/143,
    c12 = 2 tau3 = 5000/43, and 1/c2 = 1/c12 - 1/c1 = 430/50000 - 143/50000 = 287/50000, so
    c2 = 50000/287 (force ms per length).
    """
    result = viscoelastic_constants(0.0572, 0.0172, STIFFNESS, DFORCE_DCALCIUM)
    assert result.tau3 == pytest.approx(2500 / 43, rel=1e-15)
    assert result.tau2_star == pytest.approx(25000 / 143, rel=1e-15)
    assert result.c1 == pytest.approx(50000 / 143, rel=1e-15)
    assert result.c12 == pytest.approx(5000 / 43, rel=1e-15)
    assert result.c2 == pytest.approx(50000 / 287, rel=1e-14)


@pytest.mark.parametrize("k2_star,k3,dfdc", [(0.0572, 0.0172, 10.0), (0.3, 0.01, 100.0),
                                             (2.0, 1.9, 1.06), (1e-3, 1e-4, 10.5)])
def test_series_dashpot_relation(k2_star, k3, dfdc):
    """1/c12 = 1/c1 + 1/c2 (eq. 18) to 1e-12 relative."""
    result = viscoelastic_constants(k2_star, k3, STIFFNESS, dfdc)
    assert result.positive_dashpot
    assert abs((1.0 / result.c1 + 1.0 / result.c2) * result.c12 - 1.0) < 1e-12


@pytest.mark.parametrize("dfdc", [1.0, 3.0, 0.0572 / 0.0172 * (1 - 1e-9)])
def test_negative_dashpot_flagged(dfdc):
    """dF/dC below k2*/k3 (= 3.3256 at the paper's rates): c1 < c12, c2 < 0, flagged with a
    warning."""
    result = viscoelastic_constants(0.0572, 0.0172, STIFFNESS, dfdc)
    assert result.c1 < result.c12
    assert result.c2 < 0.0
    assert not result.positive_dashpot
    text = result.warning
    assert text is not None and "c2" in text and "negative" in text and "k2*/k3" in text
    summary = result.summary()
    assert summary["positive_dashpot"] is False
    assert summary["warning"] == text


def test_equal_dashpots_flagged_as_infinite():
    """dF/dC exactly k2*/k3 (0.5 / 0.25 = 2, exact in binary): c1 == c12, c2 infinite, None in
    JSON."""
    result = viscoelastic_constants(0.5, 0.25, 3.0, 2.0)
    assert result.c1 == result.c12 == 12.0
    assert math.isinf(result.c2)
    assert not result.positive_dashpot
    assert "infinite" in result.warning
    assert result.summary()["c2"] is None


@pytest.mark.parametrize("name", ["k2_star", "k3", "stiffness", "dforce_dcalcium"])
@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf, "abc", None])
def test_viscoelastic_constants_reject_bad_input(name, bad):
    """Non-positive, non-finite or non-numeric inputs raise ParameterError naming the argument."""
    arguments = {"k2_star": 0.0572, "k3": 0.0172, "stiffness": 2.0, "dforce_dcalcium": 10.0}
    arguments[name] = bad
    with pytest.raises(ParameterError) as info:
        viscoelastic_constants(**arguments)
    assert info.value.field == name
    assert name in info.value.one_line()


def test_array_version_matches_scalar():
    """The vectorised constants (used for posterior samples) equal the scalar ones, incl. c2 < 0 and
    inf."""
    k2_star = np.array([0.0572, 0.0572, 0.5, 1.5])
    k3 = np.array([0.0172, 0.0172, 0.25, 0.2])
    dfdc = 2.0  # above k2*/k3 only for the last; equal for the third
    arrays = viscoelastic_constants_array(k2_star, k3, STIFFNESS, dfdc)
    for i in range(k2_star.size):
        scalar = viscoelastic_constants(k2_star[i], k3[i], STIFFNESS, dfdc)
        for name in ("tau3", "tau2_star", "c1", "c12", "c2"):
            assert arrays[name][i] == pytest.approx(getattr(scalar, name), rel=1e-15), (name, i)


def test_internal_forces_definitions(mp_reference):
    """F_A = (dF/dC) C and F_C = F_A - F, with C and F equal to the 40-digit reference (rel
    1e-12)."""
    times = np.array([0.5, 5.0, 9.7, 20.0, 36.4, 58.0, 120.0, 300.0])
    frame = internal_forces(times, **PAPER, dforce_dcalcium=DFORCE_DCALCIUM)
    assert list(frame.columns) == ["t", "C", "F", "F_A", "F_C"]
    np.testing.assert_array_equal(frame["t"].to_numpy(), times)
    for row, t in zip(frame.itertuples(index=False), times):
        _, calcium, force = mp_reference.states(t, **PAPER)
        assert mp_reference.relative_error(row.C, calcium) < 1e-12
        assert mp_reference.relative_error(row.F, force) < 1e-12
        assert row.F_A == pytest.approx(DFORCE_DCALCIUM * float(calcium), rel=1e-12)
        expected_fc = DFORCE_DCALCIUM * float(calcium) - float(force)
        assert row.F_C == pytest.approx(expected_fc, rel=1e-10, abs=1e-14)
    np.testing.assert_array_equal(frame["F_A"].to_numpy(), DFORCE_DCALCIUM * frame["C"].to_numpy())
    np.testing.assert_array_equal(frame["F_C"].to_numpy(),
                                  frame["F_A"].to_numpy() - frame["F"].to_numpy())


def test_internal_forces_reject_bad_dforce_dcalcium():
    with pytest.raises(ParameterError) as info:
        internal_forces([1.0, 2.0], **PAPER, dforce_dcalcium=-1.0)
    assert info.value.field == "dforce_dcalcium"


def test_ode_identity_by_central_differences():
    """dF/dt = F_A/tau2* - F/tau3 (the paper's eq. 13 in viscoelastic form) on the exact solution.

    Central differences with h = 1e-3 ms: truncation error h^2/6 |F'''| ~ 1e-10 and round-off
    ~ 1e-16 / h, both far below the tolerance of 1e-6 relative to max |dF/dt| over the twitch.
    """
    constants = viscoelastic_constants(PAPER["k2_star"], PAPER["k3"], STIFFNESS, DFORCE_DCALCIUM)
    times = np.linspace(1.0, 400.0, 400)
    h = 1e-3
    plus = internal_forces(times + h, **PAPER, dforce_dcalcium=DFORCE_DCALCIUM)
    minus = internal_forces(times - h, **PAPER, dforce_dcalcium=DFORCE_DCALCIUM)
    here = internal_forces(times, **PAPER, dforce_dcalcium=DFORCE_DCALCIUM)
    numeric = (plus["F"].to_numpy() - minus["F"].to_numpy()) / (2.0 * h)
    ode = here["F_A"].to_numpy() / constants.tau2_star - here["F"].to_numpy() / constants.tau3
    scale = np.max(np.abs(ode))
    assert scale > 0.0
    assert np.max(np.abs(numeric - ode)) < 1e-6 * scale


def test_lead_lag_at_paper_parameters(mp_reference):
    """F_A leads F during the rise and lags after the crossing, which comes after t_c; C peaks
    first."""
    result = lead_lag(**PAPER, dforce_dcalcium=DFORCE_DCALCIUM)
    t_c = float(twitch_features(**PAPER).t_c)
    assert result.leads_during_rise
    assert result.lags_during_relaxation
    assert result.force_peak_time == pytest.approx(t_c, rel=1e-12)
    assert result.crossing_time is not None and result.crossing_time > t_c
    # The crossing is a root of F_A - F by the independent reference (relative to the force there).
    _, calcium, force = mp_reference.states(result.crossing_time, **PAPER)
    gap = DFORCE_DCALCIUM * float(calcium) - float(force)
    assert abs(gap) < 1e-9 * float(force)
    # Calcium peak from the closed form of C: t = ln(k1/k2) / (k1 - k2) = 9.6956 ms; the function
    # reads it off its grid (spacing < 0.05 ms here).
    calcium_peak = math.log(PAPER["k1"] / PAPER["k2"]) / (PAPER["k1"] - PAPER["k2"])
    assert result.active_peak_time == pytest.approx(calcium_peak, abs=0.05)
    assert result.active_peak_time < result.force_peak_time
    # Independent check of the signs on a grid of the reference: F_A > F before t_c ...
    for t in np.linspace(0.5, t_c - 0.5, 12):
        _, calcium, force = mp_reference.states(t, **PAPER)
        assert DFORCE_DCALCIUM * calcium > force, t
    # ... and F_A < F after the crossing (up to 600 ms, where F is 1e-4 of its peak).
    for t in np.linspace(result.crossing_time + 0.5, 600.0, 12):
        _, calcium, force = mp_reference.states(t, **PAPER)
        assert DFORCE_DCALCIUM * calcium < force, t
    assert set(result.summary()) == {"crossing_time", "force_peak_time", "active_peak_time",
                                     "leads_during_rise", "lags_during_relaxation"}


def test_lead_lag_reports_when_the_claim_fails(mp_reference):
    """With dF/dC = 1 (tau2* < tau3) the activation force falls below F before the peak:
    reported."""
    result = lead_lag(**PAPER, dforce_dcalcium=1.0)
    t_c = float(twitch_features(**PAPER).t_c)
    assert not result.leads_during_rise
    assert result.crossing_time is not None and result.crossing_time < t_c
    _, calcium, force = mp_reference.states(30.0, **PAPER)  # between the crossing (19 ms) and t_c
    assert calcium < force
