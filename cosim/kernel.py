"""The C macro step (``_kernel.c``): :class:`KernelFixedStep`, an :class:`~cosim.algorithm.Algorithm`.

The Python algorithms pay about three Python-to-C calls per FMU per step; the kernel
makes one call per macro step and loops over the FMUs in C, as ecos and libcosim do.
It covers FMI 2.0 co-simulation slaves joined by Real connections (gain, offset, delay,
decimation, Jacobi and Gauss-Seidel, hold): :func:`unsupported` says why a system is
not covered. Any other system runs on the Python algorithms, which have the same
semantics (``tests/test_kernel.py`` runs both and compares them bit for bit).

The shared library is compiled with the system C compiler (``$CC``, default ``cc``) on
first use into ``$XDG_CACHE_HOME/atvsim`` (default ``~/.cache/atvsim``), keyed by the
source's hash; :func:`main` compiles it ahead (``dev.py`` calls it at install).
Without a compiler, or with ``ATVSIM_KERNEL=0``, the Python path runs, and
``cosim.execution.make_algorithm`` says so in one log line.
"""

from __future__ import annotations

import ctypes
import hashlib
import logging
import os
import shlex
import subprocess
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path

from . import blackbox
from .algorithm import ONE_STEP, Coupling, FixedStep, Node, StepOutcome
from .errors import FmuCallError, StepFailedError
from .fmu import FmuPackage
from .slave import Fmi2Slave
from .system import Connection, Extrapolation, split_ref

log = logging.getLogger("cosim")

SOURCE = Path(__file__).with_name("_kernel.c")
_c_ll, _c_dbl_p = ctypes.c_longlong, ctypes.POINTER(ctypes.c_double)
#: no FMA contraction, so that results equal the Python path's bit for bit
CFLAGS = ("-O2", "-ffp-contract=off", "-shared", "-fPIC", "-std=c99")


class CNode(ctypes.Structure):
    """Mirror of ``atv_node`` in _kernel.c; field order and types must match."""

    _fields_ = [
        ("component", ctypes.c_void_p),
        ("do_step", ctypes.c_void_p),
        ("set_real", ctypes.c_void_p),
        ("get_real", ctypes.c_void_p),
        ("factor", _c_ll),
        ("n_in", _c_ll),
        ("in_vr", ctypes.POINTER(ctypes.c_uint)),
        ("in_val", _c_dbl_p),
        ("src_node", ctypes.POINTER(_c_ll)),
        ("src_pos", ctypes.POINTER(_c_ll)),
        ("gain", _c_dbl_p),
        ("offset", _c_dbl_p),
        ("delayed", ctypes.POINTER(ctypes.c_int)),
        ("n_out", _c_ll),
        ("out_vr", ctypes.POINTER(ctypes.c_uint)),
        ("published", _c_dbl_p),
        ("at_start", _c_dbl_p),
        ("pending", _c_dbl_p),
        ("pending_k", _c_ll),
        ("has_pending", ctypes.c_int),
        ("status", ctypes.c_int),
        ("failed_call", ctypes.c_int),
        ("box_id", ctypes.c_int),
    ]


CALL_NAMES = {1: "fmi2SetReal", 2: "fmi2DoStep", 3: "fmi2GetReal"}
_LIB: ctypes.CDLL | bool | None = None  # None: not tried yet; False: unavailable
_WHY_NOT = ""  # why the library is unavailable


def _cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "atvsim"


def compiler_command() -> list[str]:
    """The C compiler command: ``$CC`` split as a shell would (it may carry arguments,
    ``CC="ccache gcc"``, ``CC="gcc -O1"``), else ``cc``; as ``fmus.native`` splits it
    (the layers keep the two apart; ``tests/test_kernel.py`` checks they agree)."""
    return shlex.split(os.environ.get("CC", "").strip() or "cc")


def _compile(target: Path) -> None:
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=target.parent, suffix=".so")
    os.close(fd)
    cmd = [*compiler_command(), *CFLAGS, "-o", tmp, str(SOURCE)]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        if proc.returncode != 0:
            raise OSError(f"{' '.join(cmd)} failed: {proc.stderr.strip()}")
        os.replace(tmp, target)
    finally:
        Path(tmp).unlink(missing_ok=True)


