"""Native table-driven FMUs: one Python table makes modelDescription.xml and vars.c.

A model (fmus/wsm, fmus/controller) describes each FMU variable once (:class:`Var`: name,
type, causality, unit, the C field of its data block). From that table and the start
values, :func:`model_description` writes ``modelDescription.xml`` (with lxml) and
:func:`vars_source` the C file of (offset, causality, start) tables read by
``fmus/c/common/table_model.c``, so the two cannot disagree.

Call order: ``build_table_fmu(model, starts, dest)`` → the ``.fmu`` path.
"""

from __future__ import annotations

import math
import tempfile
import uuid
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lxml import etree

from controllers import sampling, wsm
from controllers.indicator import CLASS_RANGES, MAX_CLASSES, MAX_LOAD_POINTS, N_CLASSES, GroundClass
from controllers.ranges import Range, number_text
from fmus.fmi3_stubs import write_stubs
from fmus.native import C_DIR, build_c_fmu

# MAX_CLASSES: WSM_MAX_CLASSES in fmus/wsm/wsm_core.h (controllers.indicator's)
MAX_LOAD = MAX_LOAD_POINTS  # WSM_MAX_LOAD: network points beyond LLT 0 per class


@dataclass(frozen=True)
class Var:
    """One FMU variable and the C field (in the model's data struct) behind it."""

    name: str
    type: str  # Real | Integer | Boolean
    causality: str  # input | output | parameter
    field: str
    unit: str | None = None
    description: str = ""
    #: the valid range of a parameter, [lo, hi] (None: unbounded), written as min/max into
    #: the model description and into vars.c, by which the FMU refuses a value at fmi2SetX
    #: and checks every parameter at fmi2ExitInitializationMode (table_model.c): with it
    #: every loop and index of the C code stays bounded. Taken from the model's own range
    #: table in controllers/ (:meth:`ranged`), never written here.
    lo: float | None = None
    hi: float | None = None

    @classmethod
    def ranged(
        cls, name: str, type: str, field: str, rng: Range, unit: str | None, description: str = ""
    ) -> Var:
        """A parameter whose range is ``rng`` (a model's ``controllers`` range record)."""
        if (unit or "1") != rng.unit:
            raise ValueError(f"{name}: the table's unit {unit!r} is not its range's {rng.unit!r}")
        if (type == "Integer") != rng.integer:
            raise ValueError(
                f"{name}: a {type} variable with a range of {'integers' if rng.integer else 'reals'}"
            )
        return cls(name, type, "parameter", field, unit, description, rng.lo, rng.hi)


