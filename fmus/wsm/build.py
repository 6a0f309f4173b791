"""Build the WSM indicator as a native FMI 2.0 co-simulation FMU (no Python at run time).

``VARIABLES`` defines every FMU variable once (name, type, causality, unit, and the C
field of ``WsmData`` in ``wsm_data.h``); ``fmus/ctable.py`` makes ``modelDescription.xml``
and the C tables from it. Parameter start values come from a parameter file (default
``fmus/wsm/wsm_parameters.json``, read by ``controllers.indicator.load_params``).

Call order: ``build_wsm_fmu(dest, parameters=None) -> Path`` of ``atvsim_wsm.fmu``.
"""

from __future__ import annotations

from pathlib import Path

from controllers.indicator import IndicatorParams, load_params
from fmus.ctable import (
    MAX_CLASSES,
    TableModel,
    Var,
    build_table_fmu,
    vehicle_and_class_starts,
    vehicle_and_classes,
)

HERE = Path(__file__).resolve().parent
#: the indicator's parameters learnt on the default vehicle (``python -m atvsim.learn``)
DEFAULT_PARAMETERS = HERE / "wsm_parameters.json"
#: the parameters learnt for each vehicle configuration (``python -m atvsim.learn --all``)
VEHICLE_DIR = HERE / "vehicles"


def vehicle_file(morphology: str, pilot: bool) -> Path:
    """The learnt parameter file of one vehicle configuration (``fmus/wsm/vehicles/``)."""
    return VEHICLE_DIR / f"{morphology}_{'pilot' if pilot else 'nopilot'}.json"


MODEL_IDENTIFIER = "atvsim_wsm"
#: The valid ranges of the indicator's settings (fmus/ctable.py Var.lo, hi).
INDICATOR_RANGES = {
    "horizon": (0.0, 60.0), "threshold": (1e-3, 1.0), "tau_derivative": (1e-4, 100.0),
    "tau_error": (1e-4, 1e3), "hysteresis": (0.0, 10.0), "error_floor": (0.0, 1e3), "dwell": (0.0, 1e3),
    "rate_floor": (0.0, 10.0),
}  # fmt: skip
_INDICATOR = (
    ("horizon", "s", "prediction horizon H"),
    ("threshold", "1", "alarm threshold on |LLT|"),
    ("tau_derivative", "s", "time constant of the derivative filters"),
    ("tau_error", "s", "time constant of the yaw-rate error filter"),
    ("hysteresis", "1", "relative margin for a class change"),
    ("error_floor", "rad2/s2", "absolute margin for a class change"),
    ("dwell", "s", "minimum time between changes"),
    ("rate_floor", "rad/s", "a steering rate below this ends its age (the steering extrapolation)"),
)

VARIABLES = (
    Var("v", "Real", "input", "v", "m/s", "speed at the rear-axle centre"),
    Var("delta", "Real", "input", "delta", "rad", "front steering angle, > 0 to the left"),
    Var("yaw_rate_measured", "Real", "input", "yaw_rate_measured", "rad/s", "gyro yaw rate"),
    Var("bank_angle", "Real", "input", "bank_angle", "rad", "ground bank angle, > 0 raises the left side"),
    *vehicle_and_classes("p."),
    *(Var(n, "Real", "parameter", f"p.{n}", u, d, *INDICATOR_RANGES[n]) for n, u, d in _INDICATOR),
    # bounded: the RK4 loop runs substeps times per step (2e9 ran for minutes)
    Var("substeps", "Integer", "parameter", "p.substeps", None, "minimum RK4 substeps per step", 1, 1000),
    Var("llt", "Real", "output", "out.llt", "1", "instantaneous LLT of the selected WSM"),
    Var("llt_predicted", "Real", "output", "out.llt_predicted", "1", "steady-state LLT H ahead"),
    Var("alarm", "Boolean", "output", "out.alarm", None, "|predicted or current LLT| >= threshold"),
    Var("selected_class", "Integer", "output", "out.selected", None, "index of the ground class, 0 first"),
    Var("C", "Real", "output", "out.C", "N/rad", "cornering stiffness of the selected class"),
    Var("yaw_rate", "Real", "output", "out.yaw_rate", "rad/s", "yaw rate of the selected WSM"),
    Var("beta", "Real", "output", "out.beta", "rad", "global sideslip of the selected WSM"),
    Var("v_dot", "Real", "output", "out.v_dot", "m/s2", "filtered derivative of v"),
    Var("delta_dot", "Real", "output", "out.delta_dot", "rad/s", "filtered derivative of delta"),
)

MODEL = TableModel(
    identifier=MODEL_IDENTIFIER,
    description="WSM rollover-risk indicator (Bouton et al.): LLT with sliding, predicted 2 s ahead",
    variables=VARIABLES,
    data_type="WsmData",
    data_header=HERE / "wsm_data.h",
    sources=(HERE / "wsm_core.c", HERE / "model.c"),
    include_dirs=(HERE,),
)
assert MAX_CLASSES == 8


def start_values(params: IndicatorParams) -> dict[str, float | int]:
    """The parameter start values for ``params``."""
    values = vehicle_and_class_starts(params.vehicle, params.classes)
    values.update({n: getattr(params, n) for n, _, _ in _INDICATOR})
    values["substeps"] = params.substeps
    return values


def build_wsm_fmu(
    dest: Path | str, parameters: Path | str = DEFAULT_PARAMETERS, fmi_version: str = "2.0"
) -> Path:
    """Build ``atvsim_wsm.fmu`` (FMI ``fmi_version``: "2.0" or "3.0") into ``dest`` with
    parameter start values from ``parameters``."""
    return build_table_fmu(MODEL, start_values(load_params(parameters)), dest, fmi_version)
