"""Build the WSM indicator as a native FMI 2.0 co-simulation FMU (no Python at run time).

``VARIABLES`` defines every FMU variable once (name, type, causality, unit, and the C
field of ``WsmData`` in ``wsm_data.h``); ``fmus/ctable.py`` makes ``modelDescription.xml``
and the C tables from it. Each parameter's range is the model's own
(``controllers.wsm.RANGES``, ``controllers.indicator.RANGES`` and ``CLASS_RANGES``).
Parameter start values come from a parameter file (default ``fmus/wsm/wsm_parameters.json``,
read by ``controllers.indicator.load_params``).

Call order: ``build_wsm_fmu(dest, parameters=None) -> Path`` of ``atvsim_wsm.fmu``.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from controllers import sampling
from controllers.indicator import RANGES, IndicatorParams, load_params
from fmus.ctable import (
    MAX_CLASSES,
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

HERE = Path(__file__).resolve().parent
#: the indicator's parameters learnt on the default vehicle (``python -m atvsim.learn``)
DEFAULT_PARAMETERS = HERE / "wsm_parameters.json"
#: the parameters learnt for each vehicle configuration (``python -m atvsim.learn --all``)
VEHICLE_DIR = HERE / "vehicles"


def vehicle_file(morphology: str, pilot: bool) -> Path:
    """The learnt parameter file of one vehicle configuration (``fmus/wsm/vehicles/``)."""
    return VEHICLE_DIR / f"{morphology}_{'pilot' if pilot else 'nopilot'}.json"


@functools.cache
def vehicle_sets() -> tuple[tuple[str, dict[str, float | int]], ...]:
    """The learnt vehicle sets the WSM and controller FMUs carry (``vehicle_set`` = 1..4,
    ``controllers.sampling.VEHICLE_SETS``' order): each file's vehicle and class parameters
    (``fmus.ctable.vehicle_and_class_starts``), from the repository's ``fmus/wsm/vehicles/``
    (what the FMUs' cache key hashes), whatever :data:`VEHICLE_DIR` is set to."""
    out = []
    for name in sampling.VEHICLE_SETS:
        params = load_params(HERE / "vehicles" / f"{name}.json")
        out.append((name, vehicle_and_class_starts(params.vehicle, params.classes)))
    return tuple(out)


MODEL_IDENTIFIER = "atvsim_wsm"
_INDICATOR = (
    ("horizon", "s", "prediction horizon H"),
    ("threshold", "1", "alarm threshold on |LLT|"),
    ("tau_derivative", "s", "time constant of the derivative filters"),
    ("tau_error", "s", "time constant of the yaw-rate error filter"),
    ("hysteresis", "1", "relative margin for a class change"),
    ("error_floor", "rad2/s2", "absolute margin for a class change"),
    ("dwell", "s", "minimum time between changes"),
    ("rate_floor", "rad/s", "a steering rate below this ends its age (the steering extrapolation) ..."),
    ("rate_hold", "s", "... once it has lasted longer than this"),
    ("tau_bank", "s", "time constant of the bank input's low-pass, the ground's steady bank"),
    ("tau_excitation", "s", "time constant of the high-passes of the ground's roll excitation"),
    ("tau_rough", "s", "time constant of the mean of the excitation's absolute value"),
    ("excitation_gain", "1/rad", "the alarm's allowance per rad of the excitation's RMS"),
)

VARIABLES = (
    Var("v", "Real", "input", "v", "m/s", "speed at the rear-axle centre"),
    Var("delta", "Real", "input", "delta", "rad", "front steering angle, > 0 to the left"),
    Var("yaw_rate_measured", "Real", "input", "yaw_rate_measured", "rad/s", "gyro yaw rate"),
    Var("bank_angle", "Real", "input", "bank_angle", "rad", "ground bank angle, > 0 raises the left side"),
    *vehicle_and_classes("p."),
    *(Var.ranged(n, "Real", f"p.{n}", RANGES[n], u, d) for n, u, d in _INDICATOR),
    Var.ranged(
        "substeps", "Integer", "p.substeps", RANGES["substeps"], None, "minimum RK4 substeps per step"
    ),
    Var("llt", "Real", "output", "out.llt", "1", "instantaneous LLT of the selected WSM"),
    Var("llt_predicted", "Real", "output", "out.llt_predicted", "1", "steady-state LLT H ahead"),
    Var("alarm", "Boolean", "output", "out.alarm", None, "|predicted or current LLT| >= threshold"),
    Var("selected_class", "Integer", "output", "out.selected", None, "index of the ground class, 0 first"),
    Var("C", "Real", "output", "out.C", "N/rad", "cornering stiffness of the selected class"),
    Var("yaw_rate", "Real", "output", "out.yaw_rate", "rad/s", "yaw rate of the selected WSM"),
    Var("beta", "Real", "output", "out.beta", "rad", "global sideslip of the selected WSM"),
    Var("v_dot", "Real", "output", "out.v_dot", "m/s2", "filtered derivative of v"),
    Var("delta_dot", "Real", "output", "out.delta_dot", "rad/s", "filtered derivative of delta"),
    Var("bank_steady", "Real", "output", "out.bank_steady", "rad", "the ground's steady bank the WSM takes"),
    Var("allowance", "Real", "output", "out.allowance", "1", "the allowance for the ground's excitation"),
    # last, so that the other variables keep their value references
    *sampled_device("its outputs"),
)

MODEL = TableModel(
    identifier=MODEL_IDENTIFIER,
    description="WSM rollover-risk indicator (Bouton et al.): LLT with sliding, predicted 2 s ahead, "
    "sampled every sample_period (0.02 s) whatever the communication step. Parameter defaults: "
    "learnt on the ISM without pilot; vehicle_set 1-4 takes the learnt ISM or SISM, without or "
    "with pilot, compiled in (their files: fmus/wsm/vehicles/)",
    variables=VARIABLES,
    data_type="WsmData",
    data_header=HERE / "wsm_data.h",
    sources=(HERE / "wsm_core.c", HERE / "model.c"),
    include_dirs=(HERE,),
    sets=vehicle_sets(),
    set_selector="vehicle_set",
)
assert MAX_CLASSES == 8


def start_values(params: IndicatorParams) -> dict[str, float | int]:
    """The parameter start values for ``params``."""
    values = vehicle_and_class_starts(params.vehicle, params.classes)
    values.update({n: getattr(params, n) for n, _, _ in _INDICATOR})
    values["substeps"] = params.substeps
    values.update(sample_period=sampling.SAMPLE_PERIOD, vehicle_set=0)
    return values


def params_from_values(values: Mapping[str, Any]) -> IndicatorParams:
    """The indicator's parameters from the values of every FMU parameter
    (:func:`start_values`' inverse; the classes are named ``class_<k>``)."""
    vehicle, classes = vehicle_and_classes_of(values)
    settings = {n: values[n] for n, _, _ in _INDICATOR}
    return IndicatorParams(vehicle=vehicle, classes=classes, **settings, substeps=values["substeps"])


@functools.cache
def _default_starts() -> dict[str, float | int]:
    return start_values(load_params(DEFAULT_PARAMETERS))


def parameter_problems(
    given: Mapping[str, Any], base: Mapping[str, Any] | None = None
) -> list[tuple[str | None, str]]:
    """What the standard WSM FMU (built from ``DEFAULT_PARAMETERS``) refuses of the
    parameter values ``given``, set over ``base`` (e.g. a vehicle's learnt parameters,
    :func:`start_values`): ``(name, problem)`` for each value it refuses one by one
    (``fmus.ctable.parameter_problems``); when there is none, ``(None, problem)`` for
    each rule between parameters that the model's ``problems()`` finds broken, as the
    FMU's initialisation would (``wsm_core.c`` ``indicator_check``)."""
    out = parameter_problems_of(MODEL, given)
    if not out:
        values = {**_default_starts(), **(base or {}), **given}
        out = [(None, problem) for problem in params_from_values(values).problems()]
    return out


def build_wsm_fmu(
    dest: Path | str, parameters: Path | str = DEFAULT_PARAMETERS, fmi_version: str = "2.0"
) -> Path:
    """Build ``atvsim_wsm.fmu`` (FMI ``fmi_version``: "2.0" or "3.0") into ``dest`` with
    parameter start values from ``parameters``."""
    return build_table_fmu(MODEL, start_values(load_params(parameters)), dest, fmi_version)


def build(dest: Path | str, fmi_version: str = "2.0", starts: Mapping[str, Any] | None = None) -> Path:
    """The standard FMU's build (``fmus.catalog``): :func:`build_wsm_fmu` from the default
    parameters, or with ``starts`` (parameter name -> value) as the parameters' start
    values over them (an SSP export's FMU, ``fmus.catalog.specialized_fmu``)."""
    if starts:
        return build_table_fmu(MODEL, with_starts(MODEL, _default_starts(), starts), dest, fmi_version)
    return build_wsm_fmu(dest, fmi_version=fmi_version)
