"""The plant FMUs: ``atvsim_plant.py`` (FMI 2.0, pythonfmu) and ``atvsim_plant3.py``
(FMI 3.0, pythonfmu3), both over ``plant_exudyn``."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import plant_exudyn
from fmus.build import build_python_fmu, set_python_fmu_starts

SCRIPT = Path(__file__).with_name("atvsim_plant.py")
SCRIPT3 = Path(__file__).with_name("atvsim_plant3.py")


def build_plant_fmu(dest: Path | str, fmi_version: str = "2.0") -> Path:
    """Build ``atvsim_plant.fmu`` (FMI 2.0) or ``atvsim_plant3.fmu`` (FMI 3.0) into
    ``dest``, with ``plant_exudyn`` inside its resources. The FMI 2.0 plant gets the log
    shim in front of pythonfmu's binary (``fmus.build.add_log_shim``), so that it says why
    it failed to a master that turned debug logging off (docs/exchange.md)."""
    if fmi_version not in ("2.0", "3.0"):
        raise ValueError(f"unsupported FMI version {fmi_version!r}; use '2.0' or '3.0'")
    package = Path(plant_exudyn.__file__).resolve().parent
    script = SCRIPT if fmi_version == "2.0" else SCRIPT3
    return build_python_fmu(
        script, dest, project_files=[package], handle_state=True, log_shim=fmi_version == "2.0"
    )


MODEL_IDENTIFIER = "atvsim_plant"
#: the FMI 3.0 plant is a second pythonfmu script, so a second model identifier
MODEL_IDENTIFIER_3 = "atvsim_plant3"


def build(dest: Path | str, fmi_version: str = "2.0", starts: Mapping[str, Any] | None = None) -> Path:
    """The standard FMU's build (``fmus.catalog``): :func:`build_plant_fmu`; with
    ``starts`` (variable name -> value), those become its start values, in its model
    description and applied by its slave (``fmus.build.set_python_fmu_starts``)."""
    if not starts:
        return build_plant_fmu(dest, fmi_version)
    import shutil

    from fmus.catalog import standard_fmu

    cached = standard_fmu("plant", fmi_version)  # the same build: copied, not made again
    fmu = Path(shutil.copyfile(cached, Path(dest) / cached.name))
    set_python_fmu_starts(fmu, starts)
    return fmu


def parameter_problems(
    given: Mapping[str, Any], base: Mapping[str, Any] | None = None
) -> list[tuple[str | None, str]]:
    """What the plant FMU refuses of the parameter values ``given`` (``base`` is not
    needed: the plant has no rule between parameters), as ``fmus.catalog.parameter_problems``
    says: an unknown name, a value of another type, a value outside its range
    (``plant_exudyn.interface.RANGES``)."""
    from plant_exudyn.interface import RANGES, parameter_types
    from plant_exudyn.interface import parameter_problems as plant_problems

    types = parameter_types()
    kinds = {"Real": (int, float), "Integer": (int,), "Boolean": (bool,), "String": (str,)}
    out: list[tuple[str | None, str]] = []
    for key, value in given.items():
        if key not in types:
            out.append((key, f"the {MODEL_IDENTIFIER} FMU has no parameter {key!r}"))
        elif (isinstance(value, bool) and types[key] != "Boolean") or not isinstance(
            value, kinds[types[key]]
        ):
            out.append((key, f"{value!r} is not a {types[key]} (the {MODEL_IDENTIFIER} FMU's type)"))
        elif key in RANGES:
            out += [(key, problem) for problem in plant_problems({key: value})]
    return out
