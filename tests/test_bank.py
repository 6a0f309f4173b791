"""Banked ground (the WSM's φ_r input): the indicator and the controller receive the
ground's bank angle as the estimator makes it from the sensors (the automotive grade,
the default), and the WSM FMU's LLT then matches the Exudyn plant's on a slope."""

from __future__ import annotations

import numpy as np
import pytest

from atvsim.scenario import parse_scenario, run_scenario, scenario_system

pytestmark = pytest.mark.exudyn

BANK = 0.08  # rad, the left side higher


def doc(system: str, bank: float = BANK) -> dict:
    return {
        "__source__": "<bank test>",
        "description": "straight on a banked slope, then a gentle left turn",
        "system": system,
        "stop": 8.0,
        "vehicle": {"morphology": "ISM"},
        "ground": {"mu": 1.0, "bank_angle": bank},
        "inputs": {
            "speed": {"kind": "ramp", "start": 0.0, "end": 3.0, "from": 0.0, "to": 5.0},
            "steering": {"kind": "ramp", "unit": "deg", "start": 5.0, "end": 6.0, "from": 0.0, "to": 4.0},
        },
        "outputs": {
            "variables": ["plant.LLT", "plant.cross_slope", "plant.yaw", "wsm.llt", "estimator.bank_angle"],
            "interval": 0.02,
        },
    }


def test_the_estimated_bank_reaches_the_indicator_and_the_controller():
    spec = scenario_system(parse_scenario(doc("plant+wsm+controller")))
    links = {(c.source, c.target) for c in spec.connections}
    assert {
        ("estimator.bank_angle", "wsm.bank_angle"),
        ("estimator.bank_angle", "controller.bank_angle"),
    } <= links
    assert not any(c.source == "plant.cross_slope" for c in spec.connections)


@pytest.fixture(scope="module")
def banked_run():
    """The plant and WSM FMUs on the banked slope, run once for the tests below."""
    return run_scenario(doc("plant+wsm"))


def test_the_plant_reads_the_cross_slope_across_its_heading(banked_run):
    """asin(sin φ_r cos ψ): the full bank heading along x, none heading along the slope."""
    r = banked_run
    slope, yaw = r["plant.cross_slope"], r["plant.yaw"]
    np.testing.assert_allclose(slope, np.arcsin(np.sin(BANK) * np.cos(yaw)), rtol=1e-9, atol=1e-12)
    assert slope[0] == pytest.approx(BANK, rel=1e-6) and np.ptp(yaw) > 0.5  # the turn changes it


def test_the_estimator_reads_the_bank_across_the_heading(banked_run):
    """The automotive sensors (seed 0) through the estimator: the bank across the heading
    within 0.02 rad (the accelerometer's turn-on bias, 20 mg, is 0.02 rad of tilt) at rest,
    straight and in the turn."""
    r = banked_run
    t, truth, est = r["time"], r["plant.cross_slope"], r["estimator.bank_angle"]
    after = t >= 0.5
    assert np.max(np.abs(est[after] - truth[after])) < 0.02


def test_on_a_bank_the_wsm_fmu_tracks_the_plant(banked_run):
    r = banked_run
    t, plant, wsm = r["time"], r["plant.LLT"], r["wsm.llt"]
    straight = (t > 3.5) & (t < 5.0)  # at speed, straight: the slope alone loads the right wheels
    assert np.mean(plant[straight]) > 0.1
    assert np.mean(wsm[straight]) == pytest.approx(np.mean(plant[straight]), abs=0.02)
    turning = t > 7.0  # a left turn on top: both load the right wheels
    assert np.mean(plant[turning]) > np.mean(plant[straight]) + 0.1
    assert np.mean(wsm[turning]) == pytest.approx(np.mean(plant[turning]), abs=0.03)