def library_path() -> Path:
    """Where the compiled kernel of this source, compiler and flags is cached."""
    key = SOURCE.read_bytes() + " ".join((*compiler_command(), *CFLAGS)).encode()
    return _cache_dir() / f"kernel-{hashlib.sha256(key).hexdigest()[:16]}.so"


def unavailable_reason() -> str:
    """Why :func:`library` returned None ("" if it did not)."""
    return _WHY_NOT


def library() -> ctypes.CDLL | None:
    """The loaded kernel, compiling it on first use; None when unavailable."""
    global _LIB, _WHY_NOT
    if _LIB is None:
        _LIB = False
        if os.environ.get("ATVSIM_KERNEL", "1") == "0":
            _WHY_NOT = "ATVSIM_KERNEL=0"
            return None
        target = library_path()
        try:
            if not target.is_file():
                _compile(target)
            lib = ctypes.CDLL(str(target))
            lib.atv_step.argtypes = [
                ctypes.POINTER(CNode),
                _c_ll,
                _c_ll,
                ctypes.c_double,
                ctypes.c_double,
                ctypes.c_int,
                ctypes.c_void_p,
            ]
            lib.atv_step.restype = ctypes.c_int
            _LIB = lib
        except (OSError, subprocess.SubprocessError) as err:
            _WHY_NOT = f"the C kernel could not be built or loaded ({err})"
            # the one line, once per process, that says the fast path is off and why
            log.warning("%s: the Python algorithms run (same results, slower)", _WHY_NOT)
    return _LIB or None


def _array(ctype: type, values: list) -> ctypes.Array:
    return (ctype * max(len(values), 1))(*values)


def _fn_address(fn: object) -> int:
    return ctypes.cast(fn, ctypes.c_void_p).value or 0


class KernelPlan:
    """The ctypes nodes of one system, with every array they point to kept alive.

    Preconditions: every slave is an instantiated :class:`~cosim.slave.Fmi2Slave`; every
    link is Real -> Real (:func:`unsupported` is None). ``nodes[i]`` is the algorithm's
    i-th node in stepping order.
    """

    def __init__(self, py_nodes: Sequence[Node]) -> None:
        self._keep: list[object] = []
        self.count = len(py_nodes)
        self.nodes = (CNode * self.count)()
        for i, pn in enumerate(py_nodes):
            self._fill(self.nodes[i], pn)

    def _keep_array(self, ctype: type, values: list) -> ctypes.Array:
        arr = _array(ctype, values)
        self._keep.append(arr)
        return arr

    def _fill(self, node: CNode, pn: Node) -> None:
        slave = pn.slave
        node.component = slave.handle
        node.do_step = _fn_address(slave.raw_function("fmi2DoStep"))
        node.set_real = _fn_address(slave.raw_function("fmi2SetReal"))
        node.get_real = _fn_address(slave.raw_function("fmi2GetReal"))
        node.box_id = slave.box_id  # the component's index in the black box, if any
        node.factor = pn.factor
        links = pn.links
        node.n_in = len(links)
        in_vrs = list(pn.inputs.groups[0].vrs) if pn.inputs is not None else []
        node.in_vr = self._keep_array(ctypes.c_uint, in_vrs)
        node.in_val = self._keep_array(ctypes.c_double, [0.0] * len(links))
        node.src_node = self._keep_array(_c_ll, [link.source for link in links])
        node.src_pos = self._keep_array(_c_ll, [link.output for link in links])
        node.gain = self._keep_array(ctypes.c_double, [link.gain for link in links])
        node.offset = self._keep_array(ctypes.c_double, [link.offset for link in links])
        node.delayed = self._keep_array(ctypes.c_int, [int(link.delayed) for link in links])
        out_vrs = list(pn.outputs.groups[0].vrs) if pn.outputs is not None else []
        node.n_out = len(out_vrs)
        node.out_vr = self._keep_array(ctypes.c_uint, out_vrs)
        published = list(pn.published) if pn.outputs is not None else []
        node.published = self._keep_array(ctypes.c_double, published)
        node.at_start = self._keep_array(ctypes.c_double, published)
        node.pending = self._keep_array(ctypes.c_double, [0.0] * len(out_vrs))
        node.pending_k = 0
        node.has_pending = 0


