"""The plant FMU: ``atvsim_plant.py`` (pythonfmu) over ``plant_exudyn``."""

from __future__ import annotations

from pathlib import Path

import plant_exudyn
from fmus.build import build_python_fmu

SCRIPT = Path(__file__).with_name("atvsim_plant.py")


def build_plant_fmu(dest: Path | str) -> Path:
    """Build ``atvsim_plant.fmu`` into ``dest``, with ``plant_exudyn`` inside its resources."""
    package = Path(plant_exudyn.__file__).resolve().parent
    return build_python_fmu(SCRIPT, dest, project_files=[package], handle_state=True)
