"""Build FMUs from C sources with the system C compiler.

The FMI headers are the ones shipped inside the installed FMPy package
(``<fmpy>/c-code``); nothing is vendored.

Call order of :func:`build_c_fmu` (each step is a public function too)::

    read_model_description_text()   XML text from a path or a string, checked
    compile_shared_library()        cc -shared -fPIC -O2 ... -> <id>.so (temp dir)
    build_description_xml()         sources/buildDescription.xml
    package_fmu()                   zip -> dest/<id>.fmu, atomically

Example::

    from fmus.native import build_bench_block
    fmu = build_bench_block(Path("build/fmus"))   # -> build/fmus/atvsim_bench_block.fmu

The compiler is ``cc``, or the command in the environment variable ``CC``
(which may carry arguments, e.g. ``CC="ccache gcc"``).
"""

from __future__ import annotations

import functools
import os
import shlex
import subprocess
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from collections.abc import Iterable, Sequence
from pathlib import Path
from xml.sax.saxutils import quoteattr

__all__ = [
    "C_DIR",
    "NativeBuildError",
    "build_bench_block",
    "build_c_fmu",
    "build_description_xml",
    "compile_shared_library",
    "fmi_include_dir",
    "package_fmu",
    "platform_folder",
    "read_model_description_text",
]

#: Folder of the C FMU sources in this package (``fmus/c``).
C_DIR = Path(__file__).resolve().parent / "c"

_PLATFORM_FOLDERS = {"2.0": "linux64", "3.0": "x86_64-linux"}


class NativeBuildError(RuntimeError):
    """A C FMU could not be built; ``stderr`` holds the compiler's error output."""

    def __init__(self, message: str, stderr: str = "") -> None:
        super().__init__(f"{message}\n{stderr}".rstrip())
        self.stderr = stderr


def fmi_include_dir() -> Path:
    """Folder with the FMI 1/2/3 C headers shipped inside the installed FMPy."""
    import fmpy

    path = Path(fmpy.__file__).resolve().parent / "c-code"
    if not (path / "fmi2Functions.h").is_file():
        raise NativeBuildError(f"FMI headers not found in the FMPy package ({path})")
    return path


def platform_folder(fmi_version: str) -> str:
    """Binary folder name inside an FMU for Linux x86-64: ``linux64`` (FMI 2) or
    ``x86_64-linux`` (FMI 3)."""
    try:
        return _PLATFORM_FOLDERS[fmi_version]
    except KeyError:
        raise ValueError(f"unsupported FMI version {fmi_version!r}; use '2.0' or '3.0'") from None


def compiler_command() -> list[str]:
    """The C compiler command: ``$CC`` split like a shell would, else ``cc`` (as
    ``cosim.kernel.compiler_command``)."""
    return shlex.split(os.environ.get("CC", "").strip() or "cc")


@functools.lru_cache(maxsize=8)
def compiler_identity(command: tuple[str, ...]) -> str:
    """The compiler command and its ``--version`` banner: what a build cache must key on
    besides the sources (another compiler or other flags make another binary)."""
    try:
        banner = subprocess.run([*command, "--version"], capture_output=True, text=True, timeout=30).stdout
    except (OSError, subprocess.SubprocessError):
        banner = "(no --version)"
    return " ".join(command) + "\n" + banner.strip()


def compile_shared_library(
    sources: Sequence[Path],
    output: Path,
    include_dirs: Iterable[Path] = (),
    extra_cflags: Iterable[str] = (),
) -> Path:
    """Compile and link C ``sources`` into the shared library ``output``.

    Flags: ``-shared -fPIC -O2``, the FMPy FMI headers and ``include_dirs`` on
    the include path, then ``extra_cflags``; links ``-lm``.  Raises
    :class:`NativeBuildError` with the compiler's stderr if it fails.
    """
    cmd = [
        *compiler_command(),
        "-shared",
        "-fPIC",
        "-O2",
        f"-I{fmi_include_dir()}",
        *(f"-I{Path(d)}" for d in include_dirs),
        *extra_cflags,
        *(str(s) for s in sources),
        "-o",
        str(output),
        "-lm",
    ]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    except FileNotFoundError as exc:
        raise NativeBuildError(f"C compiler not found: {cmd[0]!r} (set CC)") from exc
    if proc.returncode != 0 or not output.is_file():
        raise NativeBuildError(
            f"compiling {output.name} failed (exit {proc.returncode}): {shlex.join(cmd)}",
            proc.stderr,
        )
    return output


def read_model_description_text(
    model_description: Path | str, model_identifier: str, fmi_version: str
) -> str:
    """Return modelDescription.xml as text, from a file path or from XML text.

    Checks that it is well formed, that its ``fmiVersion`` is ``fmi_version``,
    and that a CoSimulation or ModelExchange element names ``model_identifier``.
    """
    if isinstance(model_description, Path) or not model_description.lstrip().startswith("<"):
        text = Path(model_description).read_text(encoding="utf-8")
    else:
        text = model_description
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise NativeBuildError(f"modelDescription.xml is not well-formed XML: {exc}") from exc
    if root.get("fmiVersion") != fmi_version:
        raise NativeBuildError(
            f"modelDescription.xml has fmiVersion={root.get('fmiVersion')!r}, expected {fmi_version!r}"
        )
    ids = {el.get("modelIdentifier") for el in root if el.tag in ("CoSimulation", "ModelExchange")}
    if model_identifier not in ids:
        raise NativeBuildError(
            f"modelDescription.xml declares modelIdentifier {sorted(i or '' for i in ids)}, "
            f"not {model_identifier!r}"
        )
    return text


