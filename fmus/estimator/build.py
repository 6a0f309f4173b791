"""Build the device's estimator as a native FMI 2.0 co-simulation FMU (no Python at run time).

``VARIABLES`` defines every FMU variable once (name, type, causality, unit, and the C
field of ``EstimatorData`` in ``estimator_data.h``); ``fmus/ctable.py`` makes
``modelDescription.xml`` and the C tables from it. Each parameter's range is the model's
own (``controllers.estimator.RANGES``); the start values are ``EstimatorParams()``'s (the
ISM without pilot, 2WD).

The inputs are the sensor FMU's readings, named as its outputs (``gyro_x``, ``accel_x``,
``wheel_speed_FL``, ``gnss_speed``, ``steering_angle``, ...), the outputs the estimates
(``speed``, ``yaw_rate``, ``bank_angle``, ``roll``, ``pitch``, ``gyro_bias_*``,
``stationary``). The model description declares that no output depends on the steering
angle (the speed's kinematics take the gyro's yaw rate): so a closed loop through the
steering (controller, plant, steering sensor) is no algebraic loop.

Call order: ``build_estimator_fmu(dest, values=None) -> Path`` of ``atvsim_estimator.fmu``.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import asdict
from pathlib import Path
from typing import Any

from controllers import estimator
from controllers.estimator import INPUT_UNITS, INPUTS, OUTPUT_UNITS, OUTPUTS, RANGES, EstimatorParams
from fmus.ctable import TableModel, Var, build_table_fmu, with_starts
from fmus.ctable import parameter_problems as parameter_problems_of

HERE = Path(__file__).resolve().parent
MODEL_IDENTIFIER = "atvsim_estimator"

#: what each parameter is (controllers.estimator.EstimatorParams)
_PARAMETERS = {
    "wheel_radius_front": "front wheels' rolling radius",
    "wheel_radius_rear": "rear wheels' rolling radius",
    "wheelbase": "L, from the rear axle to the front",
    "drive": "driven wheels: 2 (rear) or 4 (all)",
    "roll_gradient": "K: the chassis' roll against the ground per unit of lateral specific force",
    "roll_frequency": "the body's roll mode against the ground: its frequency",
    "roll_damping": "the body's roll mode against the ground: its damping ratio",
    "gnss_weight": "the GNSS speed's share of the speed (0: the pickups alone)",
    "tau_speed": "the speed's pull toward the pickups' against the integrated acceleration (0: the pickups')",
    "tau_wheel": "the pickups' speed's low-pass, whose derivative the attitude's correction takes",
    "tau_roll": "the attitude's pull toward the accelerometer",
    "accel_gate": "no pull where the corrected specific force's norm is this far from g",
    "still_time": "at rest after this long still",
    "still_wheel": "still: every pickup at most this",
    "still_gyro": "still: every gyro axis less its bias at most this",
    "still_accel": "still: the specific force's norm this close to g",
    "tau_bias": "the bias' running mean weighs each step at least dt / tau_bias",
    "gravity": "g",
    "imu_x": "the IMU's mount ahead of the rear-axle centre (chassis frame)",
    "imu_y": "the IMU's mount left of the rear-axle centre",
    "imu_z": "the IMU's mount above the rear-axle centre",
}
_OUTPUTS = {
    "speed": "the rear-axle centre's forward speed",
    "yaw_rate": "the gyro's yaw rate less its bias",
    "bank_angle": "the ground's bank across the heading, > 0 raises the left side",
    "roll": "the chassis' roll against gravity, > 0 the left side up",
    "pitch": "the chassis' pitch against gravity, > 0 the nose down",
    "gyro_bias_x": "the gyro's x bias, estimated at rest",
    "gyro_bias_y": "the gyro's y bias, estimated at rest",
    "gyro_bias_z": "the gyro's z bias, estimated at rest",
}


def _variables() -> tuple[Var, ...]:
    inputs = [
        Var(name, "Real", "input", f"reading[{i}]", unit, f"the sensor FMU's {name}")
        for i, (name, unit) in enumerate(zip(INPUTS, INPUT_UNITS, strict=True))
    ]
    params = []
    for name, what in _PARAMETERS.items():
        rng = RANGES[name]
        typ = "Integer" if rng.integer else "Real"
        params.append(Var.ranged(name, typ, f"p.{name}", rng, None if rng.integer else rng.unit, what))
    outputs = [
        Var(name, "Real", "output", f"out[{i}]", unit, _OUTPUTS[name])
        for i, (name, unit) in enumerate(zip(OUTPUTS[:-1], OUTPUT_UNITS[:-1], strict=True))
    ]
    outputs.append(
        Var("stationary", "Boolean", "output", "stationary", None, "at rest (the gyro calibrates)")
    )
    return (*inputs, *params, *outputs)


VARIABLES = _variables()
assert tuple(_PARAMETERS) == estimator.PARAMETERS

MODEL = TableModel(
    identifier=MODEL_IDENTIFIER,
    description="Estimator: speed, yaw rate and the ground's bank from the sensor readings (IMU, wheel "
    "pickups, steering angle, GNSS); the gyro's bias calibrated at rest",
    variables=VARIABLES,
    data_type="EstimatorData",
    data_header=HERE / "estimator_data.h",
    sources=(HERE / "estimator_core.c", HERE / "model.c"),
    include_dirs=(HERE,),
    # every estimate reads every reading but the steering angle (which it does not use)
    dependencies={name: tuple(i for i in INPUTS if i != "steering_angle") for name in OUTPUTS},
)


def start_values(params: EstimatorParams) -> dict[str, float | int]:
    """Every parameter's value for ``params``, under the FMU's names."""
    return dict(asdict(params))


def params_from_values(values: Mapping[str, Any]) -> EstimatorParams:
    """The estimator's parameters from the values of every FMU parameter."""
    return EstimatorParams(**{name: values[name] for name in RANGES})


