"""The black box of a supervised run: which FMI call of which component was under way,
at which time, kept where the process that dies cannot take it with it.

``atvsim run`` runs the simulation in a child process (``atvsim.supervise``). The parent
makes a small file (:func:`create`) and names it to the child in ``ATVSIM_BLACK_BOX``;
the child maps it (:func:`install`, from ``atvsim.cli``) and, before each FMI call,
writes the component, the function and the simulation time into it, then clears the
"in a call" flag when the call returns. The mapping is shared with the OS's page
cache, so what the child wrote is in the file even when an FMU's ``exit()``,
``abort()`` or a segmentation fault ends it the next instant; the parent reads it
(:func:`read`) and says what the child could not.

Writers: the Python slaves (:mod:`cosim.slave`, through :meth:`BlackBox.wrap`) and the
C kernel (``_kernel.c`` writes the same :class:`Box` through a pointer). The cost is a
few stores per call (``benchmarks/bench_master.py`` measures it).

Layout of the file (:data:`SIZE` bytes): :data:`MAGIC`, the :class:`Box` at offset 8,
and from :data:`NAMES_AT` a length-prefixed JSON object ``{"components": [...],
"functions": [...]}`` that the indices of the box refer to. ``functions`` starts with
:data:`KERNEL_CALLS`, the kernel's call numbers.

In-process runs (``cosim.simulate``, campaigns' workers) have no black box: :func:`current`
is None and nothing is written.
"""

from __future__ import annotations

import ctypes
import json
import math
import mmap
import os
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

#: the environment variable naming the black box file to the child
ENV = "ATVSIM_BLACK_BOX"
#: the environment variable giving the child its supervisor's PID (named as the holder of
#: the output folder: the process the user started)
SUPERVISOR_ENV = "ATVSIM_SUPERVISOR"
MAGIC = b"ATVBBX01"
SIZE = 1 << 16
NAMES_AT = 64
#: the function names of the C kernel's call numbers (``CALL_*`` in ``_kernel.c``)
KERNEL_CALLS = ("", "fmi2SetReal", "fmi2DoStep", "fmi2GetReal")


class Box(ctypes.Structure):
    """What the child writes before each FMI call (mirrored by ``atv_box`` in _kernel.c)."""

    _fields_ = [
        ("state", ctypes.c_int),  #: 1 while an FMI call is under way, 0 between calls
        ("component", ctypes.c_int),  #: index into the names' components; -1 before any call
        ("call", ctypes.c_int),  #: index into the names' functions
        ("ended", ctypes.c_int),  #: 1 once the child ends by itself, with ``code``
        ("time", ctypes.c_double),  #: the simulation time of the call [s]
        ("k", ctypes.c_longlong),  #: the step counter when the step under way began
        ("code", ctypes.c_int),  #: the child's own exit code (with ``ended``)
        ("calls", ctypes.c_int),  #: 1 once any FMI call began
        ("stepping", ctypes.c_int),  #: 1 while a macro step is under way (the step counter ``k``'s)
        ("_pad", ctypes.c_int),
    ]


class BlackBox:
    """The child's side: the mapped file and the names its indices refer to."""

    def __init__(self, path: Path | str) -> None:
        fd = os.open(path, os.O_RDWR)
        try:
            self._map = mmap.mmap(fd, SIZE)
        finally:
            os.close(fd)
        if self._map[:8] != MAGIC:
            raise ValueError(f"{path}: not an atvsim black box")
        self.box = Box.from_buffer(self._map, 8)
        self.box.component = -1
        self.box.k = -1
        self.components: list[str] = []
        self.functions: list[str] = list(KERNEL_CALLS)
        self._ids: dict[str, int] = {f: i for i, f in enumerate(self.functions) if f}
        #: the time of a call made before the component knows one (instantiation)
        self.t0 = 0.0
        self._write_names()

    @property
    def address(self) -> int:
        """The address of :attr:`box` in this process, for the C kernel."""
        return ctypes.addressof(self.box)

    def _write_names(self) -> None:
        data = json.dumps({"components": self.components, "functions": self.functions}).encode()
        if NAMES_AT + 4 + len(data) > SIZE:  # thousands of components: the indices still say it
            return
        self._map[NAMES_AT + 4 : NAMES_AT + 4 + len(data)] = data
        self._map[NAMES_AT : NAMES_AT + 4] = len(data).to_bytes(4, "little")

    def component_id(self, name: str) -> int:
        self.components.append(name)
        self._write_names()
        return len(self.components) - 1

    def function_id(self, name: str) -> int:
        fid = self._ids.get(name)
        if fid is None:
            self.functions.append(name)
            fid = self._ids[name] = len(self.functions) - 1
            self._write_names()
        return fid

    def enter(self, component: int, function: int, t: float | None) -> None:
        box = self.box
        box.component, box.call = component, function
        box.time = self.t0 if t is None else t
        box.state = box.calls = 1

    def leave(self) -> None:
        self.box.state = 0

    def wrap(self, component: int, function: str, fn: Callable, time: Callable[[], float | None]) -> Callable:
        """``fn`` (an FMI function) marked in the box around each call; ``time()``: the
        component's simulation time then."""
        fid = self.function_id(function)
        enter, box = self.enter, self.box

        def boxed(*args: Any) -> Any:
            enter(component, fid, time())
            try:
                return fn(*args)
            finally:
                box.state = 0

        return boxed

    def ended(self, code: int) -> None:
        """The child ends by itself with ``code``: its outputs are its own."""
        self.box.code = code
        self.box.ended = 1


