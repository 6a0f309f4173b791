"""atvsim's own FMUs, built on demand into a cache keyed by their sources.

``standard_fmu("plant")`` returns the path of the plant FMU, building it first if no FMU
of the current sources exists yet; ``standard_fmu("plant", "3.0")`` its FMI 3.0 twin
(each of the three has one). Scenarios use this, so a scenario runs on a fresh
machine (or a Dask worker) without a separate build step. The cache is
``$ATVSIM_FMU_CACHE`` or ``$XDG_CACHE_HOME/atvsim/fmus`` (default ``~/.cache/atvsim/fmus``),
one folder per source hash; builds are atomic, so concurrent processes may race safely.
"""

from __future__ import annotations

import hashlib
import importlib
import os
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent

#: what every native FMU compiles and generates its tables with
_NATIVE = ("fmus/c/common/*.[ch]", "fmus/native.py", "fmus/ctable.py")
#: the models the native tables read: parameters, start values, ranges (controllers.ranges)
_MODELS = (
    "controllers/ranges.py",
    "controllers/wsm.py",
    "controllers/indicator.py",
    "controllers/sampling.py",
)


@dataclass(frozen=True)
class StandardFmu:
    """One of atvsim's own FMUs: its build module and the sources its cache key hashes.

    The module (``fmus/<name>/build.py`` for a native FMU) defines ``MODEL_IDENTIFIER``
    (and ``MODEL_IDENTIFIER_3`` if its FMI 3.0 twin has another), ``build(dest,
    fmi_version, starts=None) -> Path`` (``starts``: parameter start values over the
    defaults, for :func:`specialized_fmu`) and ``parameter_problems(given, base) -> [(name | None,
    problem)]``. ``sources``: globs relative to the repository; a file that changes the
    FMU must match one, or a stale FMU is served from the cache.
    """

    name: str
    module: str
    sources: tuple[str, ...]

    def load(self) -> ModuleType:
        """Its build module (imported on first use)."""
        return importlib.import_module(self.module)

    def identifier(self, fmi_version: str) -> str:
        """The model identifier of its FMI ``fmi_version`` FMU."""
        module = self.load()
        if fmi_version == "3.0":
            return getattr(module, "MODEL_IDENTIFIER_3", module.MODEL_IDENTIFIER)
        return module.MODEL_IDENTIFIER

    def files(self) -> list[Path]:
        """The source files its cache key hashes, in a fixed order."""
        return [path for pattern in self.sources for path in sorted(ROOT.glob(pattern)) if path.is_file()]


#: The standard FMUs. A new one is one entry here, plus its folder (its build module);
#: a scenario then takes a ``[name]`` section of settings for it (``atvsim/scenario.py``).
REGISTRY: dict[str, StandardFmu] = {
    f.name: f
    for f in (
        StandardFmu(
            "plant",
            "fmus.plant",
            (
                "fmus/plant/*.py",
                "fmus/build.py",
                "fmus/ctable.py",  # the units
                "fmus/c/pythonfmu_shim/*.[ch]",  # the FMI 2.0 plant's log shim
                "fmus/native.py",  # which compiles it
                "plant_exudyn/*.py",
            ),
        ),
        StandardFmu(
            "wsm",
            "fmus.wsm.build",
            (
                "fmus/wsm/*.[ch]",
                "fmus/wsm/build.py",
                "fmus/wsm/wsm_parameters.json",
                "fmus/wsm/vehicles/*.json",  # the compiled-in vehicle sets
                *_NATIVE,
                *_MODELS,
            ),
        ),
        StandardFmu(
            "controller",
            "fmus.controller.build",
            (
                "fmus/controller/*.[ch]",
                "fmus/controller/build.py",
                "controllers/limiter.py",
                "fmus/wsm/*.[ch]",  # it compiles the WSM's core
                "fmus/wsm/build.py",
                "fmus/wsm/wsm_parameters.json",
                "fmus/wsm/vehicles/*.json",
                *_NATIVE,
                *_MODELS,
            ),
        ),
        StandardFmu(
            "sensors",
            "fmus.sensors.build",
            ("fmus/sensors/*.[ch]", "fmus/sensors/build.py", "controllers/sensors.py", *_NATIVE, *_MODELS),
        ),
        StandardFmu(
            "estimator",
            "fmus.estimator.build",
            (
                "fmus/estimator/*.[ch]",
                "fmus/estimator/build.py",
                "controllers/estimator.py",
                *_NATIVE,
                *_MODELS,
            ),
        ),
    )
}
STANDARD = tuple(REGISTRY)
FMI_VERSIONS = ("2.0", "3.0")


def _entry(name: str) -> StandardFmu:
    if name not in REGISTRY:
        raise KeyError(f"no standard FMU '{name}'; valid: {', '.join(STANDARD)}")
    return REGISTRY[name]


