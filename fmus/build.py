"""Build pythonfmu FMUs and annotate their model descriptions.

pythonfmu writes no units and declares every output as depending on every input
(a missing ``dependencies`` attribute means "all" in FMI 2.0). A Gauss-Seidel master
needs the real dependencies to order components and to find algebraic loops, and unit
checks need the units. So an FMU script may declare two class attributes, read here at
build time and ignored at run time:

- ``atvsim_units: dict[str, str]``: variable name -> unit (e.g. ``{"v": "m/s"}``);
- ``atvsim_output_dependencies: dict[str, list[str]]``: output name -> the names of
  the inputs it depends on directly (``[]`` for none);
- ``atvsim_ranges: dict[str, tuple[float, float]]``: parameter name -> its (min, max),
  written on its Real or Integer (FMI 3.0: Float64 or Int32) type.

Call order: ``build_python_fmu(script, dest_dir) -> Path`` of the ``.fmu`` written
(atomically) into ``dest_dir``. A script whose class derives from pythonfmu3's
``Fmi3Slave`` is built with pythonfmu3 as an FMI 3.0 FMU, annotated the same way (FMI 3.0
names dependencies by value reference, not by index).
"""

from __future__ import annotations

import importlib.util
import inspect
import json
import os
import sys
import tempfile
import time
import zipfile
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any
from xml.etree import ElementTree as ET

from pythonfmu import Fmi2Slave
from pythonfmu.builder import FmuBuilder
from pythonfmu3 import Fmi3Slave
from pythonfmu3.builder import FmuBuilder as Fmu3Builder

from fmus.ctable import fill_unit_definitions
from fmus.native import C_DIR, compile_shared_library, platform_folder

#: The C layer in front of pythonfmu's binary (``build_python_fmu(..., log_shim=True)``)
SHIM_SOURCE = C_DIR / "pythonfmu_shim" / "pythonfmu_shim.c"
#: what pythonfmu's own library is renamed to, beside the shim: ``<id>`` + this
SHIM_INNER_SUFFIX = "_pythonfmu.so"

EXAMPLES_DIR = Path(__file__).parent / "examples"
#: The example FMUs used by the demo system and the test suite.
EXAMPLE_SCRIPTS = (
    "atvsim_gain.py",
    "atvsim_integrator.py",
    "atvsim_fail.py",
    "atvsim_terminator.py",
)


class FmuBuildError(RuntimeError):
    """An FMU could not be built; the message names the script and the cause."""


def _slave_class(script: Path) -> type[Fmi2Slave] | type[Fmi3Slave]:
    """Import ``script`` under a private module name and return its Fmi2Slave or
    Fmi3Slave class."""
    spec = importlib.util.spec_from_file_location(f"_atvsim_build_{script.stem}", script)
    if spec is None or spec.loader is None:
        raise FmuBuildError(f"{script}: not an importable Python file")
    module = importlib.util.module_from_spec(spec)
    sys.path.insert(0, str(script.parent))
    try:
        spec.loader.exec_module(module)
    except Exception as err:
        raise FmuBuildError(f"{script}: importing it failed: {err}") from err
    finally:
        sys.path.remove(str(script.parent))
    for obj in vars(module).values():
        if (
            inspect.isclass(obj)
            and issubclass(obj, Fmi2Slave | Fmi3Slave)
            and obj not in (Fmi2Slave, Fmi3Slave)
        ):
            return obj
    raise FmuBuildError(f"{script}: no subclass of pythonfmu.Fmi2Slave or pythonfmu3.Fmi3Slave found")


