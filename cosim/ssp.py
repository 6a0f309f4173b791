"""SSP 1.0 (System Structure and Parameterization): export a system, import one.

Export (:func:`export_ssp`) writes an ``.ssp`` archive: ``SystemStructure.ssd``, the
FMUs under ``resources/``, one ``ssd:Component`` per component with a connector for every
input, output and parameter of its FMU, ``ssd:Connection`` elements with
``ssc:LinearTransformation`` for gains and offsets, parameter values inline as
``ssv:ParameterSet`` and the default experiment. What SSP 1.0 has no element for (the
step size and algorithm, multirate steps, delayed connections, input profiles, stop
conditions, what to record) goes into one annotation of type ``org.atvsim.system``
(JSON), which other tools ignore and :func:`load_ssp` reads back, so TOML -> SSP -> run
gives the same results as the TOML.

Import (:func:`load_ssp`) takes an ``.ssp`` archive or an ``.ssd`` file (FMUs relative to
its folder). The SSD is validated against the SSP 1.0 schema that FMPy ships
(:func:`fmpy.ssp.ssd.validate_tree`). Components must be FMUs in the top-level system
(nested systems and signal dictionaries are reported as unsupported). Parameter sets
bound to a component (inline or ``.ssv`` files) become its parameters; parameter sets
named ``atvsim.start`` become start values.
"""

from __future__ import annotations

import atexit
import json
import math
import re
import shutil
import tempfile
import zipfile
from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from pathlib import Path, PurePosixPath
from typing import Any

from .errors import Problems, SystemFileError
from .files import check_file
from .fmu import archive_file_limit, extract_archive, open_fmu
from .system import (
    ComponentSpec,
    Connection,
    CouplingScheme,
    Extrapolation,
    InputProfile,
    Interpolation,
    RecordSpec,
    SimulationSpec,
    StartValue,
    SystemSpec,
    split_ref,
)

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}
ANNOTATION = "org.atvsim.system"
START_SET = "atvsim.start"
_KINDS = {k: k for k in ("input", "output", "parameter", "calculatedParameter")}
_SSC_TYPES = {
    "Real": "Real", "Float64": "Real", "Float32": "Real",
    "Integer": "Integer", "Int32": "Integer", "Int64": "Integer", "Int16": "Integer", "Int8": "Integer",
    "UInt32": "Integer", "UInt16": "Integer", "UInt8": "Integer", "UInt64": "Integer",
    "Boolean": "Boolean", "String": "String",
}  # fmt: skip


def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


def _value_element(value: StartValue) -> tuple[str, str]:
    if isinstance(value, bool):
        return "Boolean", "true" if value else "false"
    if isinstance(value, int):
        return "Integer", str(value)
    if isinstance(value, float):
        return "Real", repr(value)
    return "String", str(value)


def _parse_value(kind: str, text: str | None) -> StartValue:
    """The value of an ``ssv:Real``/``Integer``/``Boolean``/``String`` element's ``value``.

    Raises ValueError saying what is wrong: a Real that is not a finite number (NaN and
    INF are refused), an Integer that is not an integer, a Boolean not true/false/1/0."""
    text = text or ""
    if kind == "Real":
        try:
            value = float(text)
        except ValueError:
            raise ValueError(f"Real {text!r} is not a number") from None
        if not math.isfinite(value):
            raise ValueError(f"Real {text!r} is not a finite number: give a finite value")
        return value
    if kind == "Integer":
        try:
            return int(text)
        except ValueError:
            raise ValueError(f"Integer {text!r} is not an integer") from None
    if kind == "Boolean":
        if text.strip() not in ("true", "false", "1", "0"):
            raise ValueError(f"Boolean {text!r} is not one of true, false, 1, 0")
        return text.strip() in ("true", "1")
    return text


def _parameter_set(name: str, values: Mapping[str, StartValue]):
    from lxml import etree

    ps = etree.Element(_q("ssv", "ParameterSet"), version="1.0", name=name, nsmap={"ssv": NS["ssv"]})
    params = etree.SubElement(ps, _q("ssv", "Parameters"))
    for var, value in values.items():
        p = etree.SubElement(params, _q("ssv", "Parameter"), name=var)
        kind, text = _value_element(value)
        etree.SubElement(p, _q("ssv", kind), value=text)
    return ps