@functools.cache
def _default_starts() -> dict[str, float | int]:
    return start_values(EstimatorParams())


def parameter_problems(
    given: Mapping[str, Any], base: Mapping[str, Any] | None = None
) -> list[tuple[str | None, str]]:
    """What the standard estimator FMU refuses of the parameter values ``given``, set over
    ``base``: ``(name, problem)`` for each value it refuses one by one
    (``fmus.ctable.parameter_problems``); when there is none, ``(None, problem)`` for the
    rule between parameters that ``EstimatorParams.problems()`` finds broken, as the FMU's
    initialisation would (``estimator_core.c`` ``estimator_check``)."""
    out = parameter_problems_of(MODEL, given)
    if not out:
        values = {**_default_starts(), **(base or {}), **given}
        out = [(None, problem) for problem in params_from_values(values).problems()]
    return out


def build_estimator_fmu(
    dest: Path | str, values: Mapping[str, float | int] | None = None, fmi_version: str = "2.0"
) -> Path:
    """Build ``atvsim_estimator.fmu`` (FMI ``fmi_version``: "2.0" or "3.0") into ``dest``,
    its parameters' start values ``EstimatorParams()``'s with ``values`` over them."""
    starts = {**start_values(EstimatorParams()), **(values or {})}
    return build_table_fmu(MODEL, starts, dest, fmi_version)


def build(dest: Path | str, fmi_version: str = "2.0", starts: Mapping[str, Any] | None = None) -> Path:
    """The standard FMU's build (``fmus.catalog``): :func:`build_estimator_fmu`, the
    defaults, or with ``starts`` (parameter name -> value) as the parameters' start values
    over them (an SSP export's FMU, ``fmus.catalog.specialized_fmu``)."""
    if starts:
        base = start_values(EstimatorParams())
        return build_table_fmu(MODEL, with_starts(MODEL, base, starts), dest, fmi_version)
    return build_estimator_fmu(dest, fmi_version=fmi_version)
