"""A scenario's [sensors] and [estimator] sections (issue 25 §3): the grade, the seed, the
IMU's mount and any channel parameter, and the estimator's parameters, each checked before
the run with its key and what is valid; the values the standard system's sensors, estimator
and plant then take."""

from __future__ import annotations

import pytest

from atvsim import scenario as sc
from controllers import sensors
from controllers.estimator import ROLL_MODELS
from cosim.errors import InvalidInputError
from fmus.sensors.build import preset_values


def doc(**sections) -> dict:
    return {"system": "plant+wsm", "stop": 1.0, "__source__": "s.toml", **sections}


_AT_MOST = "at most 254 samples (gnss_latency * gnss_rate = 320)"
BAD = [
    (
        {"sensors": {"preset": "military"}},
        "sensors.preset: 'military' is not valid; valid values: 'ideal', 'consumer', 'automotive'",
    ),
    ({"sensors": {"seed": -1}}, "sensors.seed: must be an integer in [0, 2147483647]"),
    ({"sensors": {"seed": 1.5}}, "sensors.seed: must be an integer in [0, 2147483647]"),
    ({"sensors": {"mount": {"x": 5.0}}}, "sensors.mount.x: must be a finite number in [-1, 3], got 5.0"),
    ({"sensors": {"mount": {"w": 0.0}}}, "sensors.mount.w: unknown key"),
    ({"sensors": {"mount": [0.4, 0.0, 0.3]}}, "sensors.mount: must be a table of x, y, z [m]"),
    ({"sensors": {"rate": 10}}, "sensors.rate: unknown key"),
    (
        {"sensors": {"parameters": {"gyro_noise_density": -0.01}}},
        "sensors.parameters.gyro_noise_density: -0.01 is outside its range [0, 1000] rad/s/sqrt(Hz)",
    ),
    (
        {"sensors": {"parameters": {"gyro_noise": 0.01}}},
        "sensors.parameters.gyro_noise: the atvsim_sensors FMU has no parameter 'gyro_noise'",
    ),
    (
        {"sensors": {"parameters": {"gnss_latency": 8.0, "gnss_rate": 40.0}}},
        f"sensors.parameters: gnss_latency = 8.0: {_AT_MOST} (the other parameters the preset's)",
    ),
    (
        {"estimator": {"parameters": {"tau_roll": 0.0}}},
        "estimator.parameters.tau_roll: 0.0 is outside its range [0.001, 1000] s",
    ),
    (
        {"estimator": {"parameters": {"drive": 3}}},
        "estimator.parameters: drive = 3: must be 2 (rear wheels driven) or 4 (all four) "
        "(the other parameters as set for the vehicle)",
    ),
]


@pytest.mark.parametrize(("sections", "message"), BAD, ids=[m.split(":")[0] for _, m in BAD])
def test_a_bad_sensor_or_estimator_value_names_its_key(sections, message):
    with pytest.raises(InvalidInputError) as err:
        sc.parse_scenario(doc(**sections))
    assert f"s.toml: {message}" in str(err.value), str(err.value)


def test_the_default_is_the_automotive_grade_and_the_section_sets_the_devices():
    assert sc.parse_scenario(doc()).sensors == sc.Sensors("automotive", 0, (None, None, None))
    scenario = sc.parse_scenario(
        doc(
            vehicle={"morphology": "SISM", "pilot": True, "drive": "4WD"},
            sensors={
                "preset": "consumer",
                "seed": 7,
                "mount": {"x": 0.6, "z": 0.4},
                "parameters": {"gyro_noise_density": 0.01},
            },
            estimator={"parameters": {"tau_roll": 2.0}},
        )
    )
    assert scenario.sensors == sc.Sensors("consumer", 7, (0.6, None, 0.4))
    base = sc._device_parameters(scenario)
    assert base["sensors"] == preset_values("consumer", 7)
    assert base["estimator"] == {"drive": 4, **ROLL_MODELS["SISM_pilot"].values(), "imu_x": 0.6, "imu_z": 0.4}
    plant = sc._plant_parameters(scenario)
    assert (plant["imu_x"], plant["imu_z"]) == (0.6, 0.4) and "imu_y" not in plant
    assert scenario.settings["sensors"].parameters == {"gyro_noise_density": 0.01}
    assert scenario.settings["estimator"].parameters == {"tau_roll": 2.0}
    assert (
        sensors.PRESETS["consumer"].gyro.noise_density != 0.01
    )  # the section's value wins (over the preset)


def test_a_plant_only_scenario_leaves_the_plant_as_it_was():
    """No [sensors] mount: the plant keeps its own mount (Fig. 6's run is unchanged)."""
    plant = sc._plant_parameters(sc.parse_scenario({"stop": 1.0, "__source__": "p.toml"}))
    assert not any(k.startswith("imu_") for k in plant)