def _settings(spec: SystemSpec, signals: str | None = None) -> dict[str, Any]:
    sim = spec.simulation
    return {
        "signals": signals,
        "simulation": {
            "step": sim.step,
            "algorithm": str(sim.algorithm),
            "extrapolation": str(sim.extrapolation),
            "stop_when": list(sim.stop_when),
            "watch": list(sim.watch),
        },
        "steps": {c.name: c.step for c in spec.components if c.step is not None},
        "delays": [[c.source, c.target] for c in spec.connections if c.delay],
        "inputs": [
            {
                "target": p.target,
                "times": list(p.times),
                "values": list(p.values),
                "interpolation": str(p.interpolation),
                **({"unit": p.unit} if p.unit is not None else {}),
            }
            for p in spec.inputs
        ],
        "record": {"variables": list(spec.record.variables), "interval": spec.record.interval},
    }


PARAMETERS_SSV = "resources/parameters.ssv"


def system_parameters(spec: SystemSpec) -> dict[str, StartValue]:
    """Every component's parameters and start values, by qualified name (``plant.mu``)."""
    return {f"{c.name}.{k}": v for c in spec.components for k, v in {**c.parameters, **c.start}.items()}


def ssd_document(
    spec: SystemSpec, resources: Mapping[str, str], name: str = "atvsim", signals: str | None = None
):
    """The ``SystemStructure.ssd`` tree of ``spec``; ``resources`` maps component names to
    their FMU's path inside the archive; ``signals`` names the component that plays the
    input profiles for other tools (see :func:`export_ssp`), if there is one.

    A component's connectors are its FMU's outputs and parameters, and the inputs that
    are connected or driven: SSP runners (FMPy's) set every input connector at every
    step, which would overwrite an unconnected input's start value. Every parameter and
    start value is also in ``resources/parameters.ssv`` under its qualified name
    (``plant.mu``), bound to the system, for runners that take one parameter set for
    the whole system (FMPy's ``simulate_ssp(..., parameter_set=read_ssv(...))``)."""
    from fmpy import read_model_description
    from lxml import etree

    driven = {c.target for c in spec.connections} | {p.target for p in spec.inputs}

    root = etree.Element(_q("ssd", "SystemStructureDescription"), version="1.0", name=name, nsmap=NS)
    system = etree.SubElement(root, _q("ssd", "System"), name=name)
    if system_parameters(spec):
        bindings = etree.SubElement(system, _q("ssd", "ParameterBindings"))
        etree.SubElement(bindings, _q("ssd", "ParameterBinding"), source=PARAMETERS_SSV)
    elements = etree.SubElement(system, _q("ssd", "Elements"))
    for comp in spec.components:
        el = etree.SubElement(
            elements,
            _q("ssd", "Component"),
            name=comp.name,
            source=resources[comp.name],
            type="application/x-fmu-sharedlibrary",
        )
        md = read_model_description(str(comp.fmu), validate=False)
        connectors = etree.SubElement(el, _q("ssd", "Connectors"))
        for v in md.modelVariables:
            kind = _KINDS.get(v.causality)
            if kind is None:
                continue
            if kind == "input" and f"{comp.name}.{v.name}" not in driven:
                continue
            c = etree.SubElement(connectors, _q("ssd", "Connector"), name=v.name, kind=kind)
            if v.type in _SSC_TYPES:
                etree.SubElement(c, _q("ssc", _SSC_TYPES[v.type]))
        if len(connectors) == 0:
            el.remove(connectors)
        sets = [(n, vals) for n, vals in (("parameters", comp.parameters), (START_SET, comp.start)) if vals]
        if sets:
            bindings = etree.SubElement(el, _q("ssd", "ParameterBindings"))
            for set_name, values in sets:
                b = etree.SubElement(bindings, _q("ssd", "ParameterBinding"))
                etree.SubElement(b, _q("ssd", "ParameterValues")).append(_parameter_set(set_name, values))
    if spec.connections:
        conns = etree.SubElement(system, _q("ssd", "Connections"))
        for conn in spec.connections:
            (se, sc), (ee, ec) = split_ref(conn.source), split_ref(conn.target)
            c = etree.SubElement(
                conns,
                _q("ssd", "Connection"),
                startElement=se,
                startConnector=sc,
                endElement=ee,
                endConnector=ec,
            )
            if conn.gain is not None or conn.offset is not None:
                etree.SubElement(
                    c,
                    _q("ssc", "LinearTransformation"),
                    factor=repr(1.0 if conn.gain is None else conn.gain),
                    offset=repr(0.0 if conn.offset is None else conn.offset),
                )
    sim = spec.simulation
    etree.SubElement(root, _q("ssd", "DefaultExperiment"), startTime=repr(sim.start), stopTime=repr(sim.stop))
    notes = etree.SubElement(root, _q("ssd", "Annotations"))
    note = etree.SubElement(notes, _q("ssc", "Annotation"), type=ANNOTATION)
    etree.SubElement(note, "{urn:atvsim}settings", nsmap={"atvsim": "urn:atvsim"}).text = json.dumps(
        _settings(spec, signals), indent=1
    )
    return root


