"""Build the corrective controller (speed limiter) as a native FMI 2.0 co-simulation FMU.

It shares its steady-state model with the WSM FMU (``fmus/wsm/wsm_core.c`` is compiled
in, not copied) and the ground-class table format. Parameter start values: the WSM's
parameter file (vehicle and classes) and ``controllers.limiter.LimiterParams``' defaults.

Call order: ``build_controller_fmu(dest, parameters=None) -> Path`` of ``atvsim_controller.fmu``.
"""

from __future__ import annotations

from dataclasses import fields
from pathlib import Path

from controllers.indicator import load_params
from controllers.limiter import LimiterParams
from fmus.ctable import (
    MAX_CLASSES,
    TableModel,
    Var,
    build_table_fmu,
    vehicle_and_class_starts,
    vehicle_and_classes,
)
from fmus.wsm.build import DEFAULT_PARAMETERS

HERE = Path(__file__).resolve().parent
WSM_DIR = HERE.parent / "wsm"
#: The valid ranges of the limiter's settings (fmus/ctable.py Var.lo, hi); v_search_max
#: bounds the speed search (1e12 m/s ran for minutes).
SETTING_RANGES = {
    "llt_limit": (1e-3, 0.999), "horizon": (0.0, 60.0), "tau_derivative": (1e-4, 100.0),
    "rate_floor": (0.0, 10.0), "closing_time": (1e-3, 100.0), "v_search_max": (0.1, 100.0),
    "brake_margin": (0.0, 100.0), "brake_gain": (0.0, 100.0), "min_speed": (1e-3, 100.0),
    "max_steering_correction": (0.0, 1.0), "decel_fraction": (0.0, 10.0), "oversteer_ratio": (0.0, 100.0),
    "steer_margin": (0.0, 0.999),
}  # fmt: skip
_SETTINGS = (
    ("llt_limit", "1", "steady-state LLT the admissible speed is computed for"),
    ("horizon", "s", "steering prediction horizon H"),
    ("tau_derivative", "s", "time constant of the steering-rate filter"),
    ("rate_floor", "rad/s", "a steering rate below this ends its age (the steering extrapolation)"),
    ("closing_time", "s", "PFC closing time of the reference trajectory"),
    ("v_search_max", "m/s", "highest speed considered"),
    ("brake_margin", "m/s", "overspeed tolerated before braking"),
    ("brake_gain", "s/m", "brake command per m/s of overspeed"),
    ("min_speed", "m/s", "the admissible speed is never below this"),
    ("max_steering_correction", "rad", "largest change of the rider's steering; 0: off"),
    ("decel_fraction", "1", "fastest fall of the reference, a fraction of 2 C S / m_yaw; 0: no limit"),
    ("oversteer_ratio", "1", "gyro over kinematic yaw rate that stops the deceleration; 0: off"),
    ("steer_margin", "1", "the steering limit aims this much below llt_limit"),
)

VARIABLES = (
    Var("v_rider", "Real", "input", "v_rider", "m/s", "rider's reference speed"),
    Var("delta_rider", "Real", "input", "delta_rider", "rad", "rider's steering"),
    Var("v_measured", "Real", "input", "v_measured", "m/s", "measured speed at the rear axle"),
    Var("selected_class", "Integer", "input", "selected_class", None, "the WSM's ground class"),
    Var("bank_angle", "Real", "input", "bank_angle", "rad", "ground bank angle, > 0 raises the left side"),
    Var("yaw_rate_measured", "Real", "input", "yaw_rate_measured", "rad/s", "gyro yaw rate"),
    *vehicle_and_classes("p."),
    *(Var(n, "Real", "parameter", f"p.{n}", u, d, *SETTING_RANGES[n]) for n, u, d in _SETTINGS),
    Var(
        "class_margin",
        "Integer",
        "parameter",
        "p.class_margin",
        None,
        "ground classes the grip may be off by, whichever way is worse",
        0,
        MAX_CLASSES,  # an index offset: INT_MAX overflowed it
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
)

MODEL = TableModel(
    identifier="atvsim_controller",
    description="Corrective controller: speed limiter from the predicted steady-state LLT, "
    "bounded steering correction",
    variables=VARIABLES,
    data_type="CtlData",
    data_header=HERE / "ctl_data.h",
    sources=(WSM_DIR / "wsm_core.c", HERE / "limiter_core.c", HERE / "model.c"),
    include_dirs=(HERE, WSM_DIR),
)


def start_values(params: LimiterParams) -> dict[str, float | int]:
    values = vehicle_and_class_starts(params.indicator.vehicle, params.indicator.classes)
    values.update({n: getattr(params, n) for n, _, _ in _SETTINGS})
    values["class_margin"] = params.class_margin
    return values


def default_params(parameters: Path | str = DEFAULT_PARAMETERS) -> LimiterParams:
    return LimiterParams(indicator=load_params(parameters))


def build_controller_fmu(
    dest: Path | str, parameters: Path | str = DEFAULT_PARAMETERS, fmi_version: str = "2.0"
) -> Path:
    """Build ``atvsim_controller.fmu`` (FMI ``fmi_version``: "2.0" or "3.0") into ``dest``."""
    settings = {n for n, _, _ in _SETTINGS} | {"class_margin"}
    assert settings == {f.name for f in fields(LimiterParams)} - {"indicator"}
    return build_table_fmu(MODEL, start_values(default_params(parameters)), dest, fmi_version)