@dataclass(frozen=True)
class TableModel:
    """A native model: its identifier, description, variables, C data type and sources."""

    identifier: str
    description: str
    variables: tuple[Var, ...]
    data_type: str  # the C struct of the data block
    data_header: Path  # declares data_type
    sources: tuple[Path, ...]  # the model's own C files (model.c, cores)
    include_dirs: tuple[Path, ...]
    #: each output's inputs (by name) in the model description's ModelStructure; None: not
    #: declared, which FMI reads as every input. A master takes them for its algebraic loops
    #: and its Gauss-Seidel order (cosim/validation.py), so a model declares what it really
    #: reads: the sensors' each reading its own truth, the estimator nothing of the steering.
    dependencies: Mapping[str, tuple[str, ...]] | None = None
    #: parameter sets compiled into the FMU, ``(name, values)``: each gives the same
    #: parameters, by name, and the model's initialisation writes set k (1..len(sets)) over
    #: the parameters as set when its Integer parameter ``set_selector`` is k
    #: (``table_apply_set``, ``fmus/c/common/table_model.c``); the selector's range is
    #: [0, len(sets)]
    sets: tuple[tuple[str, Mapping[str, float | int]], ...] = ()
    set_selector: str | None = None

    def __post_init__(self) -> None:
        self._check_sets()
        if self.dependencies is None:
            return
        names = {v.name: v.causality for v in self.variables}
        outputs = {n for n, c in names.items() if c == "output"}
        bad = [n for n in self.dependencies if n not in outputs]
        bad += [i for ins in self.dependencies.values() for i in ins if names.get(i) != "input"]
        missing = outputs - set(self.dependencies)
        if bad or missing:
            raise ValueError(
                f"{self.identifier}: dependencies name {bad} (not outputs or inputs), miss {sorted(missing)}"
            )

    def _check_sets(self) -> None:
        if not self.sets and self.set_selector is None:
            return
        params = {v.name: v for v in self.variables if v.causality == "parameter"}
        selector = params.get(self.set_selector or "")
        bounds = None if selector is None else (selector.lo, selector.hi)
        if selector is None or selector.type != "Integer" or bounds != (0, len(self.sets)):
            raise ValueError(
                f"{self.identifier}: the set selector {self.set_selector!r} must be an Integer parameter "
                f"of range [0, {len(self.sets)}]"
            )
        names = list(self.sets[0][1]) if self.sets else []
        for label, values in self.sets:
            bad = [n for n in values if n not in params or n == self.set_selector]
            if bad or list(values) != names:
                raise ValueError(
                    f"{self.identifier}: set {label!r} must give the same parameters as the first, "
                    f"each a parameter of the model (not {bad})"
                )
            for name, value in values.items():
                var = params[name]
                if not ((var.lo is None or value >= var.lo) and (var.hi is None or value <= var.hi)):
                    raise ValueError(
                        f"{self.identifier}: set {label!r}: {name} = {value!r} is outside "
                        f"[{var.lo}, {var.hi}]"
                    )


VEHICLE_PARAMETERS = (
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
    ("h_rc", "m", "roll centre O' above the ground (identified; 0: on the ground, the paper's)"),
    ("phi_lift", "rad", "roll beyond which the stiffness is k_lift k_r: an inner wheel lifts (identified)"),
    ("k_lift", "1", "fraction of k_r acting beyond phi_lift (identified; 1: the paper's linear k_r)"),
)


def vehicle_and_classes(prefix: str) -> list[Var]:
    """The WSM vehicle parameters and the ground-class table, at C field ``prefix``, with
    the ranges of ``controllers.wsm.RANGES`` and ``controllers.indicator.CLASS_RANGES``."""
    out = [
        Var.ranged(n, "Real", f"{prefix}vehicle.{n}", wsm.RANGES[n], u, d) for n, u, d in VEHICLE_PARAMETERS
    ]
    out.append(
        Var.ranged(
            "n_classes", "Integer", f"{prefix}n_classes", N_CLASSES, None, "number of ground classes used"
        )
    )
    r = CLASS_RANGES
    for k in range(MAX_CLASSES):
        c = f"{prefix}classes[{k}]"
        out += [
            Var.ranged(
                f"class_C_{k}", "Real", f"{c}.C", r["C"], "N/rad", f"cornering stiffness of ground class {k}"
            ),
            Var.ranged(
                f"class_S_{k}", "Real", f"{c}.S", r["S"], "rad", f"slip threshold of ground class {k}"
            ),
            Var.ranged(
                f"class_n_load_{k}",
                "Integer",
                f"{c}.n_load",
                r["n_load"],
                None,
                f"network points of ground class {k} beyond LLT 0 (0: independent of the load)",
            ),
        ]
        for j in range(MAX_LOAD):
            where = f"ground class {k}, network point {j}"
            out += [
                Var.ranged(
                    f"class_load_llt_{k}_{j}",
                    "Real",
                    f"{c}.load_llt[{j}]",
                    r["load_llt"],
                    "1",
                    f"NSM |LLT| of {where}",
                ),
                Var.ranged(
                    f"class_load_C_{k}_{j}",
                    "Real",
                    f"{c}.load_C[{j}]",
                    r["load_C"],
                    "N/rad",
                    f"cornering stiffness of {where}",
                ),
                Var.ranged(
                    f"class_load_S_{k}_{j}",
                    "Real",
                    f"{c}.load_S[{j}]",
                    r["load_S"],
                    "rad",
                    f"slip threshold of {where}",
                ),
            ]
    return out


