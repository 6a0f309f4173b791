"""Open an FMU archive safely and describe its variables.

Call order: ``open_fmu(path, where) -> FmuPackage``. It never extracts a member whose path
would leave the extraction folder (zip-slip), and it reports *every* problem it finds in
one :class:`~cosim.errors.InvalidSystemError`.

The archive is extracted once per process and per file content into a private temporary
folder, which is removed at interpreter exit.
"""

from __future__ import annotations

import atexit
import functools
import hashlib
import itertools
import math
import os
import shutil
import sys
import tempfile
import zipfile
from dataclasses import dataclass, field, replace
from pathlib import Path, PurePosixPath
from typing import Any, Literal
from xml.etree import ElementTree

from fmpy import platform, platform_tuple
from fmpy.model_description import ModelDescription, ModelVariable, ValidationError
from fmpy.model_description import read_model_description as _fmpy_read

from .errors import InvalidSystemError, Problem
from .files import file_problem

ValueKind = Literal["real", "int", "bool", "string"]

#: FMI type name -> the kind of value the master moves for it.
TYPE_KINDS: dict[str, ValueKind] = {
    "Real": "real",
    "Float64": "real",
    "Float32": "real",
    "Integer": "int",
    "Enumeration": "int",
    **{f"{s}Int{n}": "int" for s in ("", "U") for n in (8, 16, 32, 64)},
    "Boolean": "bool",
    "String": "string",
}


@dataclass(frozen=True)
class Variable:
    """One scalar variable of an FMU, as the master needs it: a scalar variable, or one
    element of an FMI 3.0 array variable.

    ``type`` is the FMI type name (``Real``, ``Float64``, ``Integer``...), ``kind`` the
    value kind the master moves, ``unit`` the declared unit or None.

    An array element is named ``name[i]`` or ``name[i,j]`` (1-based, as Modelica and
    the scalarised FMI 2.0 names write them); it keeps the array's value reference, and
    ``index`` is its position in the array's row-major (C) order, ``size`` the array's
    number of elements. FMI 3.0 moves an array whole, so the slave reads and writes all
    ``size`` values of that reference (``cosim.slave``).
    """

    name: str
    value_reference: int
    type: str
    kind: ValueKind | None
    causality: str
    variability: str
    initial: str | None
    unit: str | None
    start: object
    minimum: float | None = None  #: the declared ``min`` (None: unbounded)
    maximum: float | None = None  #: the declared ``max``
    index: int = -1  #: row-major position in its array; -1 for a scalar
    size: int = 1  #: number of elements of its array; 1 for a scalar
    array: str | None = None  #: the array variable's name, for an element

    @property
    def is_element(self) -> bool:
        return self.index >= 0

    @staticmethod
    def from_fmpy(v: ModelVariable, md: ModelDescription) -> Variable:
        unit = v.unit
        if unit is None and v.declaredType is not None:
            unit = getattr(v.declaredType, "unit", None)
        default_var = "continuous" if v.type in ("Real", "Float64", "Float32") else "discrete"
        return Variable(
            name=v.name,
            value_reference=v.valueReference,
            type=v.type,
            kind=TYPE_KINDS.get(v.type),
            causality=v.causality or "local",
            variability=v.variability or default_var,
            initial=v.initial,
            unit=unit,
            start=v.start,
            minimum=_bound(v.min, v.declaredType, "min"),
            maximum=_bound(v.max, v.declaredType, "max"),
        )

    def elements(self, shape: tuple[int, ...]) -> list[Variable]:
        """The scalar elements of this array variable of ``shape``, in row-major order,
        each with its own start value (FMI 3.0 writes an array's start values
        space-separated, row-major)."""
        size = math.prod(shape)
        starts = str(self.start).split() if self.start is not None else []
        if len(starts) == 1 and size > 1:  # one start value for all elements
            starts = starts * size
        return [
            replace(
                self,
                name=name,
                start=starts[k] if k < len(starts) else None,
                index=k,
                size=size,
                array=self.name,
            )
            for k, name in enumerate(element_names(self.name, shape))
        ]


def _bound(value: object, declared: object, which: str) -> float | None:
    """A declared min or max as a number (the variable's own, else its type's)."""
    if value is None and declared is not None:
        value = getattr(declared, which, None)
    try:
        return None if value is None else float(value)
    except (TypeError, ValueError):
        return None


def element_names(name: str, shape: tuple[int, ...]) -> list[str]:
    """``name[1]``, ``name[2]``... or ``name[1,1]``, ``name[1,2]``...: the elements of an
    array of ``shape`` in row-major order, indices 1-based."""
    return [f"{name}[{','.join(str(i + 1) for i in idx)}]" for idx in itertools.product(*map(range, shape))]


