"""Build the corrective controller (speed limiter) as a native FMI 2.0 co-simulation FMU.

It shares its steady-state model with the WSM FMU (``fmus/wsm/wsm_core.c`` is compiled
in, not copied) and the ground-class table format. Each parameter's range is the model's
own (``controllers.limiter.RANGES``, and the WSM's for the vehicle and the classes).
Parameter start values: the WSM's parameter file (vehicle and classes) and
``controllers.limiter.LimiterParams``' defaults.

Call order: ``build_controller_fmu(dest, parameters=None) -> Path`` of ``atvsim_controller.fmu``.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import fields
from pathlib import Path
from typing import Any

from controllers import sampling
from controllers.indicator import IndicatorParams, load_params
from controllers.limiter import RANGES, LimiterParams
from fmus.ctable import (
    TableModel,
    Var,
    build_table_fmu,
    sampled_device,
    vehicle_and_class_starts,
    vehicle_and_classes,
    vehicle_and_classes_of,
    with_starts,
)
from fmus.ctable import parameter_problems as parameter_problems_of
from fmus.wsm.build import DEFAULT_PARAMETERS, vehicle_sets

HERE = Path(__file__).resolve().parent
MODEL_IDENTIFIER = "atvsim_controller"
WSM_DIR = HERE.parent / "wsm"
_SETTINGS = (
    ("llt_limit", "1", "steady-state LLT the admissible speed is computed for"),
    ("horizon", "s", "steering prediction horizon H"),
    ("tau_derivative", "s", "time constant of the steering-rate filter"),
    ("rate_floor", "rad/s", "a steering rate below this ends its age (the steering extrapolation) ..."),
    ("rate_hold", "s", "... once it has lasted longer than this"),
    ("closing_time", "s", "PFC closing time of the reference trajectory"),
    ("v_search_max", "m/s", "highest speed considered"),
    ("brake_margin", "m/s", "overspeed tolerated before braking"),
    ("brake_gain", "s/m", "brake command per m/s of overspeed"),
    ("min_speed", "m/s", "the admissible speed is never below this"),
    ("max_steering_correction", "rad", "largest change of the rider's steering; 0: off"),
    ("decel_fraction", "1", "fastest fall of the reference, a fraction of 2 C S / m_yaw; 0: no limit"),
    ("oversteer_ratio", "1", "gyro over kinematic yaw rate that stops the deceleration; 0: off"),
    ("steer_margin", "1", "the steering limit aims this much below llt_limit"),
    ("tau_bank", "s", "time constant of the bank input's low-pass, the ground's steady bank"),
    ("tau_excitation", "s", "time constant of the high-passes of the ground's roll excitation"),
    ("tau_rough", "s", "time constant of the mean of the excitation's absolute value"),
    ("excitation_gain", "1/rad", "allowance per rad of the excitation's RMS taken off llt_limit"),
)

VARIABLES = (
    Var("v_rider", "Real", "input", "v_rider", "m/s", "rider's reference speed"),
    Var("delta_rider", "Real", "input", "delta_rider", "rad", "rider's steering"),
    Var("v_measured", "Real", "input", "v_measured", "m/s", "measured speed at the rear axle"),
    Var("selected_class", "Integer", "input", "selected_class", None, "the WSM's ground class"),
    Var("bank_angle", "Real", "input", "bank_angle", "rad", "ground bank angle, > 0 raises the left side"),
    Var("yaw_rate_measured", "Real", "input", "yaw_rate_measured", "rad/s", "gyro yaw rate"),
    *vehicle_and_classes("p."),
    *(Var.ranged(n, "Real", f"p.{n}", RANGES[n], u, d) for n, u, d in _SETTINGS),
    Var.ranged(
        "class_margin",
        "Integer",
        "p.class_margin",
        RANGES["class_margin"],
        None,
        "ground classes the grip may be off by, whichever way is worse",
    ),
    Var("v_cmd", "Real", "output", "out.v_cmd", "m/s", "commanded speed"),
    Var("brake", "Real", "output", "out.brake", "1", "brake command in [0, 1]"),
    Var("delta_cmd", "Real", "output", "out.delta_cmd", "rad", "commanded steering"),
    Var("v_max", "Real", "output", "out.v_max", "m/s", "admissible speed at the predicted steering"),
    Var(
        "intervening",
        "Boolean",
        "output",
        "out.intervening",
        None,
        "the controller changes the rider's commands",
    ),
    # last, so that the other variables keep their value references
    *sampled_device("its commands"),
)

MODEL = TableModel(
    identifier=MODEL_IDENTIFIER,
    description="Corrective controller: speed limiter from the predicted steady-state LLT, "
    "bounded steering correction, sampled every sample_period (0.02 s) whatever the communication "
    "step. Parameter defaults: learnt on the ISM without pilot; vehicle_set 1-4 takes the learnt "
    "ISM or SISM, without or with pilot, compiled in (their files: fmus/wsm/vehicles/)",
    variables=VARIABLES,
    data_type="CtlData",
    data_header=HERE / "ctl_data.h",
    sources=(WSM_DIR / "wsm_core.c", HERE / "limiter_core.c", HERE / "model.c"),
    include_dirs=(HERE, WSM_DIR),
    sets=vehicle_sets(),
    set_selector="vehicle_set",
)


def start_values(params: LimiterParams) -> dict[str, float | int]:
    values = vehicle_and_class_starts(params.indicator.vehicle, params.indicator.classes)
    values.update({n: getattr(params, n) for n, _, _ in _SETTINGS})
    values["class_margin"] = params.class_margin
    values.update(sample_period=sampling.SAMPLE_PERIOD, vehicle_set=0)
    return values


def default_params(parameters: Path | str = DEFAULT_PARAMETERS) -> LimiterParams:
    return LimiterParams(indicator=load_params(parameters))


def params_from_values(values: Mapping[str, Any]) -> LimiterParams:
    """The limiter's parameters from the values of every FMU parameter (:func:`start_values`'
    inverse; the indicator's own settings, which this FMU has not, at their defaults)."""
    vehicle, classes = vehicle_and_classes_of(values)
    settings = {n: values[n] for n, _, _ in _SETTINGS}
    return LimiterParams(
        indicator=IndicatorParams(vehicle=vehicle, classes=classes),
        **settings,
        class_margin=values["class_margin"],
    )