#: the vehicle and class parameters a vehicle set replaces (:func:`vehicle_and_classes`)
SET_DESCRIPTION = (
    "the 16 vehicle parameters (m ... k_lift), n_classes and every class_* parameter "
    "(8 classes: C, S, n_load and 3 network points' llt, C, S); the other settings stay as set"
)


def sampled_device(what: str) -> list[Var]:
    """The parameters of a sampled device (``controllers.sampling``): its own
    ``sample_period`` and the ``vehicle_set`` it is told to take, fields of the same names
    in the model's data block. ``what`` names its outputs in the description."""
    sets = ", ".join(f"{k} = {name}" for k, name in enumerate(sampling.VEHICLE_SETS, start=1))
    return [
        Var.ranged(
            "sample_period",
            "Real",
            "sample_period",
            sampling.RANGES["sample_period"],
            "s",
            f"the device's own sample period T, whatever the communication step: samples at start "
            f"time + n*T, each with the inputs set for the step that contains its instant; {what} "
            f"shown from that instant + T on and held between samples (the standard systems' "
            f"{sampling.SAMPLE_PERIOD!r} s)",
        ),
        Var.ranged(
            "vehicle_set",
            "Integer",
            "vehicle_set",
            sampling.RANGES["vehicle_set"],
            None,
            f"0: the parameters as set (defaults: the ISM without pilot's); {sets} (learnt sets, "
            f"compiled in): at initialisation the set replaces {SET_DESCRIPTION}",
        ),
    ]


def vehicle_and_class_starts(vehicle, classes) -> dict[str, float | int]:
    """Start values of :func:`vehicle_and_classes` (unused class slots get C = S = 1, unused
    network points LLT 1 and their class's C and S)."""
    values: dict[str, float | int] = {n: getattr(vehicle, n) for n, _, _ in VEHICLE_PARAMETERS}
    values["n_classes"] = len(classes)
    for k in range(MAX_CLASSES):
        cls = classes[k] if k < len(classes) else None
        values[f"class_C_{k}"] = cls.C if cls else 1.0
        values[f"class_S_{k}"] = cls.S if cls else 1.0
        network = cls.network if cls else ()
        values[f"class_n_load_{k}"] = len(network)
        for j in range(MAX_LOAD):  # unused points: LLT 1, the class's own values
            llt, C, S = (
                network[j] if j < len(network) else (1.0, values[f"class_C_{k}"], values[f"class_S_{k}"])
            )
            values.update(
                {f"class_load_llt_{k}_{j}": llt, f"class_load_C_{k}_{j}": C, f"class_load_S_{k}_{j}": S}
            )
    return values


def vehicle_and_classes_of(values: Mapping[str, Any]) -> tuple[wsm.WsmParams, tuple[GroundClass, ...]]:
    """The vehicle and the ground classes an FMU runs with, from the values of every
    parameter of :func:`vehicle_and_classes` (:func:`vehicle_and_class_starts`' inverse):
    ``n_classes`` classes, named ``class_<k>``, each with its ``class_n_load_<k>`` network
    points. Slots the counts leave out are not the model's; a count beyond the table reads
    the slots it lacks as unused ones (C = S = 1), which the model's ``problems()`` then
    refuses. Raises ValueError for a negative count, which no model can hold."""
    vehicle = wsm.WsmParams(**{n: values[n] for n, _, _ in VEHICLE_PARAMETERS}, C=1.0, S=1.0)
    counts = {"n_classes": values["n_classes"]}
    counts.update(
        {f"class_n_load_{k}": values.get(f"class_n_load_{k}", 0) for k in range(max(counts["n_classes"], 0))}
    )
    negative = [f"{name} = {n}" for name, n in counts.items() if n < 0]
    if negative:
        raise ValueError(f"{', '.join(negative)}: a count cannot be negative")
    classes = []
    for k in range(values["n_classes"]):
        network = tuple(
            tuple(values.get(f"class_load_{x}_{k}_{j}", 1.0) for x in ("llt", "C", "S"))
            for j in range(counts[f"class_n_load_{k}"])
        )
        C, S = values.get(f"class_C_{k}", 1.0), values.get(f"class_S_{k}", 1.0)
        classes.append(GroundClass(f"class_{k}", C, S, network))
    return vehicle, tuple(classes)