@dataclass
class FmuPackage:
    """An extracted, validated FMU.

    Attributes:
        path: the archive.
        unzip_dir: the folder it was extracted into.
        model_description: FMPy's parsed model description.
        variables: name -> :class:`Variable`.
        feedthrough: output name -> names of the inputs it depends on directly
            (all inputs where the FMU does not declare its dependencies).
        sha256: the archive's SHA-256 (hex), which its extraction is cached by.
        arrays: array variable name -> its shape (at the start values of the
            structural parameters its dimensions refer to); its elements are in
            ``variables`` as ``name[i]``.
        structural: names of the structural parameters array dimensions refer to.
    """

    path: Path
    unzip_dir: Path
    model_description: ModelDescription
    variables: dict[str, Variable]
    feedthrough: dict[str, frozenset[str]] = field(default_factory=dict)
    sha256: str = ""
    arrays: dict[str, tuple[int, ...]] = field(default_factory=dict)
    structural: frozenset[str] = frozenset()

    @property
    def fmi_major(self) -> int:
        return int(self.model_description.fmiVersion.split(".")[0])

    @property
    def model_exchange(self) -> bool:
        """True for a model-exchange-only FMU (run through :class:`cosim.me.MESlave`)."""
        return self.model_description.coSimulation is None

    @property
    def interface(self) -> Any:
        """The CoSimulation element, or ModelExchange for a model-exchange-only FMU."""
        md = self.model_description
        return md.coSimulation if md.coSimulation is not None else md.modelExchange

    @property
    def model_identifier(self) -> str:
        return self.interface.modelIdentifier

    def inputs(self) -> list[Variable]:
        return [v for v in self.variables.values() if v.causality == "input"]

    def outputs(self) -> list[Variable]:
        return [v for v in self.variables.values() if v.causality == "output"]

    def scalar_values(self, values: dict[str, Any]) -> dict[str, Any]:
        """``values`` with every whole-array entry (``A = [[1, 0], [0, 1]]`` or a flat
        list in row-major order) replaced by one entry per element (``A[1,1]``...).

        Raises ValueError naming the array and its shape when the value does not fit.
        """
        out: dict[str, Any] = {}
        for name, value in values.items():
            if name not in self.arrays:
                out[name] = value
                continue
            shape = self.arrays[name]
            flat = _flatten(value)
            if flat is None or len(flat) != math.prod(shape):
                raise ValueError(
                    f"'{name}' is an array of shape {shape}: give {math.prod(shape)} values, "
                    f"as a nested or a flat list in row-major order, not {value!r}"
                )
            out.update(zip(element_names(name, shape), flat, strict=True))
        return out


def _flatten(value: Any) -> list | None:
    if not isinstance(value, list | tuple):
        return None
    flat: list = []
    for item in value:
        if isinstance(item, list | tuple):
            inner = _flatten(item)
            if inner is None:
                return None
            flat.extend(inner)
        else:
            flat.append(item)
    return flat


_EXTRACTED: dict[str, Path] = {}
_TMP_ROOT: Path | None = None


def _tmp_root() -> Path:
    """This process's extraction folder, ``$TMPDIR/atvsim_fmus_<pid>_*``, removed at exit.
    A process killed before its exit (SIGKILL) cannot remove its own: the next one removes
    those of processes that are gone."""
    global _TMP_ROOT
    if _TMP_ROOT is None:
        _remove_orphans(Path(tempfile.gettempdir()))
        _TMP_ROOT = Path(tempfile.mkdtemp(prefix=f"atvsim_fmus_{os.getpid()}_"))
        atexit.register(shutil.rmtree, _TMP_ROOT, True)
    return _TMP_ROOT


def _remove_orphans(tmp: Path) -> None:
    """Remove the extraction folders of atvsim processes that no longer run."""
    for folder in tmp.glob("atvsim_fmus_*_*"):
        pid = folder.name.split("_")[2]
        if not pid.isdigit() or int(pid) == os.getpid():
            continue
        try:
            os.kill(int(pid), 0)
        except ProcessLookupError:
            shutil.rmtree(folder, ignore_errors=True)
        except PermissionError:  # another user's process: alive, and not ours to clean
            continue


def unsafe_members(names: list[str]) -> list[str]:
    """Return the archive member names that would escape the extraction folder."""
    bad = []
    for name in names:
        p = PurePosixPath(name.replace("\\", "/"))
        if p.is_absolute() or ".." in p.parts or (p.parts and ":" in p.parts[0]):
            bad.append(name)
    return bad


