"""The outcome of a run: :class:`RunStatus` and :class:`RunResult`.

A record of its own, below ``cosim.execution`` (which makes it in ``close``) and
``cosim.observers`` (whose ``finish`` takes it), so that neither imports the other.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import Any

import numpy as np


class RunStatus(StrEnum):
    COMPLETED = "completed"  #: reached the stop time
    STOPPED = "stopped"  #: a stop condition was met
    TERMINATED = "terminated"  #: a component requested termination
    FAILED = "failed"  #: an FMU call failed; results up to the last completed step are kept
    INTERRUPTED = "interrupted"  #: SIGINT or SIGTERM: stopped after the step under way, results kept


@dataclass
class RunResult:
    """The outcome of a run. ``data`` maps ``time`` and each recorded name to an array,
    ``units`` each of them to the unit its FMU declares (None: none declared)."""

    status: RunStatus
    end_time: float
    steps: int
    reason: str = ""
    data: dict[str, np.ndarray] = field(default_factory=dict)
    events: list = field(default_factory=list)
    files: dict[str, Path] = field(default_factory=dict)
    wall_time: float = 0.0
    notes: list[str] = field(default_factory=list)
    units: dict[str, str | None] = field(default_factory=dict)
    signal: int | None = None  #: the signal that interrupted the run (INTERRUPTED)
    #: each watched variable's report (``SimulationSpec.watch``; summary.json's ``watch``)
    watch: dict[str, dict[str, Any]] = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.data[name]
