"""Errors of the plant, in atvsim's one hierarchy (:class:`cosim.errors.AtvsimError`).

The plant FMU carries only ``plant_exudyn`` in its resources, so a host with exudyn and
numpy but without atvsim must still import this module: then a local base class stands in.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

try:
    from cosim.errors import AtvsimError
except ModuleNotFoundError:  # inside the plant FMU on a host without atvsim: only plant_exudyn travels

    class AtvsimError(Exception):  # type: ignore[no-redef]
        """Stand-in for ``cosim.errors.AtvsimError`` when the ``cosim`` package is absent."""


if TYPE_CHECKING:
    from plant_exudyn.model import PlantState


class PlantError(AtvsimError):
    """Base class of the plant's errors."""


class PlantUsageError(PlantError):
    """The stepping API was called out of order (e.g. ``step`` before ``initialize``)."""


class PlantDivergedError(PlantError):
    """The Newton iteration failed or the state became non-finite during a step.

    Attributes:
        time: start time of the failed communication step [s].
        step_size: its length [s].
        state: the plant state at the start of the failed step (restorable).
        detail: what failed.
    """

    def __init__(self, time: float, step_size: float, state: PlantState, detail: str) -> None:
        self.time = time
        self.step_size = step_size
        self.state = state
        self.detail = detail
        super().__init__(
            f"plant diverged in the step from t = {time:.9g} s (h = {step_size:.3g} s): {detail}"
        )


class PlantEquilibriumError(PlantError):
    """No static equilibrium was found on the plant's ground, so it cannot start at rest.

    Attributes:
        bank_angle: the bank at which the static solver failed [rad].
        detail: what failed.
    """

    def __init__(self, bank_angle: float, detail: str) -> None:
        self.bank_angle = bank_angle
        self.detail = detail
        super().__init__(
            f"no static equilibrium of the quad bike on a bank of {bank_angle:.4g} rad "
            f"({math.degrees(bank_angle):.1f} deg): {detail}; a bank past the vehicle's tipping "
            "angle has none (docs/plant.md, tilt table)"
        )
