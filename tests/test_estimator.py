"""The device's estimator (issue 25 §2): the Python reference (controllers/estimator.py)
and the C FMU (fmus/estimator) on shared vectors (tests/data/estimator_vectors.json);
the estimator against values computed apart from it (a vehicle at rest on a bank, a
steady level turn, a gyro's bias at rest, a slipping driven axle); and the roll gradients
of the four vehicles measured again on the plant.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from controllers import estimator as e
from controllers import sensors

DATA = Path(__file__).parent / "data"
VECTORS = json.loads((DATA / "estimator_vectors.json").read_text())
RTOL, ATOL = 1e-9, 1e-12
G = 9.81
P = e.EstimatorParams()


def case_params(case: dict) -> e.EstimatorParams:
    return e.with_values(P, **case.get("values", {}))


def run_python(params: e.EstimatorParams, readings, dt: float) -> np.ndarray:
    state = e.initial_state(params)
    rows = [state.outputs]
    for r in readings[1:]:
        state, out = e.step(state, list(r), dt, params)
        rows.append(out)
    return np.array(rows)


def rest_on_bank(bank: float, k: float = P.roll_gradient) -> list[float]:
    """The readings of a vehicle at rest on a bank raising the left by ``bank`` [rad]: the
    chassis rolled by bank + K g sin(roll) (the suspension's own roll), solved apart."""
    roll = bank
    for _ in range(50):
        roll = bank + k * G * math.sin(roll)
    return [0.0, 0.0, 0.0, 0.0, G * math.sin(roll), G * math.cos(roll), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]


@pytest.mark.parametrize("case", VECTORS["cases"], ids=lambda c: c["name"])
def test_python_reference_reproduces_the_vectors(case):
    out = run_python(case_params(case), case["inputs"], case["dt"])
    np.testing.assert_allclose(out, case["outputs"], rtol=RTOL, atol=ATOL)


def test_a_vehicle_at_rest_on_a_bank_gives_back_the_bank():
    """At rest on 0.1 rad (and -0.2 rad) the bank comes back within 1e-6 rad, and the
    chassis' own roll is the suspension's K g sin(roll) more."""
    for bank in (0.1, -0.2):
        r = rest_on_bank(bank)
        out = run_python(P, [r] * 301, 0.01)[-1]
        got = dict(zip(e.OUTPUTS, out, strict=True))
        assert got["bank_angle"] == pytest.approx(bank, abs=1e-6)
        assert got["roll"] == pytest.approx(math.atan2(r[4], r[5]), abs=1e-9)
        assert got["stationary"] == 1.0 and got["speed"] == 0.0


def test_a_steady_level_turn_gives_no_bank():
    """A steady left turn at 6 m/s and 0.34 rad/s on level ground: the accelerometer reads
    the centripetal v r and the chassis' roll K fy, the gyro the yaw rate tilted with the
    chassis, the front pickups the front axle's speed (the rear's and L r across it). The
    bank comes back 0 within 1e-6 rad (the centripetal part removed), the roll the
    chassis' within 1e-6, the speed the rear axle's to 1e-12."""
    v, r, delta = 6.0, 0.34, 0.07
    p = e.with_values(P, imu_x=0.0, imu_z=0.0)  # a mount on the rear axle: no lever arm
    roll = 0.0
    for _ in range(50):  # the chassis rolls by K fy
        roll = p.roll_gradient * (v * r * math.cos(roll) + G * math.sin(roll))
    fy = v * r * math.cos(roll) + G * math.sin(roll)
    fz = G * math.cos(roll) - v * r * math.sin(roll)
    wz = r * math.cos(roll)  # the gyro's z: the chassis rolled in the turn
    wf = math.hypot(v, p.wheelbase * wz) / p.wheel_radius_front
    readings = [0.0, r * math.sin(roll), wz, 0.0, fy, fz, wf - 0.3, wf + 0.3]
    readings += [1.2 * v / 0.33, 1.2 * v / 0.33, v, delta]  # the driven rear wheels slip
    got = dict(zip(e.OUTPUTS, run_python(p, [readings] * 4001, 0.01)[-1], strict=True))
    assert got["bank_angle"] == pytest.approx(0.0, abs=1e-6)
    assert got["roll"] == pytest.approx(roll, abs=1e-6)
    assert got["speed"] == pytest.approx(v, rel=1e-12)
    # without the centripetal correction the accelerometer alone would say atan(fy / fz)
    assert math.atan2(fy, fz) - p.roll_gradient * fy > 0.18


def test_the_gyro_bias_at_rest_is_estimated():
    """The automotive sensors at rest for 2 s, then pulling away: each gyro axis' bias is
    the sensor's own turn-on bias (its draw, read from the sensor model's state) within
    2e-4 rad/s (its white noise over 1.8 s, and its bias instability), held once moving."""
    params = sensors.AUTOMOTIVE
    rest = [0.0, 0.0, 0.0, 0.0, 0.0, sensors.G0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    state = sensors.initial_state(params, 7, rest)
    names = list(sensors.READINGS)
    order = [names.index(n) for n in e.INPUTS]
    est = e.initial_state(P)
    for k in range(300):
        moving = k >= 200
        truth = list(rest)
        if moving:  # 2 m/s on every wheel, the accelerometer pulling
            truth[6:10] = [2.0 / 0.33] * 4
            truth[3] = 1.0
        state, readings = sensors.step(state, truth, k * 0.01, 0.01, params)
        est, out = e.step(est, [readings[i] for i in order], 0.01, P)
        got = dict(zip(e.OUTPUTS, out, strict=True))
        assert got["stationary"] == (1.0 if k in range(20, 200) else got["stationary"])
        if got["stationary"]:
            last = [got[f"gyro_bias_{a}"] for a in "xyz"]
    drawn = [state.channels[i].b0 for i in range(3)]
    assert max(abs(b) for b in drawn) > 1e-3  # a bias to find
    np.testing.assert_allclose(last, drawn, atol=2e-4)
    assert got["stationary"] == 0.0 and [got[f"gyro_bias_{a}"] for a in "xyz"] == last


def test_speed_from_the_undriven_wheels_when_the_driven_axle_slips():
    """2WD (rear driven) spinning its rear wheels by 50 %: the speed is the front wheels';
    4WD with the rear spinning: the slower axle's (the front)."""
    v = 5.0
    readings = [0.0, 0.0, 0.0, 0.0, 0.0, G, v / 0.33, v / 0.33, 1.5 * v / 0.33, 1.5 * v / 0.33, 0.0, 0.0]
    for drive in (2, 4):
        p = e.with_values(P, drive=drive)
        assert e.wheel_speed(readings, 0.0, p) == pytest.approx(v, rel=1e-12)
        out = run_python(p, [readings] * 200, 0.01)[-1]
        assert out[0] == pytest.approx(v, rel=1e-9)
    front_slips = [*readings[:6], 1.5 * v / 0.33, 1.5 * v / 0.33, v / 0.33, v / 0.33, 0.0, 0.0]
    assert e.wheel_speed(front_slips, 0.0, e.with_values(P, drive=4)) == pytest.approx(v, rel=1e-12)


def test_a_drive_other_than_2_or_4_is_refused():
    with pytest.raises(ValueError, match="drive = 3: must be 2"):
        e.initial_state(e.with_values(P, drive=3))
    assert e.EstimatorParams().problems() == []


# ------------------------------------------------------------------ the C FMU


@pytest.fixture(scope="module")
def estimator_fmu(tmp_path_factory):
    from fmus.estimator.build import build_estimator_fmu

    return build_estimator_fmu(tmp_path_factory.mktemp("estimator"))


def run_fmu(fmu: Path, case: dict) -> np.ndarray:
    from fmus.estimator.build import start_values

    md = read_model_description(str(fmu))
    refs = {v.name: v.valueReference for v in md.modelVariables}
    slave = FMU2Slave(
        guid=md.guid, unzipDirectory=extract(str(fmu)), modelIdentifier="atvsim_estimator", instanceName="e"
    )
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    for name, value in start_values(case_params(case)).items():
        (slave.setInteger if isinstance(value, int) else slave.setReal)([refs[name]], [value])
    ins = [refs[n] for n in e.INPUTS]
    outs = [refs[n] for n in e.OUTPUTS[:-1]]

    def read() -> list[float]:
        return [*slave.getReal(outs), float(slave.getBoolean([refs["stationary"]])[0])]

    slave.enterInitializationMode()
    slave.setReal(ins, case["inputs"][0])
    slave.exitInitializationMode()
    rows = [read()]
    for k in range(1, len(case["inputs"])):
        slave.setReal(ins, case["inputs"][k])
        slave.doStep((k - 1) * case["dt"], case["dt"])
        rows.append(read())
    slave.terminate()
    slave.freeInstance()
    return np.array(rows)


@pytest.mark.compiler
def test_fmu_validates_and_declares_no_output_reads_the_steering(estimator_fmu):
    assert validate_fmu(str(estimator_fmu)) == []
    md = read_model_description(str(estimator_fmu))
    inputs = [v for v in md.modelVariables if v.causality == "input"]
    reads = [v.name for v in inputs if v.name != "steering_angle"]
    assert md.outputs and all([d.name for d in u.dependencies] == reads for u in md.outputs)


@pytest.mark.compiler
@pytest.mark.parametrize("case", VECTORS["cases"], ids=lambda c: c["name"])
def test_c_fmu_reproduces_the_vectors(estimator_fmu, case):
    np.testing.assert_allclose(run_fmu(estimator_fmu, case), case["outputs"], rtol=RTOL, atol=ATOL)


@pytest.mark.compiler
def test_fmi3_variant_validates(tmp_path):
    from fmus.estimator.build import build_estimator_fmu

    assert validate_fmu(str(build_estimator_fmu(tmp_path, fmi_version="3.0"))) == []


# ------------------------------------------------------------------ the plant


@pytest.mark.slow
@pytest.mark.exudyn
@pytest.mark.parametrize("vehicle", sorted(e.ROLL_MODELS))
def test_the_roll_gradients_are_the_plants(vehicle):
    """K = the chassis' roll against the ground over accel_y at the IMU, on the plant: at
    rest on a 0.1 rad bank and in a steady 6 m/s turn (3-4 deg of steering); each within
    6 % of the table's value, which is their mean."""
    from atvsim.scenario import parse_scenario, run_scenario

    morphology, pilot = vehicle.split("_")
    measured = []
    for bank, speed, steer in ((0.1, 0.0, 0.0), (0.0, 6.0, 4.0 if morphology == "ISM" else 3.0)):
        doc = {
            "stop": 1.0 if speed == 0.0 else 8.0,
            "system": "plant",
            "vehicle": {"morphology": morphology, "pilot": pilot == "pilot"},
            "ground": {"mu": 1.0, "bank_angle": bank},
            "outputs": {"variables": ["plant.roll", "plant.specific_force_y"], "interval": 0.1},
            "__source__": "k.toml",
        }
        if speed:
            doc["inputs"] = {
                "speed": {"kind": "ramp", "start": 0.0, "end": 2.0, "from": 0.0, "to": speed},
                "steering": {
                    "kind": "ramp",
                    "unit": "deg",
                    "start": 2.0,
                    "end": 3.0,
                    "from": 0.0,
                    "to": steer,
                },
            }
        result = run_scenario(parse_scenario(doc))
        measured.append(result["plant.roll"][-1] / result["plant.specific_force_y"][-1])
    for k in measured:
        assert k == pytest.approx(e.ROLL_MODELS[vehicle].gradient, rel=0.06), measured
