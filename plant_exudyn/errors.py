"""Errors of the plant, in atvsim's one hierarchy (:class:`cosim.errors.AtvsimError`)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from cosim.errors import AtvsimError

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