def annotate_model_description(
    xml_text: bytes,
    units: Mapping[str, str],
    dependencies: Mapping[str, Sequence[str]],
    ranges: Mapping[str, tuple[float, float]] | None = None,
) -> bytes:
    """Return ``xml_text`` with units (and their BaseUnit and DisplayUnit definitions),
    output dependencies and parameter ranges (min, max) added; FMI 2.0 or 3.0, as the
    text declares."""
    ranges = ranges or {}
    root = ET.fromstring(xml_text)
    fmi3 = root.get("fmiVersion", "").startswith("3")
    variables = root.find("ModelVariables")
    if variables is None:
        raise FmuBuildError("modelDescription.xml has no ModelVariables")
    svs = list(variables)
    index = {sv.get("name"): i + 1 for i, sv in enumerate(svs)}
    unknown = sorted((set(units) | set(dependencies) | set(ranges)) - set(index))
    if unknown:
        raise FmuBuildError(f"annotations name unknown variables: {', '.join(unknown)}")
    for name, unit in units.items():
        sv = svs[index[name] - 1]
        typ = sv if fmi3 else sv.find("Real")
        if typ is None or typ.tag not in ("Real", "Float64"):
            raise FmuBuildError(f"variable '{name}' has a unit but is not Real")
        typ.set("unit", unit)
    for name, (lo, hi) in ranges.items():
        sv = svs[index[name] - 1]
        typ = sv if fmi3 else next(iter(sv), None)
        if typ is None or typ.tag not in ("Real", "Float64", "Integer", "Int32"):
            raise FmuBuildError(f"variable '{name}' has a range but is neither Real nor Integer")
        integer = typ.tag in ("Integer", "Int32")
        for key, bound in (("min", lo), ("max", hi)):
            typ.set(key, str(int(bound)) if integer else repr(float(bound)))
    if units:
        unit_defs = ET.Element("UnitDefinitions")
        try:  # each unit with its SI base units and display units (deg for rad), as ctable's FMUs
            fill_unit_definitions(
                unit_defs, sorted(set(units.values())), root.get("modelName", "FMU"), ET.SubElement
            )
        except ValueError as err:
            raise FmuBuildError(str(err)) from err
        for old in root.findall("UnitDefinitions"):
            root.remove(old)
        pos = list(root).index(root.find("CoSimulation")) + 1
        root.insert(pos, unit_defs)
    if fmi3:  # <Output valueReference=...>; dependencies are value references
        vrs = {sv.get("name"): sv.get("valueReference") for sv in svs}
        names = {vr: name for name, vr in vrs.items()}
        outputs = [(el, names.get(el.get("valueReference"))) for el in root.iterfind("ModelStructure/Output")]
        ref = vrs
    else:  # <Outputs><Unknown index=...>; dependencies are indices
        outputs = [
            (el, svs[int(el.get("index")) - 1].get("name"))
            for el in root.iterfind("ModelStructure/Outputs/Unknown")
        ]
        ref = {name: str(i) for name, i in index.items()}
    for element, name in outputs:
        if name in dependencies:
            deps = [ref[d] for d in dependencies[name]]
            element.set("dependencies", " ".join(deps))
            element.set("dependenciesKind", " ".join("dependent" for _ in deps))
    if not fmi3:
        _add_initial_unknowns(root, svs)
    return ET.tostring(root, encoding="utf-8", xml_declaration=True)


def _add_initial_unknowns(root: ET.Element, svs: list[ET.Element]) -> None:
    """List the outputs computed at initialisation (FMI 2.0 section 2.2.8)."""
    structure = root.find("ModelStructure")
    if structure is None or structure.find("InitialUnknowns") is not None:
        return
    outputs = [
        i + 1
        for i, sv in enumerate(svs)
        if sv.get("causality") == "output" and sv.get("initial", "calculated") == "calculated"
    ]
    if outputs:
        initial = ET.Element("InitialUnknowns")
        for i in outputs:
            ET.SubElement(initial, "Unknown", index=str(i))
        pos = 1 if structure.find("Outputs") is not None else 0
        structure.insert(pos, initial)


def _rewrite_zip(src: Path, dest: Path, replacements: Mapping[str, bytes]) -> None:
    """Copy the zip ``src`` to ``dest`` atomically, replacing some members (and adding
    those of ``replacements`` it does not have)."""
    fd, tmp = tempfile.mkstemp(dir=dest.parent, prefix=f".{dest.name}.", suffix=".tmp")
    os.close(fd)
    try:
        with zipfile.ZipFile(src) as zin, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zout:
            for info in zin.infolist():
                data = replacements.get(info.filename)
                zout.writestr(info, zin.read(info) if data is None else data)
            for name in sorted(set(replacements) - set(zin.namelist())):
                info = zipfile.ZipInfo(name, date_time=time.localtime()[:6])
                info.compress_type = zipfile.ZIP_DEFLATED
                info.external_attr = 0o100644 << 16  # a regular file, rw-r--r--
                zout.writestr(info, replacements[name])
        os.replace(tmp, dest)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _start_text(value: Any, kind: str) -> str:
    if kind == "Boolean":
        return "true" if value else "false"
    if kind in ("Integer", "Int32"):
        return str(int(value))
    if kind == "String":
        return str(value)
    return repr(float(value))


def set_python_fmu_starts(fmu: Path | str, starts: Mapping[str, Any]) -> None:
    """Make ``starts`` (variable name -> value) the start values of the pythonfmu FMU
    ``fmu``, in place: its ``modelDescription.xml`` says them and its slave applies them at
    instantiation from ``resources/atvsim_defaults.json``
    (``plant_exudyn.interface.read_defaults``). What an SSP export does to a component's
    FMU, so that a master that sets no parameter (FMPy's ``simulate_ssp`` called plainly)
    runs the component's parameters. Raises ValueError naming a variable the FMU has not,
    or one without a start value (an output)."""
    from plant_exudyn.interface import DEFAULTS_RESOURCE

    fmu = Path(fmu)
    with zipfile.ZipFile(fmu) as archive:
        root = ET.fromstring(archive.read("modelDescription.xml"))
    fmi3 = root.get("fmiVersion", "").startswith("3")
    found: dict[str, ET.Element] = {}
    kinds: dict[str, str] = {}
    for var in root.iter("ScalarVariable" if not fmi3 else "*"):
        name = var.get("name")
        if name not in starts or (fmi3 and var.get("valueReference") is None):
            continue
        element = var if fmi3 else next(iter(var), None)
        if element is None:
            continue
        found[name], kinds[name] = element, element.tag
    for name, value in starts.items():
        if name not in found:
            raise ValueError(f"{fmu.name}: no variable {name!r}")
        if "start" not in found[name].attrib:
            raise ValueError(f"{fmu.name}: {name} has no start value to set (is it an output?)")
        found[name].set("start", _start_text(value, kinds[name]))
    text = ET.tostring(root, encoding="UTF-8", xml_declaration=True)
    values = {n: (bool(v) if kinds[n] == "Boolean" else v) for n, v in starts.items()}
    defaults = json.dumps(values, indent=1).encode()
    _rewrite_zip(fmu, fmu, {"modelDescription.xml": text, f"resources/{DEFAULTS_RESOURCE}": defaults})