_CURRENT: BlackBox | None = None
_SUPERVISOR: int | None = None


def current() -> BlackBox | None:
    """This process's black box, when it runs under a supervisor; else None."""
    return _CURRENT


def supervisor_pid() -> int | None:
    """The PID of the supervising process, when there is one."""
    return _SUPERVISOR


def use(box: BlackBox | None) -> BlackBox | None:
    """Make ``box`` this process's black box (None: none); the one before. For a benchmark
    or a test that measures a supervised run's cost in process."""
    global _CURRENT
    previous, _CURRENT = _CURRENT, box
    return previous


def install() -> BlackBox | None:
    """Map the black box named by ``ATVSIM_BLACK_BOX``, if any, as :func:`current`. The
    variables are taken out of the environment, so that no process this one starts (a
    compiler) writes into it."""
    global _CURRENT, _SUPERVISOR
    path = os.environ.pop(ENV, None)
    supervisor = os.environ.pop(SUPERVISOR_ENV, None)
    if path:
        _CURRENT = BlackBox(path)
        _SUPERVISOR = int(supervisor) if supervisor and supervisor.isdigit() else None
    return _CURRENT


def mark_ended(code: int) -> None:
    """Say in the black box (if any) that this process ends by itself with ``code``."""
    if _CURRENT is not None:
        _CURRENT.ended(code)


# ---------------------------------------------------------------------- the parent's side
def create() -> Path:
    """A new, empty black box file (the parent's); remove it when the child is gone."""
    fd, name = tempfile.mkstemp(prefix="atvsim-blackbox-")
    try:
        os.ftruncate(fd, SIZE)
        os.pwrite(fd, MAGIC, 0)
    finally:
        os.close(fd)
    return Path(name)


@dataclass(frozen=True)
class Record:
    """What the black box says after the child is gone."""

    in_call: bool  #: an FMI call was under way
    any_call: bool  #: some FMI call had begun
    component: str | None
    function: str | None
    time: float
    steps: int
    stepping: bool  #: a macro step was under way
    ended: bool
    code: int


def read(path: Path | str) -> Record:
    data = Path(path).read_bytes()
    box = Box.from_buffer_copy(data[8 : 8 + ctypes.sizeof(Box)])
    n = int.from_bytes(data[NAMES_AT : NAMES_AT + 4], "little")
    try:
        names = json.loads(data[NAMES_AT + 4 : NAMES_AT + 4 + n]) if n else {}
    except ValueError:
        names = {}
    components, functions = names.get("components", []), names.get("functions", list(KERNEL_CALLS))
    comp = box.component
    component = components[comp] if 0 <= comp < len(components) else (f"#{comp}" if comp >= 0 else None)
    function = functions[box.call] if 0 <= box.call < len(functions) else None
    return Record(
        in_call=bool(box.state),
        any_call=bool(box.calls),
        component=component,
        function=function or None,
        time=box.time if math.isfinite(box.time) else 0.0,
        steps=max(int(box.k), 0),
        stepping=bool(box.stepping),
        ended=bool(box.ended),
        code=int(box.code),
    )
