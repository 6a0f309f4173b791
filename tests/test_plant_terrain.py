"""The plant on natural ground (real Exudyn runs): a wheel over a step follows the circle's
envelope, the vehicle driving onto a side slope rolls over where the tilt table says, and
the scenario keys reach the plant FMU."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from atvsim.scenario import parse_scenario, run_scenario
from plant_exudyn.model import build_quad_bike
from plant_exudyn.outputs import PlantInputs
from plant_exudyn.params import Morphology, SideSlope, default_params
from plant_exudyn.terrain import HeightField
from plant_exudyn.vehicle_tests import tilt_table

from .tiering import split

pytestmark = pytest.mark.exudyn

H = 0.01
R = 0.33  # the ISM's wheel radius [m]


@pytest.mark.slow
def test_a_wheel_rolling_slowly_over_a_step_follows_the_envelope_of_its_circle():
    """The left front wheel of the ISM at 0.2 m/s over a 100 mm step across the path (a
    height field of 1 mm cells): its centre's height, less the tire's static deflection,
    stays within 3 mm of the analytic envelope of a circle of radius R rolling over the
    step (R, then h + sqrt(R^2 - d^2) at a distance d from the edge, then R + h) at every
    point of the crossing; the 3 mm left is the penalty contact's deflection under the push
    against the edge. The wheel rises from 0.24 m before the edge, where a contact at the
    height under the centre would stay flat up to the edge."""
    step_x, height = 1.7, 0.10  # the front wheel starts 0.45 m before it
    z = np.where(np.arange(3001) >= 1700, height, 0.0)
    p = default_params(Morphology.ISM)
    p = replace(
        p, ground=replace(p.ground, height_field=HeightField(0.0, -3.0, 1e-3, 6.0, np.vstack([z, z])))
    )
    model = build_quad_bike(p)
    model.initialize()
    deflection = model.outputs().normal_forces[0] / p.tire.contact_stiffness
    path = []
    for k in range(3000):
        model.set_inputs(PlantInputs(speed_ref=min(0.2, 0.2 * k * H)))
        model.step(k * H, H)
        centre = model.pose().wheel_centres[0]
        path.append((centre[0], centre[2]))
        if centre[0] > step_x + 0.3:
            break
    x, zc = np.array(path).T
    d = step_x - x
    envelope = np.where(
        d <= 0.0,
        R + height,
        np.where(d < R, np.maximum(R, height + np.sqrt(np.maximum(R * R - d * d, 0.0))), R),
    )
    assert x[-1] > step_x + 0.3, "the wheel did not climb the step"
    assert np.max(np.abs(zc - (envelope - deflection))) < 3e-3
    before = np.argmin(np.abs(x - (step_x - 0.1)))  # 10 cm before the edge: already 8.4 cm up
    assert zc[before] - (R - deflection) > 0.08


@pytest.mark.slow
def test_driving_straight_onto_a_side_slope_rolls_over_at_the_tilt_table_angle():
    """At 3 m/s along y = 0 onto a side slope that steepens from 0 to 40 deg over 150 m (a
    driver steering to hold the line and the heading), the paper's ISM rolls over where the
    tilt table lifts both its uphill wheels, atan(Ktt), within 1 deg. The slope steepens by
    at most 1.5 deg/s there, slowly enough to be quasi-static, as the tilt table's 0.25 deg/s."""
    p = default_params(Morphology.ISM)
    expected = math.degrees(math.atan(tilt_table(p).ktt))
    slope = SideSlope(x_start=5.0, transition=150.0, angle=math.radians(40.0))
    p = replace(p, tire=replace(p.tire, mu=1.5), ground=replace(p.ground, slope=slope))  # the deck's grip
    model = build_quad_bike(p)
    model.initialize()
    out = model.outputs()
    for k in range(8000):
        steer = -0.6 * out.position[1] - 1.5 * out.yaw  # hold y = 0, heading +x
        model.set_inputs(PlantInputs(speed_ref=min(3.0, 1.0 * k * H), steering=max(-0.3, min(0.3, steer))))
        out = model.step(k * H, H)
        if out.rollover:
            break
    assert out.rollover, f"no rollover up to a cross slope of {math.degrees(out.cross_slope):.1f} deg"
    angle = math.degrees(out.cross_slope)
    assert angle == pytest.approx(expected, abs=1.0), (angle, expected)


def _scenario(ground: str, stop: float = 3.0, speed: float = 3.0) -> dict:
    text = f"""
system = "plant"
stop = {stop}
[ground]
mu = 0.9
{ground}
[inputs.speed]
kind = "ramp"
start = 0.0
end = 1.0
from = 0.0
to = {speed}
[outputs]
variables = ["plant.LLT", "plant.roll", "plant.cross_slope", "plant.Fn_FL", "plant.Fn_FR",
    "plant.seat_acc_z", "plant.x"]
"""
    import tomllib

    return {**tomllib.loads(text), "__source__": "terrain.toml"}