def unsupported(
    packages: Mapping[str, FmuPackage], connections: Sequence[Connection], extrapolation: Extrapolation
) -> str | None:
    """Why the kernel does not cover a system, or None when it does."""
    for name, package in packages.items():
        if package.fmi_major != 2 or package.model_exchange:
            kind = "model exchange" if package.model_exchange else "co-simulation"
            return f"component '{name}' is FMI {package.fmi_major}.0 {kind}; the kernel runs FMI 2.0 CS"
    for conn in connections:
        for ref in (conn.source, conn.target):
            comp, var = split_ref(ref)
            kind = packages[comp].variables[var].kind
            if kind != "real":
                return f"connection '{conn}' joins {kind} variables; the C kernel moves Real values only"
    if connections and extrapolation == Extrapolation.LINEAR:
        return "linear extrapolation; the C kernel holds inputs"
    return None


class KernelFixedStep(FixedStep):
    """The fixed-step macro step in C, Jacobi or Gauss-Seidel: same results as the Python
    algorithms bit for bit. Initial propagation runs in Python; from the first step on,
    one call per macro step. Preconditions: :func:`unsupported` is None and
    :func:`library` is not None."""

    def __init__(self, gauss_seidel: bool) -> None:
        self.GAUSS_SEIDEL = gauss_seidel  # type: ignore[misc]
        self.description = f"{'Gauss-Seidel' if gauss_seidel else 'Jacobi'} fixed step (C kernel)"
        self.plan: KernelPlan | None = None

    def setup(self, coupling: Coupling) -> None:
        if not all(type(s) is Fmi2Slave for s in coupling.slaves):
            raise TypeError("the C kernel steps FMI 2.0 co-simulation slaves only")
        super().setup(coupling)

    def after_initialization(self) -> None:
        super().after_initialization()
        lib = library()
        if lib is None:
            raise RuntimeError(f"the C kernel is unavailable: {unavailable_reason()}")
        self._lib, self.plan = lib, KernelPlan(self.nodes)
        box = blackbox.current()  # a supervised run: the kernel marks each call in it
        self._box = box.address if box is not None else None

    def do_step(self, k: int) -> StepOutcome:
        """One base step from t(k) in C (``_kernel.c``): the outcome's ``steps`` is 1;
        statuses are handled here."""
        plan = self.plan
        worst = self._lib.atv_step(plan.nodes, plan.count, k, self.t0, self.h, self.GAUSS_SEIDEL, self._box)
        if worst == 0:
            return ONE_STEP
        t = self.t0 + k * self.h
        failures: list[FmuCallError] = []
        terminated: list[str] = []
        for cnode, node in zip(plan.nodes, self.nodes, strict=True):
            status = cnode.status
            if status == 0:
                continue
            slave = node.slave
            slave.time = t
            function = CALL_NAMES.get(cnode.failed_call, "fmi2DoStep")
            if status == 1:
                slave.check(status, function)  # logs the Warning
            elif status == 2 and function == "fmi2DoStep" and slave.terminate_requested():
                terminated.append(slave.name)
            elif status == 2:
                failures.append(slave.error(function, status, "Discard without a termination request"))
            else:
                failures.append(slave.error(function, status))
        if failures:
            raise StepFailedError(t, failures)
        return StepOutcome(1, tuple(terminated)) if terminated else ONE_STEP


def main() -> int:
    """Build the kernel now and say where it is, or why not (0 if ready, 1 if not)."""
    lib = library()
    if lib is None:
        print(f"C kernel unavailable: {unavailable_reason()}; the Python algorithms will run")
        return 1
    print(f"C kernel ready: {library_path()}")
    return 0
