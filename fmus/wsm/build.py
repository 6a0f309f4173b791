"""Build the WSM indicator as a native FMI 2.0 co-simulation FMU (no Python at run time).

One table (``VARIABLES``) defines every FMU variable: its name, type, causality, unit,
start value and the C field of the model's data block it maps to. From it the build
writes ``modelDescription.xml`` and the C header ``wsm_vars.h`` (value references and
field offsets), so the two cannot disagree. Start values of the parameters come from a
parameter file (default ``fmus/wsm/wsm_parameters.json``, read by
``controllers.indicator.load_params``).

Call order: ``build_wsm_fmu(dest, parameters=None) -> Path`` of ``atvsim_wsm.fmu``.
"""

from __future__ import annotations

import tempfile
import uuid
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

from controllers.indicator import DEFAULT_PARAMETERS, IndicatorParams, load_params
from fmus.native import C_DIR, build_c_fmu

HERE = Path(__file__).resolve().parent
MODEL_IDENTIFIER = "atvsim_wsm"
MAX_CLASSES = 8  # WSM_MAX_CLASSES in wsm_core.h


@dataclass(frozen=True)
class Var:
    """One FMU variable and the C field (in ``WsmData``) behind it."""

    name: str
    type: str  # Real | Integer | Boolean
    causality: str  # input | output | parameter
    field: str
    unit: str | None = None
    description: str = ""


def _variables() -> list[Var]:
    v = [
        Var("v", "Real", "input", "v", "m/s", "speed at the rear-axle centre"),
        Var("delta", "Real", "input", "delta", "rad", "front steering angle, > 0 to the left"),
        Var("yaw_rate_measured", "Real", "input", "yaw_rate_measured", "rad/s", "gyro yaw rate"),
    ]
    vehicle = [
        ("m", "kg", "suspended mass of the roll frame"),
        ("I_x", "kg.m2", "roll inertia at G"),
        ("I_y", "kg.m2", "pitch inertia at G"),
        ("I_z", "kg.m2", "yaw inertia at G"),
        ("m_yaw", "kg", "whole-vehicle mass of the yaw frame"),
        ("I_z_yaw", "kg.m2", "whole-vehicle yaw inertia"),
        ("a", "m", "O' to front axle"),
        ("b", "m", "O' to rear axle"),
        ("c", "m", "track"),
        ("h", "m", "O' to G (identified)"),
        ("k_r", "N.m/rad", "roll stiffness (identified)"),
        ("b_r", "N.m.s/rad", "roll damping (identified)"),
        ("u_min", "m/s", "below this speed the yaw frame is held"),
    ]
    v += [Var(n, "Real", "parameter", f"p.vehicle.{n}", u, d) for n, u, d in vehicle]
    ind = [
        ("horizon", "s", "prediction horizon H"),
        ("threshold", "1", "alarm threshold on |LLT|"),
        ("tau_derivative", "s", "time constant of the derivative filters"),
        ("tau_error", "s", "time constant of the yaw-rate error filter"),
        ("hysteresis", "1", "relative margin for a class change"),
        ("error_floor", "rad2/s2", "absolute margin for a class change"),
        ("dwell", "s", "minimum time between changes"),
    ]
    v += [Var(n, "Real", "parameter", f"p.{n}", u, d) for n, u, d in ind]
    v += [
        Var("substeps", "Integer", "parameter", "p.substeps", None, "RK4 substeps per step"),
        Var("n_classes", "Integer", "parameter", "p.n_classes", None, "number of ground classes used"),
    ]
    for k in range(MAX_CLASSES):
        v += [
            Var(
                f"class_C_{k}",
                "Real",
                "parameter",
                f"p.classes[{k}].C",
                "N/rad",
                f"cornering stiffness of ground class {k}",
            ),
            Var(
                f"class_S_{k}",
                "Real",
                "parameter",
                f"p.classes[{k}].S",
                "rad",
                f"slip threshold of ground class {k}",
            ),
        ]
    v += [
        Var("llt", "Real", "output", "out.llt", "1", "instantaneous LLT of the selected WSM"),
        Var("llt_predicted", "Real", "output", "out.llt_predicted", "1", "steady-state LLT H ahead"),
        Var("alarm", "Boolean", "output", "out.alarm", None, "|predicted or current LLT| >= threshold"),
        Var(
            "selected_class", "Integer", "output", "out.selected", None, "index of the ground class, 0 first"
        ),
        Var("C", "Real", "output", "out.C", "N/rad", "cornering stiffness of the selected class"),
        Var("yaw_rate", "Real", "output", "out.yaw_rate", "rad/s", "yaw rate of the selected WSM"),
        Var("beta", "Real", "output", "out.beta", "rad", "global sideslip of the selected WSM"),
        Var("v_dot", "Real", "output", "out.v_dot", "m/s2", "filtered derivative of v"),
        Var("delta_dot", "Real", "output", "out.delta_dot", "rad/s", "filtered derivative of delta"),
    ]
    return v


VARIABLES = _variables()


def start_values(params: IndicatorParams) -> dict[str, float | int]:
    """The parameter start values for ``params`` (unused class slots get C = S = 1)."""
    values: dict[str, float | int] = {
        n: getattr(params.vehicle, n)
        for n in ("m", "I_x", "I_y", "I_z", "m_yaw", "I_z_yaw", "a", "b", "c", "h", "k_r", "b_r", "u_min")
    }
    values.update(
        {
            n: getattr(params, n)
            for n in (
                "horizon",
                "threshold",
                "tau_derivative",
                "tau_error",
                "hysteresis",
                "error_floor",
                "dwell",
                "substeps",
            )
        }
    )
    values["n_classes"] = len(params.classes)
    for k in range(MAX_CLASSES):
        cls = params.classes[k] if k < len(params.classes) else None
        values[f"class_C_{k}"] = cls.C if cls else 1.0
        values[f"class_S_{k}"] = cls.S if cls else 1.0
    return values