#: each scenario key of natural ground, with how it must change the run against flat ground
GROUND_CASES = {
    "bump": "[[ground.bump]]\nx_start = 3.0\nlength = 0.4\nheight = 0.06\ny_min = 0.0\ny_max = 2.0",
    "ditch": "[[ground.bump]]\nx_start = 3.0\nlength = 0.8\nheight = -0.08",
    "slope": '[ground.terrain]\nkind = "slope"\nx_start = 0.5\ntransition = 2.0\nangle = 0.1',
    "iso8608": '[ground.terrain]\nkind = "iso8608"\nclass = "D"\nseed = 2\nlength = 100.0',
    "patch": "[[ground.patch]]\nx_min = 2.0\nx_max = 9.0\ny_min = 0.0\ny_max = 2.0\nmu = 0.2",
    "file": '[ground.terrain]\nkind = "file"\npath = "{csv}"',
}


@pytest.fixture(scope="module")
def flat_run(tmp_path_factory):
    """The same run on flat ground, once for every case."""
    return run_scenario(parse_scenario(_scenario("")), tmp_path_factory.mktemp("flat"))


@pytest.mark.parametrize("key", split(GROUND_CASES, default=("bump", "slope", "iso8608", "patch")))
def test_every_ground_key_reaches_the_plant_fmu_and_changes_the_run(key, flat_run, tmp_path):
    """Each scenario key of natural ground, run through the plant FMU and the master: a bump
    under the left wheels only loads the left front more than the right, a ditch unloads the front,
    a side slope gives the cross slope, ISO roughness shakes the seat, a patch limited across
    the path, a height-field file with its grip."""
    flat = flat_run
    csv = tmp_path / "field.csv"
    rows = [
        (x, y, 0.05 if 4.0 <= x <= 4.5 else 0.0, 0.4)
        for x in np.arange(0.0, 10.01, 0.25)
        for y in (-3.0, 3.0)
    ]
    csv.write_text("x,y,z,mu\n" + "\n".join(f"{x:g},{y:g},{z:g},{m:g}" for x, y, z, m in rows) + "\n")
    r = run_scenario(parse_scenario(_scenario(GROUND_CASES[key].format(csv=csv))), tmp_path / key)
    assert r.status.value == "completed", (key, r.reason)
    checks = {
        "bump": lambda: (
            r["plant.Fn_FL"].max() > 1.3 * flat["plant.Fn_FL"].max()
            and r["plant.Fn_FL"].max() > 1.2 * r["plant.Fn_FR"].max()
        ),  # the left meets it
        "ditch": lambda: r["plant.Fn_FL"].min() < 0.7 * flat["plant.Fn_FL"].min(),
        "slope": lambda: r["plant.cross_slope"][-1] == pytest.approx(0.1, abs=0.01),
        "iso8608": lambda: np.std(r["plant.seat_acc_z"]) > 5 * np.std(flat["plant.seat_acc_z"]),
        "file": lambda: r["plant.Fn_FL"].max() > 1.2 * flat["plant.Fn_FL"].max(),
        "patch": lambda: not np.array_equal(r["plant.roll"], flat["plant.roll"]),  # the grip differs across
    }
    assert checks[key](), key


def test_a_bad_ground_value_is_refused_before_the_run_at_its_key(tmp_path):
    from cosim.errors import InvalidSystemError

    bad = tmp_path / "bad.csv"
    bad.write_text("x,y,z\n0,0,0\n1,0,0\n3,0,0\n0,1,0\n1,1,0\n3,1,0\n")
    cases = {
        '[ground.terrain]\nkind = "iso8608"\nclass = "Z"\nseed = 1\nlength = 10.0': "ground.terrain[0].class",
        f'[ground.terrain]\nkind = "file"\npath = "{bad}"': "not regular",
        "[[ground.bump]]\nx_start = 1.0\nlength = 500.0\nheight = 0.1": "longer than the run",
        "[[ground.patch]]\nx_min = 0.0\nx_max = 5.0\nmu = 0.3\n"
        "[[ground.patch]]\nx_min = 4.0\nx_max = 8.0\nmu = 0.6": "ground.patch[1]: overlaps",
        '[ground.terrain]\nkind = "dune"': "not a terrain kind",
        "[[ground.bump]]\nx_start = 1.0\nlength = 1.0": "ground.bump[0].height: missing",
    }
    for text, says in cases.items():
        with pytest.raises(InvalidSystemError, match=None) as err:
            parse_scenario(_scenario(text))
        assert says in str(err.value), (text, str(err.value))
    assert Path(bad).is_file()