def cache_dir() -> Path:
    if os.environ.get("ATVSIM_FMU_CACHE"):
        return Path(os.environ["ATVSIM_FMU_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "atvsim" / "fmus"


def source_hash(name: str) -> str:
    """The cache key of FMU ``name``: its sources, and the C compiler with its flags and
    version (``$CC``), which make another binary of the same sources."""
    from fmus.native import compiler_command, compiler_identity

    h = hashlib.sha256()
    for path in _entry(name).files():
        h.update(path.name.encode())
        h.update(path.read_bytes())
    h.update(compiler_identity(tuple(compiler_command())).encode())
    return h.hexdigest()[:16]


def is_complete(fmu: Path) -> bool:
    """Whether ``fmu`` is a readable FMU archive with a model description and a binary.

    A cached FMU is trusted only then: once a plant FMU without its ``binaries/`` got into
    the cache (how is not known), and every later run on those sources failed with "no
    binary for this platform" until the folder was deleted by hand.
    """
    try:
        with zipfile.ZipFile(fmu) as archive:
            names = archive.namelist()
    except (OSError, zipfile.BadZipFile):
        return False
    return "modelDescription.xml" in names and any(
        n.startswith("binaries/") and not n.endswith("/") for n in names
    )


def standard_fmu(name: str, fmi_version: str = "2.0") -> Path:
    """The path of atvsim's FMU ``name`` (one of STANDARD) for ``fmi_version`` (one of
    FMI_VERSIONS), built if needed, and rebuilt if the cached one is not :func:`is_complete`."""
    entry = _entry(name)
    if fmi_version not in FMI_VERSIONS:
        raise KeyError(f"no FMI version {fmi_version!r}; valid: {', '.join(FMI_VERSIONS)}")
    fmi3 = fmi_version == "3.0"
    folder = cache_dir() / f"{name}{'-fmi3' if fmi3 else ''}-{source_hash(name)}"
    fmu = folder / f"{entry.identifier(fmi_version)}.fmu"
    if not (fmu.is_file() and is_complete(fmu)):
        folder.mkdir(parents=True, exist_ok=True)
        built = entry.load().build(folder, fmi_version)
        assert built == fmu, (built, fmu)
    return fmu


def standard_name(fmu: Path | str) -> tuple[str, str] | None:
    """``(name, fmi_version)`` if ``fmu`` is the cached standard FMU of the current
    sources (what :func:`standard_fmu` returns), else None. Builds nothing."""
    fmu = Path(fmu).resolve()
    for name, entry in REGISTRY.items():
        for version in FMI_VERSIONS:
            if fmu.name != f"{entry.identifier(version)}.fmu":
                continue
            folder = cache_dir() / f"{name}{'-fmi3' if version == '3.0' else ''}-{source_hash(name)}"
            if fmu == (folder / fmu.name).resolve():
                return name, version
    return None


def specialized_fmu(fmu: Path | str, starts: Mapping[str, Any], dest: Path | str) -> Path | None:
    """A copy of the standard FMU ``fmu`` (:func:`standard_name`) built into ``dest`` with
    ``starts`` (parameter name -> value) as its start values: the FMU an SSP export
    carries for a component, so that a master that sets no parameter (FMPy's
    ``simulate_ssp`` called plainly) runs the component's parameters. None if ``fmu`` is
    not a standard FMU or ``starts`` is empty (the export then carries ``fmu`` itself).
    Raises ValueError for a name or value the FMU refuses."""
    found = standard_name(fmu)
    if found is None or not starts:
        return None
    name, version = found
    Path(dest).mkdir(parents=True, exist_ok=True)
    return _entry(name).load().build(Path(dest), version, starts=dict(starts))


def parameter_problems(
    name: str, given: Mapping[str, Any], base: Mapping[str, Any] | None = None
) -> list[tuple[str | None, str]]:
    """What atvsim's FMU ``name`` (one of STANDARD) would refuse of the parameter values
    ``given``, set over ``base`` (values set before them, e.g. a vehicle's learnt ones),
    without building or instantiating it: ``(parameter, problem)`` for each value of an
    unknown name, of the wrong type or outside its range, and ``(None, problem)`` for each
    rule between parameters it breaks. The ranges and rules are the FMU's own, read from
    the tables its model description and its refusals come from (``controllers``'
    ``RANGES`` through ``fmus/*/build.py``; ``plant_exudyn.interface.RANGES``)."""
    return _entry(name).load().parameter_problems(given, base)


def main() -> int:
    """``python -m fmus.catalog``: build every standard FMU of both FMI versions into the
    cache (what ``dev.py test`` does before the tests); one line, or the build's error."""
    built = [standard_fmu(name, version) for name in STANDARD for version in FMI_VERSIONS]
    print(f"{len(built)} standard FMUs ready in {cache_dir()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
