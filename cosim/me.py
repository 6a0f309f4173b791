"""Model-exchange FMUs as co-simulation components: our own solver wrapper.

:class:`ModelExchange` turns a slave into one whose ``do_step`` integrates the FMU's
continuous states from ``t`` to ``t + h`` with SUNDIALS CVODE (the solver FMPy ships,
``fmpy.sundials.CVodeSolver``, BDF with root finding on the event indicators) and handles
the FMU's events inside the step: state events (roots of the event indicators), time
events (``nextEventTime``) and step events (``completedIntegratorStep``), each followed by
the event iteration (``newDiscreteStates`` / ``updateDiscreteStates``) and a solver
restart when the FMU changed its states. A termination request ends the run cleanly, as
for co-simulation FMUs.

Why our own wrapper and not a CS wrapper FMU (FMPy's former ``cswrapper``): the FMPy
installed here no longer ships it, and wrapping in the master keeps the FMU untouched
(its variables, value references and log) while reusing the raw get/set accessors of
:class:`Slave`, which are the same functions for both interfaces.

Inputs are held over each communication step, as for a co-simulation FMU: the master
sets them before ``do_step``, and when the FMU has inputs the solver restarts at each
communication point (the right-hand side jumps there). A change of a discrete input takes
effect at the FMU's next event.

Solver settings: relative tolerance 1e-5 (FMPy's ``simulate_fmu`` default), largest
internal step (stop - start) / 50 as FMPy, or the communication step if smaller.
"""

from __future__ import annotations

from typing import Any

from fmpy.fmi2 import FMU2Model
from fmpy.fmi3 import FMU3Model

from .slave import Fmi2Slave, Fmi3Slave, StepResult

RELATIVE_TOLERANCE = 1e-5


class _HeldInputs:
    """The CVodeSolver's input hook: inputs are held by the master, nothing to apply."""

    def apply(self, *args: Any, **kwargs: Any) -> None:
        return None

    def nextEvent(self, time: float) -> float:
        return float("inf")


class ModelExchange:
    """A model-exchange FMU stepped as a co-simulation component (mixed into the slave of
    its FMI version: instantiation and variable access are that slave's, as FMPy's
    FMU2Model/FMU3Model take the same arguments as FMU2Slave/FMU3Slave).

    ``EVENT_UPDATE`` names the FMI function and FMPy method of the event iteration,
    ``DERIVATIVES`` FMPy's method for the state derivatives.
    """

    EVENT_UPDATE: tuple[str, str]
    DERIVATIVES: str

    def _event_iteration(self) -> bool:
        """Iterate the FMU's discrete states; returns True when the FMU requests termination."""
        name, method = self.EVENT_UPDATE
        update = getattr(self.fmu, method)
        needed, terminate, changed = True, False, False
        while needed and not terminate:
            needed, terminate, nominals, values, defined, next_time = self._call(name, update)
            changed = changed or nominals or values
        self._next_event = next_time if defined else None
        self._states_changed = changed
        return bool(terminate)

    def exit_initialization(self) -> None:
        super().exit_initialization()
        self._terminate_requested = self._event_iteration()
        self._call("EnterContinuousTimeMode", self.fmu.enterContinuousTimeMode)
        md = self.package.model_description
        self._has_inputs = any(v.causality == "input" for v in md.modelVariables)
        self._needs_completed = bool(md.modelExchange.needsCompletedIntegratorStep)
        self._solver: Any = None
        start, stop = self._experiment
        self._max_step = (stop - start) / 50.0 if stop is not None else float("inf")

    def _make_solver(self, t: float, h: float) -> Any:
        from fmpy.sundials import CVodeSolver

        fmu, md = self.fmu, self.package.model_description
        return CVodeSolver(
            nx=md.numberOfContinuousStates,
            nz=md.numberOfEventIndicators,
            get_x=fmu.getContinuousStates,
            set_x=fmu.setContinuousStates,
            get_dx=getattr(fmu, self.DERIVATIVES),
            get_z=fmu.getEventIndicators,
            get_nominals=fmu.getNominalsOfContinuousStates,
            set_time=fmu.setTime,
            input=_HeldInputs(),
            startTime=t,
            maxStep=min(self._max_step, h) if self._has_inputs else self._max_step,
            relativeTolerance=RELATIVE_TOLERANCE,
        )

    def do_step(self, t: float, h: float) -> StepResult:
        """Integrate from ``t`` to ``t + h`` [s], handling the FMU's events on the way."""
        self.time = t
        if self._terminate_requested:
            return StepResult.TERMINATE
        end = t + h
        if self._solver is None:
            self._solver = self._call("CVodeInit", lambda: self._make_solver(t, h))
        elif self._has_inputs:
            self._call("CVodeReInit", lambda: self._solver.reset(t))
        time = t
        while end - time > 1e-12 * max(1.0, abs(end)):
            target = end
            if self._next_event is not None and time < self._next_event < target:
                target = self._next_event
            state_event, _roots, time = self._call("CVode", lambda a=time, b=target: self._solver.step(a, b))
            self.time = time
            self._call("SetTime", lambda a=time: self.fmu.setTime(a))
            step_event = terminate = False
            if self._needs_completed:
                step_event, terminate = self._call(
                    "CompletedIntegratorStep", self.fmu.completedIntegratorStep
                )
            if terminate:
                return StepResult.TERMINATE
            time_event = self._next_event is not None and abs(time - self._next_event) <= 1e-12 * max(
                1.0, time
            )
            if state_event or time_event or step_event:
                self._call("EnterEventMode", self.fmu.enterEventMode)
                if self._event_iteration():
                    return StepResult.TERMINATE
                self._call("EnterContinuousTimeMode", self.fmu.enterContinuousTimeMode)
                if self._states_changed:
                    self._call("CVodeReInit", lambda a=time: self._solver.reset(a))
        return StepResult.OK

    def get_state(self) -> Any:
        raise self.error("GetFMUstate", None, "rollback of a model-exchange component is not supported")


class ME2Slave(ModelExchange, Fmi2Slave):
    """An FMI 2.0 model-exchange FMU as a co-simulation component."""

    FMPY_CLASS = FMU2Model
    EVENT_UPDATE = ("fmi2NewDiscreteStates", "newDiscreteStates")
    DERIVATIVES = "getDerivatives"


class ME3Slave(ModelExchange, Fmi3Slave):
    """An FMI 3.0 model-exchange FMU as a co-simulation component."""

    FMPY_CLASS = FMU3Model
    INSTANTIATE = "fmi3InstantiateModelExchange"
    EVENT_UPDATE = ("fmi3UpdateDiscreteStates", "updateDiscreteStates")
    DERIVATIVES = "getContinuousStateDerivatives"