@dataclass(frozen=True)
class ArchiveLimits:
    """What an FMU or SSP archive may unpack to, checked on its declared sizes before
    anything is extracted (zip bombs). Each limit can be set in the environment.

    Attributes:
        max_unpacked: total uncompressed bytes (``ATVSIM_MAX_UNPACKED``, default 2 GiB;
            a number of bytes, or with a suffix ``K``, ``M``, ``G``).
        max_ratio: uncompressed / compressed size of a member larger than 1 MiB
            (``ATVSIM_MAX_RATIO``, default 1000; an FMU's XML compresses about 20:1).
        max_members: number of members (``ATVSIM_MAX_MEMBERS``, default 100000).
    """

    max_unpacked: int = 2 << 30
    max_ratio: float = 1000.0
    max_members: int = 100_000

    @staticmethod
    def from_environment() -> ArchiveLimits:
        """The limits, with any set in the environment (a bad value is an error naming it)."""

        d = ArchiveLimits()

        def read(name: str, default: float, sizes: bool) -> float:
            text = os.environ.get(name, "").strip()
            if not text:
                return default
            scale = {"K": 1 << 10, "M": 1 << 20, "G": 1 << 30}.get(text[-1].upper(), 1) if sizes else 1
            try:
                value = float(text[:-1] if scale != 1 else text) * scale
            except ValueError:
                value = -1.0
            if not value > 0:
                raise ValueError(
                    f"${name} = {text!r} is not a positive number" + (" (suffix K, M or G)" if sizes else "")
                )
            return value

        return ArchiveLimits(
            int(read("ATVSIM_MAX_UNPACKED", d.max_unpacked, True)),
            read("ATVSIM_MAX_RATIO", d.max_ratio, False),
            int(read("ATVSIM_MAX_MEMBERS", d.max_members, False)),
        )


def archive_file_limit() -> int:
    """The largest archive file (an FMU, an SSP) read: the unpacked limit (an archive holds
    no more than it unpacks to); the default when ``ATVSIM_MAX_UNPACKED`` is malformed
    (the extraction then says so)."""
    try:
        return ArchiveLimits.from_environment().max_unpacked
    except ValueError:
        return ArchiveLimits().max_unpacked


def _size(n: float) -> str:
    for unit, scale in (("GiB", 1 << 30), ("MiB", 1 << 20), ("KiB", 1 << 10)):
        if n >= scale:
            return f"{n / scale:.1f} {unit}"
    return f"{int(n)} B"


def archive_problem(z: zipfile.ZipFile, path: Path, limits: ArchiveLimits) -> str | None:
    """Why the archive ``z`` must not be extracted under ``limits``, or None."""
    infos = z.infolist()
    if len(infos) > limits.max_members:
        return (
            f"'{path}' has {len(infos)} members, more than the limit of {limits.max_members} "
            "(ATVSIM_MAX_MEMBERS); nothing was extracted"
        )
    total = sum(i.file_size for i in infos)
    if total > limits.max_unpacked:
        return (
            f"'{path}' would unpack to {_size(total)}, more than the limit of {_size(limits.max_unpacked)} "
            "(ATVSIM_MAX_UNPACKED); nothing was extracted"
        )
    for i in infos:
        if i.file_size > (1 << 20) and i.file_size > limits.max_ratio * max(i.compress_size, 1):
            return (
                f"'{path}': member '{i.filename}' unpacks {_size(i.compress_size)} into "
                f"{_size(i.file_size)}, a ratio past the limit of {limits.max_ratio:g} "
                "(ATVSIM_MAX_RATIO): a zip bomb? Nothing was extracted"
            )
    return None


def extract_archive(path: Path, target: Path, limits: ArchiveLimits | None = None) -> str | None:
    """Extract the zip archive ``path`` (an FMU, an SSP) into ``target``, after checking
    every member: none may escape ``target`` (zip slip), the archive must stay within
    ``limits`` (default :meth:`ArchiveLimits.from_environment`: zip bombs), and each member
    must pass its CRC.

    Returns None when extracted, else why not; then nothing was extracted.
    """
    try:
        limits = limits or ArchiveLimits.from_environment()
    except ValueError as err:
        return str(err)
    try:
        with zipfile.ZipFile(path) as z:
            bad = unsafe_members(z.namelist())
            if bad:
                shown = ", ".join(repr(b) for b in bad[:5])
                return (
                    f"'{path}' has members whose paths escape the extraction folder ({shown}); "
                    "nothing was extracted"
                )
            why = archive_problem(z, path, limits)
            if why is not None:
                return why
            broken = z.testzip()
            if broken is not None:
                return f"'{path}' is corrupt: member '{broken}' fails its CRC check"
            z.extractall(target)
    except (zipfile.BadZipFile, OSError, EOFError) as err:
        return f"'{path}' is a damaged or truncated zip archive: {err}"
    return None


