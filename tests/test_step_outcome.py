"""An algorithm says how far it went (libcosim's ``algorithm::do_step``).

A custom algorithm that takes two base steps per call (one at the end, if one is left)
runs through ``Execution(resolved, algorithm=...)``: the execution's counter, the time,
the recorder's rows, the manipulators' calls and the observers' calls all follow the
steps it reports, and time still comes from the integer counter.
"""

from __future__ import annotations

import pytest

from cosim import (
    ComponentSpec,
    Connection,
    Execution,
    InputProfile,
    RecordSpec,
    RunStatus,
    SimulationSpec,
    SystemSpec,
    validate_system,
)
from cosim.algorithm import ONE_STEP, Coupling, Jacobi, StepOutcome
from cosim.view import ExecutionView

H = 0.1


class TwoBaseSteps(Jacobi):
    """Jacobi, two base steps per call (one when only one is left before the stop)."""

    description = "Jacobi, two base steps per call (test)"

    def setup(self, coupling: Coupling) -> None:
        super().setup(coupling)
        self.n_steps = coupling.n_steps
        self.called_at: list[int] = []

    def do_step(self, k: int) -> StepOutcome:
        self.called_at.append(k)
        steps = min(2, self.n_steps - k)
        terminated: tuple[str, ...] = ()
        for j in range(k, k + steps):
            terminated += super().do_step(j).terminated
        return StepOutcome(steps, terminated)


class Spy:
    """An observer that notes what the execution tells it."""

    def start(self, view: ExecutionView) -> None:
        self.view = view
        self.started_at = (view.k, view.time)
        self.calls: list[tuple[int, float, float]] = []

    def after_step(self, k: int, t: float) -> None:
        self.calls.append((k, t, self.view.time))

    def finish(self, result) -> None:
        self.finished = (result.steps, result.end_time)


def ramp_system(fmus, stop: float, interval: float | None = None) -> SystemSpec:
    """gain.u follows the profile u(t) = t; the integrator integrates gain.y = u."""
    return SystemSpec(
        components=[
            ComponentSpec("gain", fmus["gain"], parameters={"k": 1.0}),
            ComponentSpec("integ", fmus["integrator"], parameters={"x0": 0.0}),
        ],
        simulation=SimulationSpec(step=H, stop=stop),
        connections=[Connection("gain.y", "integ.u")],
        inputs=[InputProfile("gain.u", (0.0, 10.0), (0.0, 10.0))],
        record=RecordSpec(("gain.u", "integ.y"), interval=interval),
    )


def run(fmus, stop: float, interval: float | None = None) -> tuple[TwoBaseSteps, Spy, object]:
    algorithm, spy = TwoBaseSteps(), Spy()
    resolved = validate_system(ramp_system(fmus, stop, interval))
    return algorithm, spy, Execution(resolved, algorithm=algorithm, extra_observers=[spy]).run()


def test_the_execution_observers_and_manipulators_follow_the_reported_steps(fmus):
    algorithm, spy, result = run(fmus, stop=0.9)  # 9 base steps: 2, 2, 2, 2, then 1
    assert algorithm.called_at == [0, 2, 4, 6, 8]
    assert result.status is RunStatus.COMPLETED
    assert (result.steps, result.end_time) == (9, 0 + 9 * H)
    assert spy.started_at == (0, 0.0)
    # time from the counter, t = t0 + k*h, never accumulated
    assert spy.calls == [(k, 0 + k * H, 0 + k * H) for k in (2, 4, 6, 8, 9)]
    assert spy.finished == (9, 0 + 9 * H)
    # one row per communication point reached (the record interval is the base step)
    assert list(result["time"]) == [round(0 + k * H, 12) for k in (0, 2, 4, 6, 8, 9)]
    # the profile set gain.u at each point the execution reached, and at no other: a row
    # reads the value set at the point before it
    assert list(result["gain.u"]) == [0 + k * H for k in (0, 0, 2, 4, 6, 8)]
    assert "two base steps per call" in algorithm.description


def test_the_recorder_takes_the_first_point_at_or_past_each_record_point(fmus):
    _, _, result = run(fmus, stop=0.9, interval=3 * H)  # a row due every 3 base steps
    assert list(result["time"]) == [round(0 + k * H, 12) for k in (0, 4, 6, 9)]


def test_the_fixed_step_algorithms_take_one_base_step():
    assert ONE_STEP.steps == 1 and ONE_STEP.terminated == ()


@pytest.mark.parametrize("steps", [0, -1, 1.0, True])
def test_a_step_must_advance_the_counter_by_a_whole_number(steps):
    with pytest.raises(ValueError, match="int >= 1"):
        StepOutcome(steps)