@functools.cache
def _default_starts() -> dict[str, float | int]:
    return start_values(default_params())


def parameter_problems(
    given: Mapping[str, Any], base: Mapping[str, Any] | None = None
) -> list[tuple[str | None, str]]:
    """What the standard controller FMU refuses of the parameter values ``given`` over
    ``base``: as ``fmus.wsm.build.parameter_problems``, the rules between parameters
    being ``LimiterParams.problems()``' (``limiter_core.c`` ``limiter_check``)."""
    out = parameter_problems_of(MODEL, given)
    if not out:
        values = {**_default_starts(), **(base or {}), **given}
        out = [(None, problem) for problem in params_from_values(values).problems()]
    return out


def build_controller_fmu(
    dest: Path | str, parameters: Path | str = DEFAULT_PARAMETERS, fmi_version: str = "2.0"
) -> Path:
    """Build ``atvsim_controller.fmu`` (FMI ``fmi_version``: "2.0" or "3.0") into ``dest``."""
    settings = {n for n, _, _ in _SETTINGS} | {"class_margin"}
    assert settings == {f.name for f in fields(LimiterParams)} - {"indicator"}
    return build_table_fmu(MODEL, start_values(default_params(parameters)), dest, fmi_version)


def build(dest: Path | str, fmi_version: str = "2.0", starts: Mapping[str, Any] | None = None) -> Path:
    """The standard FMU's build (``fmus.catalog``): :func:`build_controller_fmu`, default
    parameters, or with ``starts`` (parameter name -> value) as the parameters' start
    values over them (an SSP export's FMU, ``fmus.catalog.specialized_fmu``)."""
    if starts:
        base = start_values(default_params(DEFAULT_PARAMETERS))
        return build_table_fmu(MODEL, with_starts(MODEL, base, starts), dest, fmi_version)
    return build_controller_fmu(dest, fmi_version=fmi_version)
