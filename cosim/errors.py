"""The one exception hierarchy of the master, which the application extends.

Every error the master raises derives from :class:`CosimError`, and each class carries
the exit code of the command line (``exit_code``; ``atvsim.cli`` returns it), so a caller
can tell a bad file from a failing FMU without parsing messages:

- :class:`InvalidInputError` (exit 3): the user's input is wrong. Its subclasses:

  - :class:`SystemFileError`: a system, scenario, campaign or SSP file that cannot be
    read or parsed.
  - :class:`InvalidSystemError`: a file or system whose content is wrong. It lists
    *every* problem found (as FMPy's ``ValidationError.problems`` does), each naming the
    file and key, or the component and variable, concerned. :class:`Problems` collects them.
  - :class:`ConditionError`: a malformed stop condition.
  - :class:`NameFormatError`: a name that is not ``component.variable``, a connection
    that is not ``a.y -> b.u``.

- :class:`OutputWriteError` (exit 6): an output file could not be written (the disk is
  full, a file too large, a name too long, a read-only folder); it names the file, and
  what was written before it is kept.

- The simulation failed (exit 4):

  - :class:`FmuCallError`: an FMI call that returned Error or Fatal, or a Python exception
  raised inside an FMU. It carries the component, the FMI function, the status, the
  simulation time and the FMU's own log lines.
  - :class:`StepFailedError`: one communication step in which one or more components
    failed; it gathers the failure of each (libcosim's ``fixed_step_algorithm::do_step``
    does the same).

The application adds its own classes under these (``atvsim.campaign.spec``).
"""

from __future__ import annotations

import errno
import itertools
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from enum import Enum, IntEnum
from pathlib import Path
from typing import Any, TypeVar

E = TypeVar("E", bound=Enum)


class CosimError(Exception):
    """Base class of every error the master raises (the application adds its own under
    it); ``exit_code`` is the command line's."""

    exit_code = 4  #: the simulation failed


class InvalidInputError(CosimError):
    """The user's input (a file, a system, a name) is wrong; nothing ran."""

    exit_code = 3


class SystemFileError(InvalidInputError):
    """A system, scenario, campaign or SSP file is missing, unreadable or not parseable."""


class OutputFolderError(InvalidInputError):
    """The output folder cannot be made or written: found before the first step."""


class OutputFolderInUseError(OutputFolderError):
    """Another process is writing into the output folder (or the campaign store)."""


#: errno -> the fault in words, the start of an :class:`OutputWriteError`'s message
IO_FAULTS = {
    errno.ENOSPC: "disk full",
    errno.EDQUOT: "disk quota exceeded",
    errno.EFBIG: "file too large",
    errno.ENAMETOOLONG: "name too long",
    errno.EROFS: "read-only file system",
    errno.EACCES: "permission denied",
    errno.EPERM: "permission denied",
    errno.EIO: "input/output error",
}


class OutputWriteError(CosimError):
    """An output file could not be written: the disk is full (ENOSPC), a file grew past
    the process's limit (EFBIG), a name is too long (ENAMETOOLONG), a folder became
    read-only, ... Nothing is wrong with the input and the simulation did not fail: the
    exit code is its own.

    Attributes:
        path: the file (or folder) that could not be written.
        errno: the OS error number.
        time: the simulation time [s] the run had reached, or None (before the run, or
            outside one: a campaign store).
        kept: what was kept of the output, in words (e.g. "results.csv keeps its 120
            whole rows"), or "".
    """

    exit_code = 6

    def __init__(
        self, path: Path | str, err: OSError | int, time: float | None = None, kept: str = ""
    ) -> None:
        self.path = str(path)
        self.errno = err.errno if isinstance(err, OSError) else int(err)
        if isinstance(err, OSError):
            self.strerror = err.strerror or str(err)
        else:
            self.strerror = os.strerror(self.errno)
        self.time = time
        self.kept = kept
        super().__init__(self.path, self.errno)

    @property
    def fault(self) -> str:
        """The fault in words: "disk full", "file too large", ..."""
        return IO_FAULTS.get(self.errno, "cannot write")

    def __str__(self) -> str:
        at = "" if self.time is None else f" at t = {self.time:.6g} s"
        kept = f"; {self.kept}" if self.kept else ""
        number = f"[Errno {self.errno}] " if self.errno is not None else ""
        return f"{self.fault}{at}: cannot write '{self.path}' ({number}{self.strerror}){kept}"

    def __reduce__(self):
        return _rebuild_output_write_error, (self.path, self.errno, self.strerror, self.time, self.kept)


def _rebuild_output_write_error(path: str, number: int | None, strerror: str, time: float | None, kept: str):
    return OutputWriteError(path, OSError(number, strerror), time, kept)


class NameFormatError(InvalidInputError, ValueError):
    """A reference that is not ``component.variable``, or a connection not ``a.y -> b.u``."""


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


class InvalidSystemError(InvalidInputError):
    """The system's structure is invalid; ``problems`` lists every problem found."""

    def __init__(self, problems: Sequence[Problem], source: str | None = None) -> None:
        self.problems = list(problems)
        self.source = source
        head = f"invalid system{f' {source}' if source else ''}"
        body = "\n".join(f"  - {p}" for p in self.problems)
        super().__init__(f"{head}: {len(self.problems)} problem(s)\n{body}")

    def __reduce__(self):  # pickled whole (to and from worker processes), not as its message
        return type(self), (self.problems, self.source)


