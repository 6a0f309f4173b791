"""The controller's design checks (python-control) on the real plant FMU."""

from __future__ import annotations

import math

import pytest

from atvsim.design import run
from controllers import design
from plant_exudyn.params import default_params


@pytest.fixture(scope="module")
def report():
    return run()


@pytest.mark.exudyn
def test_identified_mass_is_the_vehicle_plus_its_wheels_inertia(report):
    p = default_params()
    # all four wheels turn with the vehicle: m + 4 I/r², I = m_w r²/2 for a disc
    expected = p.masses.vehicle_mass + 4 * 0.5 * p.masses.wheel_mass
    assert report.vehicle.m_eff == pytest.approx(expected, rel=0.02)
    assert report.vehicle.rms < 0.1


@pytest.mark.exudyn
def test_speed_loops_have_margins(report):
    assert report.inner.phase_margin > 45.0
    assert math.isinf(report.inner.gain_margin) or report.inner.gain_margin > 2.0
    assert report.outer_peak < 1.0  # small-gain: the limiter's loop cannot destabilise


@pytest.mark.heavy
def test_pfc_reference_is_the_zoh_discretised_lag():
    assert design.pfc_matches_zoh_lag(0.02, 1.0) < 1e-12
    assert design.pfc_lambda(0.02, 1.0) ** 50 == pytest.approx(math.exp(-3.0))  # 95 % in T_close