def parameter_problems(model: TableModel, given: Mapping[str, Any]) -> list[tuple[str | None, str]]:
    """What ``model``'s FMU refuses one by one of the parameter values ``given``: ``(name,
    problem)`` for each value of an unknown name, of the wrong type or outside its range
    (the model description's min and max, by which the FMU refuses it at fmi2SetX), in
    ``given``'s order. The rules between parameters are the model's
    (``fmus/*/build.py`` ``parameter_problems``)."""
    table = {v.name: v for v in model.variables if v.causality == "parameter"}
    out: list[tuple[str | None, str]] = []
    for name, value in given.items():
        var = table.get(name)
        if var is None:
            out.append((name, f"the {model.identifier} FMU has no parameter {name!r}"))
            continue
        kinds = {"Real": (int, float), "Integer": (int,), "Boolean": (bool,)}[var.type]
        if (isinstance(value, bool) and var.type != "Boolean") or not isinstance(value, kinds):
            out.append(
                (
                    name,
                    f"{value!r} is not {'an' if var.type == 'Integer' else 'a'} {var.type} "
                    f"(the {model.identifier} FMU's type)",
                )
            )
        elif var.type != "Boolean" and not (
            (var.lo is None or value >= var.lo) and (var.hi is None or value <= var.hi)
        ):
            lo = "-inf" if var.lo is None else number_text(var.lo)
            hi = "inf" if var.hi is None else number_text(var.hi)
            unit = f" {var.unit}" if var.unit and var.unit != "1" else ""
            out.append(
                (
                    name,
                    f"{value!r} is outside its range [{lo}, {hi}]{unit} "
                    f"(the {model.identifier} FMU's min and max)",
                )
            )
    return out


def value_references(variables: Sequence[Var]) -> dict[str, int]:
    """Per type, value references 0, 1, 2, ... in table order."""
    counters: dict[str, int] = {}
    refs = {}
    for var in variables:
        refs[var.name] = counters.get(var.type, 0)
        counters[var.type] = refs[var.name] + 1
    return refs


# fmus/c/common/fmi3_cs.c: FMI 3.0 value references are unique across types
FMI3_BASE = {"Real": 0, "Integer": 100000, "Boolean": 200000}
FMI3_TIME_VR = 300000
FMI3_TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}
FMI3_IMPLEMENTED = (  # the functions fmi3_cs.c defines; the rest are stubs (fmus/fmi3_stubs.py)
    "fmi3GetVersion", "fmi3SetDebugLogging", "fmi3InstantiateCoSimulation", "fmi3FreeInstance",
    "fmi3EnterInitializationMode", "fmi3ExitInitializationMode", "fmi3Terminate", "fmi3Reset",
    "fmi3GetFloat64", "fmi3SetFloat64", "fmi3GetInt32", "fmi3SetInt32", "fmi3GetBoolean", "fmi3SetBoolean",
    "fmi3GetFMUState", "fmi3SetFMUState", "fmi3FreeFMUState", "fmi3SerializedFMUStateSize",
    "fmi3SerializeFMUState", "fmi3DeserializeFMUState", "fmi3DoStep",
)  # fmt: skip


def _text(value: float | int | bool, typ: str) -> str:
    return ("true" if value else "false") if typ == "Boolean" else repr(value)


