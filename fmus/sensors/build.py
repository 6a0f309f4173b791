"""Build the sensor models as a native FMI 2.0 co-simulation FMU (no Python at run time).

``VARIABLES`` defines every FMU variable once (name, type, causality, unit, and the C
field of ``SensorsData`` in ``sensors_data.h``); ``fmus/ctable.py`` makes
``modelDescription.xml`` and the C tables from it. Each parameter's range is the model's
own (``controllers.sensors.RANGES`` and ``SEED``). The parameters' start values are a
preset's (``controllers.sensors.PRESETS``; the standard FMU's is ``DEFAULT_PRESET``, the
automotive grade); setting parameters applies another (:func:`preset_values`).

The inputs are the plant's truth signals, named as the plant's outputs
(``plant_exudyn.outputs``: ``omega_x``, ``specific_force_x``, ``wheel_spin_FL``, ...;
``steering`` is the plant's ``steering_angle``, ``speed`` its ``speed``), the outputs the
readings (``gyro_x``, ``accel_x``, ``wheel_speed_FL``, ``steering_angle``, ``gnss_speed``).

Call order: ``build_sensors_fmu(dest, preset="automotive", seed=0) -> Path`` of
``atvsim_sensors.fmu``.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from controllers import sensors
from controllers.sensors import CHANNELS, GROUPS, RANGES, SEED, UNITS, SensorParams
from fmus.ctable import TableModel, Var, build_table_fmu, with_starts
from fmus.ctable import parameter_problems as parameter_problems_of

HERE = Path(__file__).resolve().parent
MODEL_IDENTIFIER = "atvsim_sensors"

#: what each channel parameter is (controllers.sensors.ChannelParams)
_FIELDS = {
    "rate": "sample rate",
    "latency": "a reading is the last sample at least this old",
    "noise_density": "white noise density: the ARW, the Allan deviation at 1 s",
    "bias_turn_on": "standard deviation of the bias drawn at turn-on",
    "offset": "fixed bias",
    "bias_instability": "bias instability B: the flat Allan deviation / 0.664",
    "bias_random_walk": "the bias's random walk (rate random walk) K",
    "scale_error": "standard deviation of the scale-factor error drawn at turn-on",
    "resolution": "quantisation step (one LSB); 0: none",
    "full_scale": "the reading saturates at +- this",
}
_WHAT = {
    "gyro": "gyro",
    "accel": "accelerometer",
    "wheel": "wheel-speed pickups",
    "steering": "steering angle sensor",
    "gnss": "GNSS speed",
}
_TRUTH = {
    "gyro": "the chassis' angular velocity about its {axis} axis (chassis frame)",
    "accel": "the specific force at the IMU mount along the chassis' {axis} axis",
    "wheel": "the {axis} wheel's spin about its axle",
    "steering": "the steering angle applied (the plant's steering_angle)",
    "gnss": "the horizontal speed of the rear-axle centre (the plant's speed)",
}


def _channel_variables() -> list[Var]:
    """The truth inputs and the readings, in controllers.sensors.CHANNELS' order."""
    inputs, outputs = [], []
    for i, (reading, group, truth) in enumerate(CHANNELS):
        axis = reading.rsplit("_", 1)[-1]
        unit = UNITS[group]
        inputs.append(Var(truth, "Real", "input", f"truth[{i}]", unit, _TRUTH[group].format(axis=axis)))
        outputs.append(Var(reading, "Real", "output", f"reading[{i}]", unit, f"{_WHAT[group]} reading"))
    return inputs + outputs


def _parameter_variables() -> list[Var]:
    out = []
    for g, group in enumerate(GROUPS):
        for field, what in _FIELDS.items():
            name = f"{group}_{field}"
            rng = RANGES[name]
            out.append(
                Var.ranged(name, "Real", f"p.group[{g}].{field}", rng, rng.unit, f"{_WHAT[group]}: {what}")
            )
    out += [
        Var.ranged(
            "wheel_pulses_per_rev",
            "Integer",
            "p.pulses_per_rev",
            RANGES["wheel_pulses_per_rev"],
            None,
            "wheel-speed pickups: tone wheel teeth; 0: the spin itself",
        ),
        Var.ranged(
            "wheel_gate", "Real", "p.gate", RANGES["wheel_gate"], "s", "wheel-speed pickups: counting window"
        ),
        Var.ranged(
            "seed",
            "Integer",
            "p.seed",
            SEED,
            None,
            "the random draws' seed: the same seed, the same readings",
        ),
    ]
    return out


