"""The plant FMUs: ``atvsim_plant.py`` (FMI 2.0, pythonfmu) and ``atvsim_plant3.py``
(FMI 3.0, pythonfmu3), both over ``plant_exudyn``."""

from __future__ import annotations

from pathlib import Path

import plant_exudyn
from fmus.build import build_python_fmu

SCRIPT = Path(__file__).with_name("atvsim_plant.py")
SCRIPT3 = Path(__file__).with_name("atvsim_plant3.py")


def build_plant_fmu(dest: Path | str, fmi_version: str = "2.0") -> Path:
    """Build ``atvsim_plant.fmu`` (FMI 2.0) or ``atvsim_plant3.fmu`` (FMI 3.0) into
    ``dest``, with ``plant_exudyn`` inside its resources."""
    if fmi_version not in ("2.0", "3.0"):
        raise ValueError(f"unsupported FMI version {fmi_version!r}; use '2.0' or '3.0'")
    package = Path(plant_exudyn.__file__).resolve().parent
    script = SCRIPT if fmi_version == "2.0" else SCRIPT3
    return build_python_fmu(script, dest, project_files=[package], handle_state=True)