def build_description_xml(model_identifier: str, source_names: Iterable[str]) -> str:
    """``sources/buildDescription.xml`` (the FMI 3.0 format, which FMI 2.0.4 adopts)
    listing the C files to compile; headers are found in ``sources/`` itself."""
    files = "\n".join(
        f"      <SourceFile name={quoteattr(name)}/>" for name in source_names if name.endswith(".c")
    )
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        '<fmiBuildDescription fmiVersion="3.0">\n'
        f"  <BuildConfiguration modelIdentifier={quoteattr(model_identifier)}>\n"
        '    <SourceFileSet language="C99">\n'
        f"{files}\n"
        "    </SourceFileSet>\n"
        "  </BuildConfiguration>\n"
        "</fmiBuildDescription>\n"
    )


def _source_files(sources: Sequence[Path], include_dirs: Iterable[Path]) -> dict[str, Path]:
    """Files for ``sources/``: the C sources plus the headers (``*.h``) of the
    include dirs, keyed by their (flat) name in the FMU."""
    files: dict[str, Path] = {}
    headers = [h for d in include_dirs for h in sorted(Path(d).glob("*.h"))]
    for path in [*map(Path, sources), *headers]:
        if path.name in files and files[path.name].resolve() != path.resolve():
            raise NativeBuildError(f"two source files share the name {path.name!r} in sources/")
        files[path.name] = path
    return files


def package_fmu(
    dest_fmu: Path,
    model_description_xml: str,
    binary: Path,
    binary_arcname: str,
    source_files: dict[str, Path],
    build_description: str | None = None,
) -> Path:
    """Zip an FMU to ``dest_fmu`` atomically (temp file in the same folder, then
    ``os.replace``), so a reader never sees a half-written FMU."""
    dest_fmu.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{dest_fmu.name}.", suffix=".tmp", dir=dest_fmu.parent)
    os.close(fd)
    try:
        with zipfile.ZipFile(tmp_name, "w", compression=zipfile.ZIP_DEFLATED) as zf:
            zf.writestr("modelDescription.xml", model_description_xml)
            zf.write(binary, binary_arcname)
            for name, path in source_files.items():
                zf.write(path, f"sources/{name}")
            if build_description is not None:
                zf.writestr("sources/buildDescription.xml", build_description)
        os.chmod(tmp_name, 0o644)
        os.replace(tmp_name, dest_fmu)
    except BaseException:
        Path(tmp_name).unlink(missing_ok=True)
        raise
    return dest_fmu


def build_c_fmu(
    model_identifier: str,
    sources: list[Path],
    model_description: Path | str,
    dest: Path,
    include_dirs: Sequence[Path] = (),
    fmi_version: str = "2.0",
    extra_cflags: Sequence[str] = (),
) -> Path:
    """Compile C ``sources`` and package them as ``dest/<model_identifier>.fmu``.

    ``model_description`` is a path to modelDescription.xml or its XML text.
    The FMU holds modelDescription.xml, ``binaries/linux64/<id>.so`` (FMI 2.0)
    or ``binaries/x86_64-linux/<id>.so`` (FMI 3.0), and ``sources/`` with the
    C sources, the headers of ``include_dirs`` and a buildDescription.xml.
    Returns the FMU's path; raises :class:`NativeBuildError` on failure.
    """
    folder = platform_folder(fmi_version)
    sources = [Path(s) for s in sources]
    include_dirs = [Path(d) for d in include_dirs]
    if not sources:
        raise NativeBuildError("no C sources given")
    md_text = read_model_description_text(model_description, model_identifier, fmi_version)
    files = _source_files(sources, include_dirs)
    with tempfile.TemporaryDirectory(prefix="atvsim-cfmu-") as tmp:
        binary = compile_shared_library(
            sources, Path(tmp) / f"{model_identifier}.so", include_dirs, extra_cflags
        )
        return package_fmu(
            Path(dest) / f"{model_identifier}.fmu",
            md_text,
            binary,
            f"binaries/{folder}/{model_identifier}.so",
            files,
            build_description_xml(model_identifier, files),
        )


def build_bench_block(dest: Path) -> Path:
    """Build the benchmark's first-order block ``fmus/c/atvsim_bench_block``
    (FMI 2.0 Co-Simulation) into ``dest/atvsim_bench_block.fmu``."""
    model_dir = C_DIR / "atvsim_bench_block"
    return build_c_fmu(
        "atvsim_bench_block",
        [C_DIR / "common" / f for f in ("fmi2_cs.c", "atvsim_core.c", "real_only.c")]
        + [model_dir / "model.c"],
        model_dir / "modelDescription.xml",
        dest,
        include_dirs=[C_DIR / "common"],
        extra_cflags=["-std=c99", "-Wall", "-Wextra", "-fvisibility=hidden"],
    )