_DEG = 180.0 / math.pi
#: Each unit our FMUs declare: its SI base-unit exponents (FMI's <BaseUnit>, kg m s A K
#: mol cd rad) and display units with their factors (value in display = factor x value),
#: so that FMPy, OMSimulator and other tools can convert and show degrees. None: no
#: <BaseUnit>, for the sensors' noise densities and random walks, whose exponents are
#: halves (rad/s/sqrt(Hz) is rad s^-1/2), which FMI's integer exponents cannot write.
BASE_UNITS: dict[str, tuple[dict[str, int] | None, tuple[tuple[str, float], ...]]] = {
    "1": ({}, ()),
    "s": ({"s": 1}, ()),
    "Hz": ({"s": -1}, ()),
    "s/m": ({"s": 1, "m": -1}, ()),
    "m": ({"m": 1}, ()),
    "m/s": ({"m": 1, "s": -1}, (("km/h", 3.6),)),
    "m/s2": ({"m": 1, "s": -2}, ()),
    "kg": ({"kg": 1}, ()),
    "kg.m2": ({"kg": 1, "m": 2}, ()),
    "rad": ({"rad": 1}, (("deg", 180.0 / math.pi),)),
    "rad/s": ({"rad": 1, "s": -1}, (("deg/s", 180.0 / math.pi),)),
    "rad2/s2": ({"rad": 2, "s": -2}, ()),
    "rad.s2/m": ({"rad": 1, "s": 2, "m": -1}, (("deg/(m/s2)", 180.0 / math.pi),)),
    "N": ({"kg": 1, "m": 1, "s": -2}, ()),
    "N.m": ({"kg": 1, "m": 2, "s": -2}, ()),
    "N.s": ({"kg": 1, "m": 1, "s": -1}, ()),
    "N/m": ({"kg": 1, "s": -2}, ()),
    "N.s/m": ({"kg": 1, "s": -1}, ()),
    "N/rad": ({"kg": 1, "m": 1, "s": -2, "rad": -1}, ()),
    "N.m/rad": ({"kg": 1, "m": 2, "s": -2, "rad": -1}, ()),
    "N.m.s/rad": ({"kg": 1, "m": 2, "s": -1, "rad": -1}, ()),
    "rad/s/sqrt(Hz)": (None, (("deg/s/sqrt(Hz)", _DEG),)),
    "rad/sqrt(Hz)": (None, (("deg/sqrt(Hz)", _DEG),)),
    "m/s2/sqrt(Hz)": (None, ()),
    "m/s/sqrt(Hz)": (None, ()),
    "rad/s/sqrt(s)": (None, (("deg/s/sqrt(s)", _DEG),)),
    "rad/sqrt(s)": (None, (("deg/sqrt(s)", _DEG),)),
    "m/s2/sqrt(s)": (None, ()),
    "m/s/sqrt(s)": (None, ()),
    "1/rad": ({"rad": -1}, (("1/deg", math.pi / 180.0),)),
}


def fill_unit_definitions(
    definitions: Any, units: Sequence[str], owner: str, sub_element: Callable = etree.SubElement
) -> None:
    """Append a ``<Unit>`` with its ``<BaseUnit>`` and ``<DisplayUnit>``s (deg for
    angles) to the ``<UnitDefinitions>`` element ``definitions``, for each of ``units``.
    ``sub_element`` is lxml's or ElementTree's ``SubElement`` (the same signature).
    Raises ValueError naming ``owner`` for a unit :data:`BASE_UNITS` does not have."""
    for unit in units:
        if unit not in BASE_UNITS:
            raise ValueError(
                f"{owner}: unit {unit!r} has no entry in fmus/ctable.py BASE_UNITS "
                f"(known: {', '.join(BASE_UNITS)}); add its SI base-unit exponents there"
            )
        element = sub_element(definitions, "Unit", name=unit)
        base, displays = BASE_UNITS[unit]
        if base is not None:
            sub_element(element, "BaseUnit", {k: str(v) for k, v in base.items()})
        for name, factor in displays:
            sub_element(element, "DisplayUnit", name=name, factor=repr(factor))


