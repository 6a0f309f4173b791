"""Helpers that damage FMUs in precise ways, for the validation tests."""

from __future__ import annotations

import zipfile
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path


def rezip(
    src: Path,
    dest: Path,
    drop: Callable[[str], bool] = lambda name: False,
    replace: Mapping[str, bytes] | None = None,
    add: Iterable[tuple[str, bytes]] = (),
) -> Path:
    """Copy the FMU ``src`` to ``dest`` without members for which ``drop`` is true,
    with some members replaced and others added (names are written as given)."""
    replace = dict(replace or {})
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dest, "w") as zout:
        for info in zin.infolist():
            if drop(info.filename):
                continue
            zout.writestr(info, replace.pop(info.filename, None) or zin.read(info))
        for name, data in add:
            zout.writestr(zipfile.ZipInfo(name), data)
    return dest


def edit_model_description(src: Path, dest: Path, edit: Callable[[str], str]) -> Path:
    with zipfile.ZipFile(src) as z:
        xml = z.read("modelDescription.xml").decode()
    return rezip(src, dest, replace={"modelDescription.xml": edit(xml).encode()})


def run_alone(fmu: Path, outputs: Iterable[str], stop: float, h: float, start: Mapping | None = None):
    """Run ``fmu`` as the only component ``c`` under our master, recording ``c.<output>``."""
    from cosim import ComponentSpec, RecordSpec, SimulationSpec, SystemSpec, simulate

    spec = SystemSpec(
        [ComponentSpec("c", fmu, start=dict(start or {}))],
        SimulationSpec(step=h, stop=stop),
        record=RecordSpec(tuple(f"c.{o}" for o in outputs)),
    )
    return simulate(spec)