def build_python_fmu(
    script: Path | str,
    dest_dir: Path | str,
    project_files: Iterable[Path] = (),
    handle_state: bool = False,
    log_shim: bool = False,
) -> Path:
    """Build the pythonfmu FMU of ``script`` into ``dest_dir`` and return its path.

    Args:
        script: the Python file holding one ``pythonfmu.Fmi2Slave`` subclass. Its file
            name becomes the module name inside the FMU: keep it unique to the FMU
            (pythonfmu issue #228).
        dest_dir: the folder to write ``<modelIdentifier>.fmu`` into (created).
        project_files: further files the script needs at run time.
        handle_state: declare ``canGetAndSetFMUstate``.
        log_shim: (FMI 2.0) put the C layer ``fmus/c/pythonfmu_shim`` in front of
            pythonfmu's binary for this host (:func:`add_log_shim`), so that the FMU's
            warnings and errors reach the master's logger with debug logging off. Needs
            the C compiler (``fmus.native``).
    """
    script, dest_dir = Path(script).resolve(), Path(dest_dir)
    dest_dir.mkdir(parents=True, exist_ok=True)
    cls = _slave_class(script)
    units = getattr(cls, "atvsim_units", {})
    dependencies = getattr(cls, "atvsim_output_dependencies", {})
    ranges = getattr(cls, "atvsim_ranges", {})
    fmi3 = issubclass(cls, Fmi3Slave)
    builder = Fmu3Builder if fmi3 else FmuBuilder
    options = {("canGetAndSetFMUState" if fmi3 else "canGetAndSetFMUstate"): True} if handle_state else {}
    if fmi3:  # pythonfmu3's default is false; the slaves take any step, as pythonfmu's do
        options["canHandleVariableCommunicationStepSize"] = True
    with tempfile.TemporaryDirectory(prefix="atvsim_fmu_") as tmp:
        try:
            built = builder.build_FMU(script, dest=tmp, project_files=set(project_files), **options)
        except Exception as err:
            raise FmuBuildError(f"{script}: pythonfmu build failed: {err}") from err
        built = Path(built)
        with zipfile.ZipFile(built) as z:
            xml_text = z.read("modelDescription.xml")
        annotated = annotate_model_description(xml_text, units, dependencies, ranges)
        replacements = {"modelDescription.xml": annotated}
        if log_shim:
            if fmi3:
                raise FmuBuildError(f"{script}: the log shim is for FMI 2.0 (pythonfmu) FMUs")
            replacements |= add_log_shim(built, Path(tmp))
        dest = dest_dir / built.name
        _rewrite_zip(built, dest, replacements)
    return dest


def add_log_shim(fmu: Path, work_dir: Path) -> dict[str, bytes]:
    """The members that put the log shim in front of the pythonfmu FMU ``fmu``'s binary for
    this host (``binaries/linux64``): the shim, compiled into ``work_dir``, as
    ``<id>.so``, and pythonfmu's library as ``<id>_pythonfmu.so`` beside it, which the
    shim loads (``fmus/c/pythonfmu_shim/pythonfmu_shim.c``). The other platforms'
    binaries pythonfmu ships stay as they are, without the shim."""
    folder = f"binaries/{platform_folder('2.0')}"
    with zipfile.ZipFile(fmu) as archive:
        cs = ET.fromstring(archive.read("modelDescription.xml")).find("CoSimulation")
        if cs is None or not cs.get("modelIdentifier"):
            raise FmuBuildError(f"{fmu.name}: no co-simulation model identifier")
        identifier = cs.get("modelIdentifier")
        try:
            pythonfmu_binary = archive.read(f"{folder}/{identifier}.so")
        except KeyError:
            raise FmuBuildError(f"{fmu.name}: pythonfmu wrote no {folder}/{identifier}.so") from None
    shim = compile_shared_library(
        [SHIM_SOURCE],
        work_dir / f"{identifier}.so",
        extra_cflags=["-std=c99", "-Wall", "-Wextra", "-fvisibility=hidden"],
    )
    return {
        f"{folder}/{identifier}.so": shim.read_bytes(),
        f"{folder}/{identifier}{SHIM_INNER_SUFFIX}": pythonfmu_binary,
    }


def build_examples(dest_dir: Path | str) -> list[Path]:
    """Build every example FMU (``fmus/examples``) into ``dest_dir``."""
    return [build_python_fmu(EXAMPLES_DIR / name, dest_dir) for name in EXAMPLE_SCRIPTS]