def _document(
    model: TableModel, version: str, identity: dict[str, str], state: str, categories: Sequence[str]
) -> tuple[etree._Element, etree._Element]:
    """The model description up to an empty ``<ModelVariables>`` (returned with the root).
    FMI 2.0 and 3.0 differ here in the identity attribute (guid / instantiationToken),
    the capitalisation of FMUstate and the log categories."""
    root = etree.Element(
        "fmiModelDescription",
        fmiVersion=version,
        modelName=model.identifier,
        **identity,
        description=model.description,
        generationTool="atvsim fmus/ctable.py",
        variableNamingConvention="flat",
    )
    etree.SubElement(
        root,
        "CoSimulation",
        modelIdentifier=model.identifier,
        canHandleVariableCommunicationStepSize="true",
        **{f"canGetAndSet{state}": "true", f"canSerialize{state}": "true"},
        needsExecutionTool="false",
    )
    units = sorted({v.unit for v in model.variables if v.unit})
    if units:
        fill_unit_definitions(etree.SubElement(root, "UnitDefinitions"), units, model.identifier)
    logs = etree.SubElement(root, "LogCategories")
    for category in categories:
        etree.SubElement(logs, "Category", name=category)
    etree.SubElement(root, "DefaultExperiment", startTime="0", stepSize="0.01")
    return root, etree.SubElement(root, "ModelVariables")


def _attributes(
    var: Var, vr: int, starts: Mapping[str, float | int]
) -> tuple[dict[str, str], dict[str, str]]:
    """The variable's attributes and its type element's (unit, start), shared by FMI 2.0
    and 3.0 (which puts both on one element)."""
    attrs = {"name": var.name, "valueReference": str(vr), "description": var.description}
    attrs["causality"] = var.causality
    if var.causality == "parameter":
        attrs["variability"] = "fixed"
    elif var.type != "Real":
        attrs["variability"] = "discrete"
    type_attrs = {"unit": var.unit} if var.unit else {}
    for key, bound in (("min", var.lo), ("max", var.hi)):
        if bound is not None:
            type_attrs[key] = _text(int(bound) if var.type == "Integer" else float(bound), var.type)
    if var.causality == "parameter":
        attrs["initial"] = "exact"
        type_attrs["start"] = _text(starts[var.name], var.type)
    elif var.causality == "input":
        type_attrs["start"] = _text(False if var.type == "Boolean" else 0, var.type)
    return attrs, type_attrs


def _serialize(root: etree._Element) -> str:
    return etree.tostring(root, pretty_print=True, xml_declaration=True, encoding="UTF-8").decode("utf-8")


def model_description_fmi3(model: TableModel, starts: Mapping[str, float | int], token: str) -> str:
    """The FMI 3.0 ``modelDescription.xml`` of ``model`` (same variables, names and starts)."""
    refs = value_references(model.variables)
    root, variables = _document(
        model, "3.0", {"instantiationToken": token}, "FMUState", ("logStatusError", "logFmiCalls")
    )
    etree.SubElement(
        variables,
        "Float64",
        name="time",
        valueReference=str(FMI3_TIME_VR),
        causality="independent",
        variability="continuous",
        description="simulation time",
    )
    outputs = []
    for var in model.variables:
        vr = FMI3_BASE[var.type] + refs[var.name]
        attrs, type_attrs = _attributes(var, vr, starts)
        if var.type != "Real":  # FMI 3.0: units only on Float64
            type_attrs.pop("unit", None)
        if var.causality == "output":
            outputs.append(vr)
        etree.SubElement(variables, FMI3_TYPES[var.type], {**attrs, **type_attrs})
    structure = etree.SubElement(root, "ModelStructure")
    vrs = {var.name: FMI3_BASE[var.type] + refs[var.name] for var in model.variables}
    for kind in ("Output", "InitialUnknown"):
        for var in (v for v in model.variables if v.causality == "output"):
            extra = _dependencies(model, var.name, vrs) if kind == "Output" else {}
            etree.SubElement(structure, kind, valueReference=str(vrs[var.name]), **extra)
    return _serialize(root)