_CHANNELS = _channel_variables()
VARIABLES = (*_CHANNELS[: len(CHANNELS)], *_parameter_variables(), *_CHANNELS[len(CHANNELS) :])

MODEL = TableModel(
    identifier=MODEL_IDENTIFIER,
    description="Sensors: IMU (gyro, accelerometer) at a chassis mount, wheel-speed pickups, steering angle, "
    "GNSS speed; datasheet error models, seeded",
    variables=VARIABLES,
    data_type="SensorsData",
    data_header=HERE / "sensors_data.h",
    sources=(HERE / "sensors_core.c", HERE / "model.c"),
    include_dirs=(HERE,),
    dependencies={reading: (truth,) for reading, _, truth in CHANNELS},  # each its own truth
)


def start_values(params: SensorParams, seed: int = 0) -> dict[str, float | int]:
    """The parameter start values for ``params`` and ``seed``."""
    return {**sensors.flat_values(params), "seed": seed}


def preset_values(name: str, seed: int = 0) -> dict[str, float | int]:
    """Every parameter's value of the preset ``name`` (``controllers.sensors.PRESETS``):
    set them on any build of the FMU to run that preset. Raises KeyError for an unknown one."""
    if name not in sensors.PRESETS:
        raise KeyError(f"no sensor preset {name!r}; valid: {', '.join(sensors.PRESETS)}")
    return start_values(sensors.PRESETS[name], seed)


def params_from_values(values: Mapping[str, Any]) -> SensorParams:
    """The sensors' parameters from the values of every FMU parameter (the seed aside)."""
    return sensors.from_flat({name: values[name] for name in RANGES})


@functools.cache
def _default_starts() -> dict[str, float | int]:
    return preset_values(sensors.DEFAULT_PRESET)


def parameter_problems(
    given: Mapping[str, Any], base: Mapping[str, Any] | None = None
) -> list[tuple[str | None, str]]:
    """What the standard sensor FMU (the default preset) refuses of the parameter values
    ``given``, set over ``base``: ``(name, problem)`` for each value it refuses one by one
    (``fmus.ctable.parameter_problems``); when there is none, ``(None, problem)`` for each
    rule between parameters that ``SensorParams.problems()`` finds broken, as the FMU's
    initialisation would (``sensors_core.c`` ``sensors_check``)."""
    out = parameter_problems_of(MODEL, given)
    if not out:
        values = {**_default_starts(), **(base or {}), **given}
        out = [(None, problem) for problem in params_from_values(values).problems()]
    return out


def build_sensors_fmu(
    dest: Path | str, preset: str = sensors.DEFAULT_PRESET, seed: int = 0, fmi_version: str = "2.0"
) -> Path:
    """Build ``atvsim_sensors.fmu`` (FMI ``fmi_version``: "2.0" or "3.0") into ``dest``,
    its parameters' start values those of ``preset`` and ``seed``."""
    return build_table_fmu(MODEL, preset_values(preset, seed), dest, fmi_version)


def build(dest: Path | str, fmi_version: str = "2.0", starts: Mapping[str, Any] | None = None) -> Path:
    """The standard FMU's build (``fmus.catalog``): :func:`build_sensors_fmu`, default
    preset, or with ``starts`` (parameter name -> value) as the parameters' start values
    over it (an SSP export's FMU, ``fmus.catalog.specialized_fmu``)."""
    if starts:
        base = preset_values(sensors.DEFAULT_PRESET, 0)
        return build_table_fmu(MODEL, with_starts(MODEL, base, starts), dest, fmi_version)
    return build_sensors_fmu(dest, fmi_version=fmi_version)