def _extract(path: Path, where: str) -> tuple[Path | None, str, list[Problem]]:
    """Extract ``path`` once per content hash; return the folder, the hash and any problems."""
    limit = archive_file_limit()
    if not path.is_file() or path.stat().st_size > limit:
        what = (
            "is a folder, not an FMU file (an FMU is a .fmu zip archive)"
            if path.is_dir()
            else "does not exist (expected a .fmu file)"
            if not path.exists()
            else file_problem(path, "FMU", limit) or "is not a regular file"
        )
        return None, "", [Problem(where, f"FMU file '{path}' {what}")]
    if not zipfile.is_zipfile(path):
        return None, "", [Problem(where, f"'{path}' is not a zip archive: an FMU is a zip file")]
    sha = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            sha.update(chunk)
    digest = sha.hexdigest()
    if digest in _EXTRACTED:
        return _EXTRACTED[digest], digest, []
    target = _tmp_root() / digest[:16]
    why = extract_archive(path, target)
    if why is not None:
        return None, digest, [Problem(where, why)]
    _EXTRACTED[digest] = target
    return target, digest, []


#: ELF ``e_machine`` -> the machine's name (as ``uname -m`` gives it)
ELF_MACHINES = {3: "i386", 8: "mips", 20: "ppc", 21: "ppc64", 22: "s390x", 40: "arm", 62: "x86_64",
                183: "aarch64", 243: "riscv64", 258: "loongarch64"}  # fmt: skip


def elf_machine(header: bytes) -> tuple[int, int] | None:
    """``(EI_CLASS, e_machine)`` of an ELF file's first 20 bytes (class 1: 32-bit, 2:
    64-bit), or None if they are not an ELF header."""
    if len(header) < 20 or header[:4] != b"\x7fELF":
        return None
    return header[4], int.from_bytes(header[18:20], "big" if header[5] == 2 else "little")


def _machine_name(machine: tuple[int, int]) -> str:
    cls, number = machine
    return f"{ELF_MACHINES.get(number, f'ELF machine {number}')}{' (32-bit)' if cls == 1 else ''}"


@functools.cache
def _host_machine() -> tuple[int, int] | None:
    """This process's ``(EI_CLASS, e_machine)``, read from the interpreter's own ELF header
    (None off Linux, or if it cannot be read): the machine a shared library must be for."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        with open(sys.executable, "rb") as f:
            return elf_machine(f.read(20))
    except OSError:
        return None


def _built_for(header: bytes) -> str:
    """The machine, or the system, a shared library's first 20 bytes say it is for."""
    found = elf_machine(header)
    if found is not None:
        return _machine_name(found)
    if header[:2] == b"MZ":
        return "Windows (a PE file, not ELF)"
    if header[:4] in (b"\xcf\xfa\xed\xfe", b"\xce\xfa\xed\xfe", b"\xca\xfe\xba\xbe"):
        return "macOS (a Mach-O file, not ELF)"
    return "no machine (not an ELF shared library)"


def _binary_problem(md: ModelDescription, unzip_dir: Path, where: str, path: Path) -> Problem | None:
    """Why the FMU cannot be loaded on this platform, or None: no binary in the folder this
    platform needs (FMI 2.0: ``linux64``, FMI 3.0: ``x86_64-linux``), or one built for
    another machine (on Linux, its ELF header's ``e_machine``, which ``dlopen`` would
    refuse with "cannot open shared object file: No such file or directory")."""
    ident = (md.coSimulation or md.modelExchange).modelIdentifier
    sharedlib = {"linux": ".so", "darwin": ".dylib", "win32": ".dll"}
    suffix = next((s for key, s in sharedlib.items() if platform.startswith(key[:3])), ".so")
    folder = platform if md.fmiVersion.startswith("2") else platform_tuple
    binaries = unzip_dir / "binaries"
    binary = binaries / folder / f"{ident}{suffix}"
    has = (
        sorted(d.name for d in binaries.iterdir() if d.is_dir() and any(d.iterdir()))
        if binaries.is_dir()
        else []
    )
    host, header = _host_machine(), b""
    if binary.is_file():
        if host is None:
            return None
        with open(binary, "rb") as f:
            header = f.read(20)
        if elf_machine(header) == host:
            return None
        problem = (
            f"binaries/{folder}/{ident}{suffix} is built for {_built_for(header)}, not for this "
            f"machine ({_machine_name(host)})"
        )
    else:
        needed = f"'binaries/{folder}/{ident}{suffix}'"
        problem = f"no binary for this platform ({platform}, {platform_tuple}): expected {needed}"
    listed = ", ".join(f"{d} ({_built_for(header)})" if d == folder and header else d for d in has)
    if (unzip_dir / "sources").is_dir():
        listed = f"{listed or 'none'} (and C sources, which atvsim does not compile)"
    return Problem(
        where,
        f"the FMU '{path.name}' cannot run here: {problem}; it has binaries for: {listed or 'none'}. "
        f"Use an FMU exported for {platform_tuple} (FMI 2.0: '{platform}')",
    )


