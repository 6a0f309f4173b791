"""A start in steady motion (issue 26 §A): ``[vehicle] start_speed`` reaches the plant as
its parameter ``start_speed``, and at t = 0 every body moves at it along the heading, the
wheels roll without slip and the PI driver holds it; out of its range it is refused before
the run, at its key. The run is the real plant FMU (Exudyn) on atvsim's master."""

from __future__ import annotations

import numpy as np
import pytest

from atvsim.scenario import parse_scenario, run_scenario, scenario_system
from cosim import InvalidSystemError
from plant_exudyn.params import default_params

V0 = 4.0  # m/s


def doc(vehicle: dict, speed: float = V0, stop: float = 2.0) -> dict:
    return {"__source__": "start.toml", "stop": stop, "vehicle": vehicle, "inputs": {"speed": speed}}


@pytest.mark.exudyn
def test_a_start_speed_is_steady_straight_motion_from_t_0():
    """Flat ground, straight, the speed profile at the start speed: an equilibrium of the
    model (no rolling resistance, no drag), so what is left is the static equilibrium's
    residual, each tire's force converged to 0.1 N (``_FORCE_TOLERANCE``):

    - speed: 4 x 0.1 N on the vehicle's 250 kg for the 2 s, unopposed by the driver, would
      change it by 3.2e-3 m/s; the bound is 5e-3 m/s (measured 2.8e-6 m/s; from rest the
      error is the whole 4 m/s at t = 0);
    - slip: the regularised friction carries 0.1 N at a slip speed of v_reg 0.1 N / (mu Fn),
      on the lightest tire (540 N) 9e-6 m/s, a slip ratio of 2.3e-6 at 4 m/s; the bound is
      1e-5 (measured 3.0e-8);
    - LLT: 1e-3, a lateral acceleration of 0.01 m/s^2 (LLT = 2 h a_y / (c g)), nothing
      beside any turn's (measured 7.2e-5, likely from the wheels' 1e-5 rad of toe at rest).
    """
    r = run_scenario(doc({"start_speed": V0}))
    assert r.status.value == "completed" and r["time"][-1] == pytest.approx(2.0)
    speed = r["plant.forward_speed"]
    assert speed[0] == pytest.approx(V0, abs=1e-9)
    assert float(np.max(np.abs(speed - V0))) < 5e-3
    radius = default_params().geometry.wheel_radius_rear
    for w in ("FL", "FR", "RL", "RR"):
        assert r[f"plant.wheel_spin_{w}"][0] == pytest.approx(V0 / radius, rel=1e-6), w
        assert float(np.max(np.abs(r[f"plant.g_{w}"]))) < 1e-5, w
    assert float(np.max(np.abs(r["plant.LLT"]))) < 1e-3
    assert float(np.max(np.abs(r["plant.drive_torque_applied"]))) < 1.0  # N m: nothing to hold against
    assert r["plant.x"][-1] == pytest.approx(2.0 * V0, abs=0.01)


@pytest.mark.compiler  # scenario_system builds the plant FMU, which compiles its log shim
def test_the_start_speed_reaches_the_plant_and_a_mismatch_is_a_note():
    scenario = parse_scenario(doc({"start_speed": V0}))
    plant = next(c for c in scenario_system(scenario).components if c.name == "plant")
    assert plant.parameters["start_speed"] == V0
    assert not scenario.notes
    assert "start_speed" not in next(iter(parse_scenario(doc({})).notes), "")
    (note,) = parse_scenario(doc({"start_speed": V0}, speed=0.0)).notes
    assert "vehicle.start_speed" in note and "starts at 0 m/s" in note


@pytest.mark.parametrize("value", [40.0, -1.0, "fast", float("nan")])
def test_a_start_speed_out_of_range_is_refused_naming_the_key_and_range(value):
    with pytest.raises(InvalidSystemError) as err:
        parse_scenario(doc({"start_speed": value}))
    (problem,) = err.value.problems
    assert "vehicle.start_speed" in str(problem) and "[0, 30] m/s" in str(problem), problem


def test_the_plants_parameter_is_refused_out_of_range_too():
    with pytest.raises(InvalidSystemError, match=r"vehicle\.parameters\.start_speed.*\[0, 30\] m/s"):
        parse_scenario(doc({"parameters": {"start_speed": 31.0}}))