def _dependencies(model: TableModel, output: str, index: Mapping[str, int]) -> dict[str, str]:
    """The ``dependencies`` attribute of ``output``'s ModelStructure element (the inputs'
    indices or value references, as ``index`` numbers them), if the model declares them."""
    if model.dependencies is None:
        return {}
    return {"dependencies": " ".join(str(index[name]) for name in model.dependencies[output])}


def model_description(model: TableModel, starts: Mapping[str, float | int], guid: str) -> str:
    """The FMI 2.0 ``modelDescription.xml`` of ``model``."""
    refs = value_references(model.variables)
    root, variables = _document(model, "2.0", {"guid": guid}, "FMUstate", ("logStatusError", "logFmiCalls"))
    outputs = []
    for i, var in enumerate(model.variables, start=1):
        attrs, type_attrs = _attributes(var, refs[var.name], starts)
        if var.causality == "output":
            outputs.append((i, var.name))
        scalar = etree.SubElement(variables, "ScalarVariable", attrs)
        etree.SubElement(scalar, var.type, type_attrs)
    structure = etree.SubElement(root, "ModelStructure")
    index = {var.name: i for i, var in enumerate(model.variables, start=1)}
    for kind in ("Outputs", "InitialUnknowns"):
        unknowns = etree.SubElement(structure, kind)
        for i, name in outputs:
            extra = _dependencies(model, name, index) if kind == "Outputs" else {}
            etree.SubElement(unknowns, "Unknown", index=str(i), **extra)
    return _serialize(root)


def vars_source(model: TableModel, starts: Mapping[str, float | int], guid: str) -> str:
    """``vars.c``: the GUID and, per type, the (offset, causality, start, lo, hi, name, unit)
    tables. Raises ValueError for a parameter whose start value is outside its range."""
    refs = value_references(model.variables)
    out = [
        f"/* Generated by fmus/ctable.py for {model.identifier}: do not edit. */",
        "#include <math.h>",
        "#include <stddef.h>",
        f'#include "{model.data_header.name}"',
        '#include "table_model.h"',
        f'const char ATV_MODEL_GUID[] = "{guid}";',
    ]
    caus = {"input": "TABLE_INPUT", "parameter": "TABLE_PARAMETER", "output": "TABLE_OUTPUT"}
    for typ in ("Real", "Integer", "Boolean"):
        rows = sorted((v for v in model.variables if v.type == typ), key=lambda v: refs[v.name])
        out.append(f"const unsigned TABLE_N_{typ.upper()} = {len(rows)};")
        out.append(f"const TableVar TABLE_{typ.upper()}[{max(len(rows), 1)}] = {{")
        for var in rows:
            start = float(starts.get(var.name, 0.0))
            if var.causality == "parameter" and not (
                (var.lo is None or start >= var.lo) and (var.hi is None or start <= var.hi)
            ):
                raise ValueError(
                    f"{model.identifier}: the start value {start!r} of {var.name} is outside its range "
                    f"[{var.lo}, {var.hi}]"
                )
            lo = "-HUGE_VAL" if var.lo is None else repr(float(var.lo))
            hi = "HUGE_VAL" if var.hi is None else repr(float(var.hi))
            where = f"offsetof({model.data_type}, {var.field})"
            unit = "" if var.unit in (None, "1") else var.unit
            out.append(
                f'    {{{where}, {caus[var.causality]}, {start!r}, {lo}, {hi}, "{var.name}", "{unit}"}},'
            )
        if not rows:
            out.append('    {0, 0, 0.0, 0.0, 0.0, "", ""},')
        out.append("};")
    out += _sets_source(model)
    return "\n".join(out) + "\n"