#: builds the signal-table FMU of some profiles: (profiles, folder, target -> unit) -> FMU
SignalsBuilder = Callable[[Sequence[InputProfile], Path, Mapping[str, str]], Path]
#: (FMU, parameter values, folder) -> that FMU rebuilt into folder with the values as its
#: start values, or None if it cannot be (``fmus.catalog.specialized_fmu``)
Specializer = Callable[[Path, Mapping[str, StartValue], Path], "Path | None"]


def export_ssp(
    spec: SystemSpec,
    dest: Path | str,
    name: str | None = None,
    signals: SignalsBuilder | None = None,
    specialize: Specializer | None = None,
) -> Path:
    """Write ``spec`` as the SSP archive ``dest`` with its FMUs inside; returns ``dest``.

    With ``signals`` (atvsim passes ``fmus.signals``'s builder) and input profiles, the
    profiles also become a component, ``inputs``, whose FMU outputs them and is connected
    to their targets, so that SSP runners that know nothing of atvsim's annotation drive
    the system as ``atvsim run`` does. :func:`load_ssp` drops that component again and
    replays the profiles from the annotation, exactly as before.

    With ``specialize`` (atvsim passes ``fmus.catalog.specialized_fmu``), a component
    whose FMU it can rebuild is carried as that FMU with the component's parameters as
    its start values (``resources/<component>.fmu``), so that a runner that applies no
    parameter binding (FMPy's ``simulate_ssp`` called plainly) still runs them; the
    bindings stay, with the same values.
    """
    from fmpy.ssp.ssd import validate_tree
    from lxml import etree

    dest = Path(dest)
    if any(p.unit is not None for p in spec.inputs):  # the profiles in their targets' units, as they run
        from .validation import validate_system

        spec = replace(spec, inputs=validate_system(spec).spec.inputs)
    with tempfile.TemporaryDirectory(prefix="atvsim-ssp-export-") as tmp:
        spec, signal_name = _with_signals(spec, signals, Path(tmp))
        resources: dict[str, str] = {}
        files: dict[str, Path] = {}
        for comp in spec.components:
            fmu = Path(comp.fmu)
            if not fmu.is_file():
                raise SystemFileError(f"component {comp.name!r}: FMU {fmu} does not exist; build it first")
            own = None
            if specialize is not None and comp.parameters:
                try:
                    own = specialize(fmu, comp.parameters, Path(tmp) / "specialized" / comp.name)
                except ValueError as err:
                    problem = f"component {comp.name!r}: its parameters as start values: {err}"
                    raise SystemFileError(problem) from err
            if own is not None:
                arc = f"resources/{comp.name}.fmu"
                while arc in files:
                    arc = arc.removesuffix(".fmu") + "_.fmu"
                files[arc], resources[comp.name] = own, arc
                continue
            arc = next((a for a, p in files.items() if p.resolve() == fmu.resolve()), None)
            if arc is None:
                arc = f"resources/{fmu.stem}.fmu"
                while arc in files:
                    arc = arc.removesuffix(".fmu") + "_.fmu"
                files[arc] = fmu
            resources[comp.name] = arc
        root = ssd_document(spec, resources, name or dest.stem, signal_name)
        validate_tree(root, "SystemStructureDescription.xsd")  # ours must be valid: a bug if not
        dest.parent.mkdir(parents=True, exist_ok=True)
        tmp_archive = dest.with_name(dest.name + ".part")
        with zipfile.ZipFile(tmp_archive, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.writestr(
                "SystemStructure.ssd",
                etree.tostring(root, pretty_print=True, xml_declaration=True, encoding="UTF-8"),
            )
            for arc, fmu in files.items():
                zf.write(fmu, arc)
            if qualified := system_parameters(spec):
                ssv = _parameter_set("atvsim.parameters", qualified)
                zf.writestr(
                    PARAMETERS_SSV,
                    etree.tostring(ssv, pretty_print=True, xml_declaration=True, encoding="UTF-8"),
                )
        tmp_archive.replace(dest)
    return dest


def _with_signals(
    spec: SystemSpec, signals: SignalsBuilder | None, folder: Path
) -> tuple[SystemSpec, str | None]:
    """``spec`` with its profiles as a signal-table component (named ``inputs``, or
    ``inputs_``... if taken) connected to their targets, and that component's name."""
    if signals is None or not spec.inputs:
        return spec, None
    taken = {c.name for c in spec.components}
    name = "inputs"
    while name in taken:
        name += "_"
    units: dict[str, str] = {}
    for profile in spec.inputs:
        comp, var = split_ref(profile.target)
        variable = open_fmu(spec.component(comp).fmu).variables.get(var)
        if variable is not None and variable.unit:
            units[profile.target] = variable.unit
    fmu = signals(spec.inputs, folder, units)
    links = [Connection(f"{name}.{p.target}", p.target) for p in spec.inputs]
    return replace(
        spec, components=[*spec.components, ComponentSpec(name, fmu)], connections=[*spec.connections, *links]
    ), name


def _extract(archive: Path) -> Path:
    where = Path(tempfile.mkdtemp(prefix="atvsim-ssp-"))
    atexit.register(shutil.rmtree, where, True)
    if not zipfile.is_zipfile(archive):
        raise SystemFileError(f"{archive}: not an SSP archive (not a zip file)")
    why = extract_archive(archive, where)
    if why is not None:
        raise SystemFileError(f"{archive}: {why}")
    return where


#: the OSP (libcosim) annotation's type, and the step, start and stop it may give
OSP_ANNOTATION = "com.opensimulationplatform"


def _osp_algorithm(root: Any) -> dict[str, float]:
    """``baseStepSize``, ``startTime`` and ``stopTime`` of an OSP ``FixedStepAlgorithm``
    annotation anywhere in the SSD (libcosim writes it in ``ssd:DefaultExperiment``'s
    annotations), as floats; {} when there is none."""
    for note in root.iter(_q("ssc", "Annotation")):
        if note.get("type") != OSP_ANNOTATION:
            continue
        for el in note.iter():
            if isinstance(el.tag, str) and el.tag.rpartition("}")[2] == "FixedStepAlgorithm":
                out = {}
                for key in ("baseStepSize", "startTime", "stopTime"):
                    try:
                        if el.get(key) is not None:
                            out[key] = float(el.get(key))
                    except ValueError:
                        continue
                return out
    return {}


def load_ssp(
    path: Path | str, step: float | None = None, stop: float | None = None, algorithm: str | None = None
) -> SystemSpec:
    """Read an ``.ssp`` archive or ``.ssd`` file as a :class:`SystemSpec`.

    ``step`` is the communication step: given, else the ``org.atvsim.system``
    annotation's, else an OSP ``FixedStepAlgorithm``'s ``baseStepSize`` (SSP 1.0 has no
    element for it). ``stop``: given, else ``ssd:DefaultExperiment``'s, else the OSP
    annotation's. ``algorithm`` (``"jacobi"``, ``"gauss-seidel"``): given, else the
    atvsim annotation's, else Jacobi (libcosim's fixed-step algorithm's coupling, under
    which an algebraic loop between FMUs is stepped, not refused). For an archive without
    atvsim's annotation (another tool's), the spec's ``notes`` say which coupling, step and
    stop time were chosen and where each came from; the run logs them.

    Raises:
        SystemFileError: the file is missing, not an archive, not well-formed or not valid
            against the SSP 1.0 schema (nothing more can be read).
        InvalidSystemError: a valid SSP that atvsim cannot run as given: every problem
            (an unsupported element, an FMU or parameter file missing from the archive,
            no step or stop time), each named.
    """

    path = Path(path)
    check_file(path, "SSP", archive_file_limit())  # regular, bounded (cosim.files)
    archive = path.suffix.lower() == ".ssp"
    if archive:
        base = _extract(path)
        ssd = base / "SystemStructure.ssd"
        if not ssd.is_file():
            raise SystemFileError(f"{path}: the archive has no SystemStructure.ssd at its root")
    else:
        base, ssd = path.parent, path
    root = _parse(path, ssd, "SystemStructureDescription.xsd", "not valid against the SSP 1.0 schema")

    p = Problems(str(path))
    settings: dict[str, Any] = {}
    for note in root.iterfind("ssd:Annotations/ssc:Annotation", NS):
        if note.get("type") == ANNOTATION and len(note):
            try:
                settings = json.loads(note[0].text or "{}")
            except json.JSONDecodeError as err:
                p.add(f"annotation {ANNOTATION}", f"not valid JSON: {err}")
    system = root.find("ssd:System", NS)
    unsupported = [
        f"{el.tag.split('}')[1]} {el.get('name')!r}"
        for el in system.iterfind("ssd:Elements/*", NS)
        if el.tag != _q("ssd", "Component")
    ]
    if unsupported:
        p.add(
            "ssd:Elements",
            f"atvsim runs flat systems of FMU components; unsupported: {', '.join(unsupported)}",
        )
    steps = settings.get("steps", {})
    signals = settings.get("signals")  # the profiles as a component, for other tools
    components = []
    usable: set[str] = set()  # the components whose FMU is in the archive
    for el in system.iterfind("ssd:Elements/ssd:Component", NS):
        name, source = el.get("name"), el.get("source")
        if name == signals:
            continue
        where = f"component {name!r}"
        kind = el.get("type", "application/x-fmu-sharedlibrary")
        if kind != "application/x-fmu-sharedlibrary":
            p.add(where, f"has type {kind!r}; only FMUs are supported")
            continue
        fmu, outside = _inside(base, source or "", archive)
        if outside:
            p.add(where, f"source {source!r} {outside}")
        elif not fmu.is_file():
            p.add(where, f"FMU {source!r} is not in the SSP")
        else:
            usable.add(name)
        params: dict[str, StartValue] = {}
        start: dict[str, StartValue] = {}
        for b in el.iterfind("ssd:ParameterBindings/ssd:ParameterBinding", NS):
            sets = _binding_sets(
                b, base, archive, path, p, where, "give the values under the FMU's own variable names"
            )
            if sets is None:
                continue
            for ps in sets:
                into = start if ps.get("name") == START_SET else params
                prefix = b.get("prefix") or ""
                for par in ps.iterfind("ssv:Parameters/ssv:Parameter", NS):
                    value = next(iter(par), None)
                    if value is None:
                        continue
                    var = par.get("name").removeprefix(prefix)
                    try:
                        into[var] = _parse_value(value.tag.split("}")[1], value.get("value"))
                    except ValueError as err:
                        file = f"{b.get('source')}, " if b.get("source") else ""
                        p.add(f"{where}, {file}parameter {par.get('name')!r}", str(err))
        components.append(ComponentSpec(name, fmu, params, start, steps.get(name)))
    components = _apply_system_parameters(system, components, usable, base, archive, path, p)
    delays = {tuple(d) for d in settings.get("delays", [])}
    connections = []
    for c in system.iterfind("ssd:Connections/ssd:Connection", NS):
        if signals is not None and c.get("startElement") == signals:
            continue
        if not c.get("startElement") or not c.get("endElement"):
            p.add(
                f"connection {c.get('startConnector')!r} -> {c.get('endConnector')!r}",
                "uses a system connector; atvsim connects component connectors only",
            )
            continue
        src = f"{c.get('startElement')}.{c.get('startConnector')}"
        dst = f"{c.get('endElement')}.{c.get('endConnector')}"
        lt = c.find("ssc:LinearTransformation", NS)
        gain = offset = None
        if lt is not None:
            try:
                gain, offset = float(lt.get("factor", 1.0)), float(lt.get("offset", 0.0))
            except ValueError:
                p.add(
                    f"connection {src} -> {dst}",
                    "ssc:LinearTransformation's factor and offset must be numbers",
                )
        connections.append(Connection(src, dst, gain, offset, (src, dst) in delays))
    exp = root.find("ssd:DefaultExperiment", NS)
    sim_cfg = settings.get("simulation", {})
    osp = _osp_algorithm(root)
    dt, step_from = _first(
        (step, "step= (CLI: --step)"),
        (sim_cfg.get("step"), f"the {ANNOTATION} annotation"),
        (osp.get("baseStepSize"), "the OSP FixedStepAlgorithm annotation's baseStepSize"),
    )
    if dt is None:
        p.add(
            "communication step",
            "the archive gives none (SSP 1.0 has no element for it; no atvsim or OSP "
            "FixedStepAlgorithm annotation): pass step= (CLI: --step)",
        )
    stop, stop_from = _first(
        (stop, "stop= (CLI: --stop)"),
        (exp.get("stopTime") if exp is not None else None, "ssd:DefaultExperiment stopTime"),
        (osp.get("stopTime"), "the OSP FixedStepAlgorithm annotation's stopTime"),
    )
    if stop is None:
        p.add("ssd:DefaultExperiment", "no stopTime (nor an OSP annotation's): pass stop= (CLI: --stop)")
    start = float(exp.get("startTime", 0.0)) if exp is not None else osp.get("startTime", 0.0)
    config = f"annotation {ANNOTATION}"
    scheme = p.enum(sim_cfg, "algorithm", f"{config} simulation", CouplingScheme, CouplingScheme.JACOBI)
    if algorithm is not None:
        scheme = p.enum({"algorithm": algorithm}, "algorithm", "--algorithm", CouplingScheme, scheme)
    notes = ()
    if not settings and dt is not None and stop is not None:  # another tool's archive: say what was chosen
        notes = (
            f"{path.name}: coupling {_coupling_reason(scheme, algorithm, bool(osp))}; "
            f"step {float(dt):g} s from {step_from}; stop time {float(stop):g} s from {stop_from}",
        )
    sim = SimulationSpec(
        step=float(dt) if dt is not None else 1.0,
        stop=float(stop) if stop is not None else 0.0,
        start=float(start),
        algorithm=scheme,
        extrapolation=p.enum(
            sim_cfg, "extrapolation", f"{config} simulation", Extrapolation, Extrapolation.HOLD
        ),
        stop_when=p.strings(sim_cfg, "stop_when", f"{config} simulation"),
        watch=p.strings(sim_cfg, "watch", f"{config} simulation"),
    )
    inputs = []
    for i, item in enumerate(settings.get("inputs", [])):
        try:
            inputs.append(
                InputProfile(
                    item["target"],
                    tuple(item["times"]),
                    tuple(item["values"]),
                    Interpolation(item["interpolation"]),
                    item.get("unit"),
                )
            )
        except (KeyError, TypeError, ValueError) as err:
            p.add(
                f"{config} inputs[{i}]", f"not an input profile (target, times, values, interpolation): {err}"
            )
    rec = settings.get("record", {})
    p.raise_if_any()
    record = RecordSpec(tuple(rec.get("variables", ("*",))), rec.get("interval"))
    return SystemSpec(components, sim, connections, inputs, record, source=str(path), notes=notes)


#: how many unknown names, and how many bad values, of a system's parameter sets are listed
MAX_LISTED = 20


def _apply_system_parameters(
    system: Any,
    components: list[ComponentSpec],
    usable: set[str],
    base: Path,
    archive: bool,
    path: Path,
    p: Problems,
) -> list[ComponentSpec]:
    """``components`` with the system's parameter bindings applied (atvsim's export writes
    one, ``resources/parameters.ssv``; other tools read it, and may edit it).

    A name is qualified, ``component.variable`` (SSP 1.0's hierarchical name; a binding's
    ``prefix`` is removed first). As SSP 1.0 says, a system's bindings take precedence over
    its components' own, and a later binding over an earlier one. The value goes where a
    component binding put that variable (its parameters or its start values), else by the
    variable's causality. The checks are those of an inline value, and stricter than SSP
    1.0 (which ignores a name that matches nothing): an unknown component or variable, a
    value that is not a finite number of the variable's type, a variable that cannot be
    set, is a problem naming the file and the name (the first :data:`MAX_LISTED` of each).
    Only the FMUs of ``usable`` components (in the archive) are opened to check names.
    """
    from .fmu import check_fmu
    from .validation import _start_settable, _value_fits

    where = "ssd:System ParameterBindings"
    entries: dict[str, tuple[str, str | None, str]] = {}  # name -> (kind, text, the set's file)
    for b in system.iterfind("ssd:ParameterBindings/ssd:ParameterBinding", NS):
        sets = _binding_sets(b, base, archive, path, p, where, "name the values 'component.variable'")
        if sets is None:
            continue
        label = b.get("source") or "the system's inline parameter set"
        prefix = b.get("prefix") or ""
        for ps in sets:
            for par in ps.iterfind("ssv:Parameters/ssv:Parameter", NS):
                value = next(iter(par), None)
                if value is not None:
                    entries[par.get("name").removeprefix(prefix)] = (
                        value.tag.split("}")[1],
                        value.get("value"),
                        label,
                    )
    if not entries:
        return components
    by_name = {c.name: c for c in components}
    packages: dict[str, Any] = {}
    params = {c.name: dict(c.parameters) for c in components}
    start = {c.name: dict(c.start) for c in components}
    unknown: list[tuple[str, str]] = []
    bad: list[tuple[str, str]] = []
    for qualified, (kind, text, label) in entries.items():
        key = f"{label}: parameter {qualified!r}"
        comp, dot, var = qualified.partition(".")
        if not dot or not comp or not var:
            unknown.append((key, "not a qualified name 'component.variable' (e.g. 'plant.mu')"))
            continue
        if comp not in by_name:
            unknown.append((key, f"no component {comp!r} (components: {', '.join(sorted(by_name))})"))
            continue
        if comp not in packages:  # None: its problems are reported (missing, outside) or will be
            packages[comp] = check_fmu(by_name[comp].fmu)[0] if comp in usable else None
        package = packages[comp]
        if package is None:
            continue
        variable = package.variables.get(var)
        if variable is None and var not in package.arrays:
            names = list(package.variables)
            hint = f"its variables: {', '.join(names)}" if len(names) <= 12 else "`atvsim info` lists them"
            unknown.append((key, f"component {comp!r} has no variable {var!r} ({hint})"))
            continue
        try:
            parsed = _parse_value(kind, text)  # refuses NaN and INF as inline values are
        except ValueError as err:
            bad.append((key, str(err)))
            continue
        into = params if var in params[comp] else start if var in start[comp] else None
        if variable is not None:
            if not _value_fits(variable, parsed):
                bad.append((key, f"{text!r} does not fit the variable's type {variable.type}"))
                continue
            if into is None:
                into = params if variable.causality in ("parameter", "structuralParameter") else start
            if into is start and not _start_settable(variable):
                settable = "settable are parameters, inputs and variables with initial exact or approx"
                bad.append(
                    (key, f"{var!r} has causality {variable.causality!r} and cannot be set; {settable}")
                )
                continue
        into = into if into is not None else params
        into[comp][var] = parsed
    for found in (unknown, bad):
        for key, what in found[:MAX_LISTED]:
            p.add(key, what)
    if len(unknown) > MAX_LISTED:
        p.add(
            where, f"and {len(unknown) - MAX_LISTED} more unknown names (of {len(entries)} system parameters)"
        )
    if len(bad) > MAX_LISTED:
        p.add(where, f"and {len(bad) - MAX_LISTED} more bad values (of {len(entries)} system parameters)")
    return [replace(c, parameters=params[c.name], start=start[c.name]) for c in components]


#: a URI scheme (``file:``, ``http:``) or a drive letter (``C:``) at the start of a source
_SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*:")


def _inside(base: Path, source: str, archive: bool) -> tuple[Path, str]:
    """``source``, an SSD file reference, as a path inside ``base`` (the unpacked archive,
    or an ``.ssd``'s folder), and ``""``; or, when it would lead out of ``base``, why not,
    and what would be valid. An absolute path, a URI with a scheme, a ``..`` that climbs
    out and a symlink that points out are refused: an archive carries its own files."""
    within = "inside the SSP archive" if archive else f"inside the folder of its .ssd ({base})"
    name = PurePosixPath(source.replace("\\", "/")).name or "model.fmu"
    valid = f"give a path relative to the {'archive' if archive else 'folder'}, such as 'resources/{name}'"
    target = base / source
    if _SCHEME.match(source):
        why = "is a URI with a scheme (or a drive letter)"
    elif source.startswith(("/", "\\")):
        why = "is an absolute path"
    else:
        resolved, root = target.resolve(), base.resolve()
        if resolved.is_relative_to(root):
            return target, ""
        why = (
            "climbs out with '..'"
            if ".." in PurePosixPath(source.replace("\\", "/")).parts
            else f"resolves to {resolved}, outside it (a symlink)"
        )
    return target, f"must lie {within}: it {why}; {valid}"


def _first(*candidates: tuple[Any, str]) -> tuple[float | None, str]:
    """The first given value of ``(value, where it comes from)`` pairs, as a float."""
    for value, origin in candidates:
        if value is not None:
            return float(value), origin
    return None, ""


def _coupling_reason(scheme: CouplingScheme, given: str | None, osp: bool) -> str:
    """Why an archive without atvsim's annotation runs with ``scheme``, for the run's notes."""
    if given is not None:
        return f"{scheme} (algorithm= / --algorithm)"
    why = (
        "as libcosim's fixed-step algorithm, which the archive's OSP annotation names"
        if osp
        else "the archive names no algorithm (SSP 1.0 has no element for it); atvsim's default, "
        "and libcosim's fixed-step coupling"
    )
    return (
        f"jacobi, {why}: every connection reads the previous communication point "
        "(--algorithm gauss-seidel for the other)"
    )


def _binding_sets(b: Any, base: Path, archive: bool, path: Path, p: Problems, where: str, mapping_hint: str):
    """The parameter sets of the ``ssd:ParameterBinding`` ``b``: those of its ``.ssv``
    file (``source``, which must lie inside the archive) or its inline ones; None, with
    the problem added under ``where``, for a parameter mapping or a source outside or
    missing. ``mapping_hint`` says what to give instead of a mapping."""
    if b.find("ssd:ParameterMapping", NS) is not None:
        p.add(where, f"parameter mappings (.ssm) are not supported; {mapping_hint}")
        return None
    source = b.get("source")
    if not source:
        return list(b.iterfind("ssd:ParameterValues/ssv:ParameterSet", NS))
    ssv, outside = _inside(base, source, archive)
    if outside:
        p.add(where, f"parameter file source {source!r} {outside}")
        return None
    if not ssv.is_file():
        p.add(where, f"parameter file {source!r} is not in the SSP")
        return None
    return [_read_ssv(path, ssv)]


def _parse(path: Path, member: Path, schema: str, invalid: str):
    """The root of the XML file ``member`` of SSP ``path``, checked against ``schema``;
    ``invalid`` says what a schema error means."""
    from fmpy.ssp.ssd import validate_tree
    from lxml import etree

    try:
        root = etree.parse(str(member)).getroot()
    except etree.XMLSyntaxError as err:
        raise SystemFileError(f"{path}: {member.name} is not well-formed XML: {err}") from err
    try:
        validate_tree(root, schema)
    except Exception as err:  # FMPy raises a bare Exception listing the schema errors
        raise SystemFileError(f"{path}: {invalid}: {err}") from err
    return root


def _read_ssv(path: Path, ssv: Path):
    return _parse(
        path, ssv, "SystemStructureParameterValues.xsd", f"{ssv.name} is not a valid SSP parameter set"
    )