def _value_references() -> dict[str, int]:
    """Per type, value references 0, 1, 2, ... in table order."""
    counters: dict[str, int] = {}
    refs = {}
    for var in VARIABLES:
        refs[var.name] = counters.get(var.type, 0)
        counters[var.type] = refs[var.name] + 1
    return refs


def model_description(params: IndicatorParams, guid: str) -> str:
    refs, starts = _value_references(), start_values(params)
    units = sorted({v.unit for v in VARIABLES if v.unit})
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<fmiModelDescription fmiVersion="2.0" modelName="{MODEL_IDENTIFIER}" guid="{guid}"',
        '  description="WSM rollover-risk indicator (Bouton et al.): LLT with sliding, predicted 2 s ahead"',
        '  generationTool="atvsim fmus/wsm/build.py" variableNamingConvention="flat">',
        f'  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" canHandleVariableCommunicationStepSize="true"',
        '    canGetAndSetFMUstate="true" canSerializeFMUstate="true" needsExecutionTool="false"/>',
        "  <UnitDefinitions>",
        *[f"    <Unit name={quoteattr(u)}/>" for u in units],
        "  </UnitDefinitions>",
        "  <LogCategories>",
        '    <Category name="logEvents"/>',
        '    <Category name="logStatusError"/>',
        '    <Category name="logFmiCalls"/>',
        "  </LogCategories>",
        '  <DefaultExperiment startTime="0" stepSize="0.01"/>',
        "  <ModelVariables>",
    ]
    outputs = []
    for i, var in enumerate(VARIABLES, start=1):
        attrs = [
            f"name={quoteattr(var.name)}",
            f'valueReference="{refs[var.name]}"',
            f"description={quoteattr(var.description)}",
            f'causality="{var.causality}"',
        ]
        if var.causality == "parameter":
            attrs.append('variability="fixed"')
        elif var.type != "Real":
            attrs.append('variability="discrete"')
        type_attrs = []
        if var.unit:
            type_attrs.append(f"unit={quoteattr(var.unit)}")
        if var.causality == "parameter":
            attrs.append('initial="exact"')
            type_attrs.append(f'start="{starts[var.name]!r}"')
        elif var.causality == "input":
            type_attrs.append('start="0"')
        else:
            outputs.append(i)
        lines.append(f"    <ScalarVariable {' '.join(attrs)}>")
        lines.append(f"      <{var.type} {' '.join(type_attrs)}/>")
        lines.append("    </ScalarVariable>")
    lines += [
        "  </ModelVariables>",
        "  <ModelStructure>",
        "    <Outputs>",
        *[f'      <Unknown index="{i}"/>' for i in outputs],
        "    </Outputs>",
        "    <InitialUnknowns>",
        *[f'      <Unknown index="{i}"/>' for i in outputs],
        "    </InitialUnknowns>",
        "  </ModelStructure>",
        "</fmiModelDescription>",
        "",
    ]
    return "\n".join(lines)


def variables_header(params: IndicatorParams, guid: str) -> str:
    """``wsm_vars.h``: GUID, and per type a table of (field offset, causality, start)."""
    refs, starts = _value_references(), start_values(params)
    out = [
        "/* Generated by fmus/wsm/build.py from its VARIABLES table: do not edit. */",
        "#ifndef ATVSIM_WSM_VARS_H",
        "#define ATVSIM_WSM_VARS_H",
        "#include <stddef.h>",
        f'#define WSM_GUID "{guid}"',
        "enum { WSM_INPUT = 0, WSM_PARAMETER = 1, WSM_OUTPUT = 2 };",
        "typedef struct { size_t offset; int causality; double start; } WsmVar;",
    ]
    for typ in ("Real", "Integer", "Boolean"):
        rows = [v for v in VARIABLES if v.type == typ]
        out.append(f"#define WSM_N_{typ.upper()} {len(rows)}")
        out.append(f"static const WsmVar WSM_{typ.upper()}[WSM_N_{typ.upper()}] = {{")
        for var in sorted(rows, key=lambda v: refs[v.name]):
            caus = {"input": "WSM_INPUT", "parameter": "WSM_PARAMETER", "output": "WSM_OUTPUT"}[var.causality]
            start = float(starts.get(var.name, 0.0))
            out.append(f"    {{offsetof(WsmData, {var.field}), {caus}, {start!r}}}, /* {var.name} */")
        out.append("};")
    out.append("#endif")
    return "\n".join(out) + "\n"


def build_wsm_fmu(dest: Path | str, parameters: Path | str = DEFAULT_PARAMETERS) -> Path:
    """Build ``atvsim_wsm.fmu`` into ``dest`` with parameter start values from ``parameters``."""
    params = load_params(parameters)
    guid = "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, "atvsim-wsm:" + model_description(params, "")))[:36] + "}"
    with tempfile.TemporaryDirectory(prefix="atvsim_wsm_") as tmp:
        header = Path(tmp) / "wsm_vars.h"
        header.write_text(variables_header(params, guid))
        sources = [C_DIR / "common" / "fmi2_cs.c", HERE / "wsm_core.c", HERE / "model.c"]
        return build_c_fmu(
            MODEL_IDENTIFIER,
            sources,
            model_description(params, guid),
            Path(dest),
            include_dirs=[C_DIR / "common", HERE, Path(tmp)],
            extra_cflags=["-std=c99", "-Wall", "-Wextra", "-fvisibility=hidden", "-ffp-contract=off"],
        )