def with_starts(
    model: TableModel, base: Mapping[str, float | int], starts: Mapping[str, Any]
) -> dict[str, float | int]:
    """``base`` (every parameter's start value) with ``starts`` over it: the start values
    of an FMU specialised to a component's parameters (``fmus.catalog.specialized_fmu``).
    Raises ValueError with every problem :func:`parameter_problems` finds (a name that is
    not a parameter of ``model``, a value of the wrong type or outside its range)."""
    if problems := parameter_problems(model, starts):
        raise ValueError("; ".join(f"{name}: {problem}" for name, problem in problems))
    kinds = {v.name: v.type for v in model.variables}
    return {**base, **{k: float(v) if kinds[k] == "Real" else int(v) for k, v in starts.items()}}


def _sets_source(model: TableModel) -> list[str]:
    """The C tables of ``model.sets`` (``TABLE_SETS``, ``table_model.h``)."""
    fields = {v.name: v for v in model.variables}
    size = len(model.sets[0][1]) if model.sets else 0
    out = [f"const unsigned TABLE_N_SETS = {len(model.sets)};", f"const unsigned TABLE_SET_SIZE = {size};"]
    names = ", ".join(f'"{label}"' for label, _ in model.sets) or '""'
    out.append(f"const char *const TABLE_SET_NAMES[{max(len(model.sets), 1)}] = {{{names}}};")
    out.append(f"const TableAssign TABLE_SETS[{max(len(model.sets) * size, 1)}] = {{")
    for label, values in model.sets:
        out.append(f"    /* {label} */")
        for name, value in values.items():
            var = fields[name]
            integer = int(var.type == "Integer")
            where = f"offsetof({model.data_type}, {var.field})"
            out.append(f"    {{{where}, {integer}, {float(value)!r}}}, /* {name} */")
    if not model.sets:
        out.append("    {0, 0, 0.0},")
    out.append("};")
    return out


def build_table_fmu(
    model: TableModel, starts: Mapping[str, float | int], dest: Path | str, fmi_version: str = "2.0"
) -> Path:
    """Generate, compile and package ``<identifier>.fmu`` into ``dest``, as an FMI 2.0 or
    3.0 co-simulation FMU from the same model sources (plumbing ``fmi2_cs.c`` or
    ``fmi3_cs.c``). The two variants share the GUID / instantiation token."""
    if fmi_version not in ("2.0", "3.0"):
        raise ValueError(f"fmi_version {fmi_version!r}: use '2.0' or '3.0'")
    guid = (
        "{"
        + str(
            uuid.uuid5(
                uuid.NAMESPACE_URL, f"atvsim-{model.identifier}:" + model_description(model, starts, "")
            )
        )
        + "}"
    )
    with tempfile.TemporaryDirectory(prefix=f"{model.identifier}_") as tmp:
        vars_c = Path(tmp) / "vars.c"
        vars_c.write_text(vars_source(model, starts, guid))
        common = C_DIR / "common"
        if fmi_version == "2.0":
            plumbing, md = [common / "fmi2_cs.c"], model_description(model, starts, guid)
        else:
            stubs = write_stubs(FMI3_IMPLEMENTED, Path(tmp) / "fmi3_stubs.c")
            plumbing, md = [common / "fmi3_cs.c", stubs], model_description_fmi3(model, starts, guid)
        sources = [*plumbing, common / "atvsim_core.c", common / "table_model.c", *model.sources, vars_c]
        return build_c_fmu(
            model.identifier,
            sources,
            md,
            Path(dest),
            include_dirs=[common, *model.include_dirs],
            fmi_version=fmi_version,
            extra_cflags=["-std=c99", "-Wall", "-Wextra", "-fvisibility=hidden", "-ffp-contract=off"],
        )
