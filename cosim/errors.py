"""The one exception hierarchy of atvsim.

Every error the master raises derives from :class:`AtvsimError`. The CLI maps each class
onto an exit code (see ``cosim.cli``), so a caller can tell a bad file from a failing FMU
without parsing messages.

- :class:`SystemFileError`: a system or scenario file that cannot be read or parsed.
- :class:`InvalidSystemError`: a system whose structure is wrong. It lists *every*
  problem found (as FMPy's ``ValidationError.problems`` does), each naming the file,
  component and variable concerned.
- :class:`FmuCallError`: an FMI call that returned Error or Fatal, or a Python exception
  raised inside an FMU. It carries the component, the FMI function, the status, the
  simulation time and the FMU's own log lines.
- :class:`StepFailedError`: one communication step in which one or more components
  failed; it gathers the failure of each (libcosim's ``fixed_step_algorithm::do_step``
  does the same).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from enum import IntEnum


class AtvsimError(Exception):
    """Base class of every error raised by atvsim."""


class SystemFileError(AtvsimError):
    """A system or scenario file is missing or not valid TOML."""


@dataclass(frozen=True)
class Problem:
    """One problem found while validating a system.

    ``where`` names the file, component and variable concerned, e.g.
    ``"system.toml: component 'plant', variable 'LLT'"``; ``what`` says what is wrong
    and what would be valid.
    """

    where: str
    what: str

    def __str__(self) -> str:
        return f"{self.where}: {self.what}"


class InvalidSystemError(AtvsimError):
    """The system's structure is invalid; ``problems`` lists every problem found."""

    def __init__(self, problems: Sequence[Problem], source: str | None = None) -> None:
        self.problems = list(problems)
        self.source = source
        head = f"invalid system{f' {source}' if source else ''}"
        body = "\n".join(f"  - {p}" for p in self.problems)
        super().__init__(f"{head}: {len(self.problems)} problem(s)\n{body}")


class Status(IntEnum):
    """An FMI function's status (fmi2Status / fmi3Status share the values)."""

    OK = 0
    WARNING = 1
    DISCARD = 2
    ERROR = 3
    FATAL = 4
    PENDING = 5

    @property
    def label(self) -> str:
        """The name the FMI standard prints: OK, Warning, Discard, Error, Fatal, Pending."""
        return "OK" if self is Status.OK else self.name.capitalize()


class FmuCallError(AtvsimError):
    """An FMI function failed.

    Attributes:
        component: the component's instance name in the system.
        function: the FMI function, e.g. ``"fmi2DoStep"``.
        status: the FMI status returned (3 Error, 4 Fatal, ...), or None when the
            failure was not a status (e.g. a library that would not load).
        time: the simulation time [s] at which the call was made, or None before
            initialisation.
        log: the FMU's own log lines recorded for this component.
    """

    def __init__(
        self,
        component: str,
        function: str,
        status: int | None,
        time: float | None,
        log: Sequence[str] = (),
        detail: str = "",
    ) -> None:
        self.component = component
        self.function = function
        self.status = status
        self.time = time
        self.log = list(log)
        label = Status(status).label if status in Status._value2member_map_ else status
        status_text = "" if status is None else f" with status {label}"
        at = "" if time is None else f" at t = {time:.9g} s"
        msg = f"component '{component}': {function} failed{status_text}{at}"
        if detail:
            msg += f": {detail}"
        if self.log:
            tail = self.log[-10:]
            msg += "\n  FMU log:\n" + "\n".join(f"    {line}" for line in tail)
        super().__init__(msg)


class StepFailedError(AtvsimError):
    """One or more components failed during a communication step.

    ``failures`` holds one :class:`FmuCallError` per failing component.
    """

    def __init__(self, time: float, failures: Sequence[FmuCallError]) -> None:
        self.time = time
        self.failures = list(failures)
        if len(self.failures) == 1:
            msg = str(self.failures[0])
        else:
            msg = f"{len(self.failures)} components failed in the step at t = {time:.9g} s:\n"
            msg += "\n".join(f"- {f}" for f in self.failures)
        super().__init__(msg)


class ConditionError(AtvsimError):
    """A stop condition expression is malformed or names an unknown variable."""