class Problems:
    """The one problem collector of every loader (system files, scenarios, campaigns, SSP).

    A loader reads its whole document, adds a :class:`Problem` per mistake and raises once
    at the end (:meth:`raise_if_any`), so the user sees every problem with its file and
    key. ``key`` arguments are dotted paths (``"vehicle.morphology"``); the helpers check
    one entry ``k`` of a ``table`` found at ``key`` and return its value, or the default
    when it is missing or wrong.
    """

    def __init__(self, source: str) -> None:
        self.source = source
        self.found: list[Problem] = []

    def __len__(self) -> int:
        return len(self.found)

    @staticmethod
    def join(key: str, k: str | int) -> str:
        return f"{key}[{k}]" if isinstance(k, int) else f"{key}.{k}" if key else k

    def add(self, key: str, what: str) -> None:
        """One problem at ``key`` (the file itself when ``key`` is empty)."""
        self.found.append(Problem(f"{self.source}: {key}" if key else self.source, what))

    def extend(self, problems: Iterable[Problem]) -> None:
        self.found.extend(problems)

    def raise_if_any(self) -> None:
        """Raise one :class:`InvalidSystemError` with every problem found, if any."""
        if self.found:
            raise InvalidSystemError(self.found, self.source)

    def keys(self, table: Mapping[str, Any], allowed: Iterable[str], key: str = "") -> None:
        allowed = set(allowed)
        valid = ", ".join(sorted(k for k in allowed if not k.startswith("__")))
        for k in table:
            if k not in allowed:
                self.add(self.join(key, k), f"unknown key; valid keys: {valid}")

    def table(self, doc: Mapping[str, Any], k: str, key: str = "", what: str = "a table") -> dict:
        """``doc[k]`` if it is a table, else {} (a problem if it is there but not a table)."""
        value = doc.get(k, {})
        if not isinstance(value, dict):
            self.add(self.join(key, k), f"must be {what}")
            return {}
        return value

    def number(
        self,
        table: Mapping[str, Any],
        k: str,
        key: str = "",
        default: float | None = None,
        *,
        lo: float = -math.inf,
        hi: float = math.inf,
        positive: bool = False,
        required: bool = False,
    ) -> float | None:
        """A finite number in [lo, hi] (> 0 if ``positive``), as float."""
        if k not in table:
            if required:
                self.add(self.join(key, k), "missing; it is required (a number)")
            return default
        v = table[k]
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or not lo <= v <= hi:
            rng = f" in [{lo:g}, {hi:g}]" if math.isfinite(lo) or math.isfinite(hi) else ""
            self.add(self.join(key, k), f"must be a finite number{rng}, got {v!r}")
            return default
        if positive and v <= 0:
            self.add(self.join(key, k), f"must be > 0, got {v!r}")
            return default
        return float(v)

    def choice(
        self, table: Mapping[str, Any], k: str, key: str, valid: Sequence[Any], default: Any = None
    ) -> Any:
        """One of ``valid``."""
        if k not in table:
            return default
        if table[k] not in valid or isinstance(table[k], bool) is not isinstance(valid[0], bool):
            self.add(
                self.join(key, k), f"{table[k]!r} is not valid; valid values: {', '.join(map(repr, valid))}"
            )
            return default
        return table[k]

    def enum(self, table: Mapping[str, Any], k: str, key: str, cls: type[E], default: E) -> E:
        """A member of the enum ``cls``, by value."""
        value = table.get(k, default.value)
        try:
            return cls(value)
        except ValueError:
            valid = ", ".join(repr(m.value) for m in cls)
            self.add(self.join(key, k), f"{value!r} is not valid; valid values: {valid}")
            return default

    def points(self, table: Mapping[str, Any], key: str) -> tuple[list, list] | None:
        """``times`` [s] and ``values`` of a time table: non-empty lists of numbers of one
        length, the times not decreasing."""
        times, values = table.get("times"), table.get("values")
        ok = all(
            isinstance(x, list)
            and x
            and all(isinstance(v, int | float) and not isinstance(v, bool) for v in x)
            for x in (times, values)
        )
        if not ok or len(times) != len(values):
            self.add(key, "'times' and 'values' must be non-empty lists of numbers of equal length")
            return None
        bad = [(name, i, v) for name, x in (("times", times), ("values", values)) for i, v in enumerate(x)]
        bad = [(name, i, v) for name, i, v in bad if not math.isfinite(v)]
        if bad:
            for name, i, v in bad[:3]:
                self.add(f"{self.join(key, name)}[{i}]", f"{v} is not a finite number")
            return None
        if any(b < a for a, b in itertools.pairwise(times)):
            self.add(self.join(key, "times"), "must not decrease")
            return None
        return times, values

    def strings(self, table: Mapping[str, Any], k: str, key: str, default: tuple[str, ...] = ()) -> tuple:
        """A list of strings (one string is a list of one)."""
        value = table.get(k, default)
        if isinstance(value, str):
            value = [value]
        if not isinstance(value, list | tuple) or not all(isinstance(v, str) for v in value):
            self.add(self.join(key, k), "must be a list of strings")
            return default
        return tuple(value)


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


class FmuCallError(CosimError):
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
        self.detail = detail
        super().__init__(msg)

    def __reduce__(self):
        return type(self), (self.component, self.function, self.status, self.time, self.log, self.detail)


class StepFailedError(CosimError):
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

    def __reduce__(self):
        return type(self), (self.time, self.failures)


class ConditionError(InvalidInputError):
    """A stop condition expression is malformed or names an unknown variable."""