def _feedthrough(md: ModelDescription, arrays: dict[str, tuple[int, ...]]) -> dict[str, frozenset[str]]:
    """Output -> the inputs it depends on directly, by scalar name: an array output or
    input stands for all its elements (FMI 3.0 declares dependencies per variable)."""

    def scalars(name: str) -> list[str]:
        return element_names(name, arrays[name]) if name in arrays else [name]

    inputs = frozenset(s for v in md.modelVariables if v.causality == "input" for s in scalars(v.name))
    result = {}
    for unknown in md.outputs:
        deps = unknown.dependencies
        ins = inputs if deps is None else frozenset(s for d in deps for s in scalars(d.name) if s in inputs)
        for name in scalars(unknown.variable.name):
            result[name] = ins
    for v in md.modelVariables:  # outputs missing from ModelStructure: assume all inputs
        if v.causality == "output":
            for name in scalars(v.name):
                result.setdefault(name, inputs)
    return result


def check_fmu(path: Path | str, where: str | None = None) -> tuple[FmuPackage | None, list[Problem]]:
    """Open and check ``path``; return the package (None if unusable) and all problems."""
    path = Path(path)
    where = where or str(path)
    unzip_dir, digest, problems = _extract(path, where)
    if unzip_dir is None:
        return None, problems
    xml_path = unzip_dir / "modelDescription.xml"
    if not xml_path.is_file():
        return None, [Problem(where, "the archive has no modelDescription.xml at its root")]
    try:
        root = ElementTree.parse(xml_path).getroot()
    except ElementTree.ParseError as err:
        return None, [Problem(where, f"modelDescription.xml is not well-formed XML: {err}")]
    version = root.get("fmiVersion")
    if version not in ("2.0", "3.0"):
        return None, [Problem(where, f"FMI version {version!r} is not supported (valid: '2.0', '3.0')")]
    if root.find("CoSimulation") is None and root.find("ModelExchange") is None:
        kinds = [el.tag for el in root if el.tag == "ScheduledExecution"]
        return None, [
            Problem(
                where,
                "the FMU has neither a co-simulation nor a model-exchange interface"
                f"{' (only ' + ', '.join(kinds) + ')' if kinds else ''}",
            )
        ]
    try:
        md = _fmpy_read(str(unzip_dir), validate=True)
    except ValidationError as err:
        return None, [Problem(where, f"invalid modelDescription.xml: {p}") for p in err.problems]
    except Exception as err:  # lxml schema errors and FMPy's own checks
        return None, [Problem(where, f"invalid modelDescription.xml: {err}")]
    binary = _binary_problem(md, unzip_dir, where, path)
    if binary is not None:
        return None, [binary]
    clocks = [v.name for v in md.modelVariables if v.type == "Clock" and v.causality == "input"]
    if clocks:
        return None, [
            Problem(
                where,
                f"input clocks ({', '.join(clocks[:5])}) must be ticked by the importer in event "
                "mode, which atvsim's master does not drive; FMUs without input clocks run "
                "(arrays, all FMI 3.0 number types, Boolean and String included)",
            )
        ]
    variables: dict[str, Variable] = {}
    arrays: dict[str, tuple[int, ...]] = {}
    structural: set[str] = set()
    for v in md.modelVariables:
        var = Variable.from_fmpy(v, md)
        if not v.dimensions:
            variables[var.name] = var
            continue
        arrays[var.name] = tuple(v.shape)
        structural.update(d.variable.name for d in v.dimensions if d.variable is not None)
        variables.update((e.name, e) for e in var.elements(arrays[var.name]))
    package = FmuPackage(
        path, unzip_dir, md, variables, _feedthrough(md, arrays), digest, arrays, frozenset(structural)
    )
    return package, []


def open_fmu(path: Path | str, where: str | None = None) -> FmuPackage:
    """Open ``path`` or raise :class:`InvalidSystemError` listing every problem."""
    package, problems = check_fmu(path, where)
    if package is None:
        raise InvalidSystemError(problems, str(path))
    return package
