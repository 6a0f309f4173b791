"""The C macro step (``_kernel.c``): compile once, load with ctypes, bind slaves to it.

The Python algorithm pays about three Python-to-C calls per FMU per step; the kernel
makes one call per macro step and loops over the FMUs in C, as ecos and libcosim do.
It covers FMI 2.0 slaves joined by Real connections (gain, offset, delay, decimation,
Jacobi and Gauss-Seidel, hold); any other system runs on the Python path, which has the
same semantics (``tests/test_kernel.py`` runs both and compares them).

The shared library is compiled with the system C compiler (``$CC``, default ``cc``) on
first use into ``$XDG_CACHE_HOME/atvsim`` (default ``~/.cache/atvsim``), keyed by the
source's hash. Without a compiler, or with ``ATVSIM_KERNEL=0``, the Python path runs.
"""

from __future__ import annotations

import ctypes
import hashlib
import logging
import os
import subprocess
import tempfile
from pathlib import Path

log = logging.getLogger("atvsim")

SOURCE = Path(__file__).with_name("_kernel.c")
_c_ll, _c_dbl_p = ctypes.c_longlong, ctypes.POINTER(ctypes.c_double)
#: no FMA contraction, so that results equal the Python path's bit for bit
CFLAGS = ("-O2", "-ffp-contract=off", "-shared", "-fPIC", "-std=c99")


class Node(ctypes.Structure):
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
    ]


CALL_NAMES = {1: "fmi2SetReal", 2: "fmi2DoStep", 3: "fmi2GetReal"}
_LIB: ctypes.CDLL | bool | None = None  # None: not tried yet; False: unavailable


def _cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "atvsim"


def _compile(target: Path) -> None:
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=target.parent, suffix=".so")
    os.close(fd)
    cc = os.environ.get("CC", "cc")
    cmd = [cc, *CFLAGS, "-o", tmp, str(SOURCE)]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        if proc.returncode != 0:
            raise OSError(f"{' '.join(cmd)} failed: {proc.stderr.strip()}")
        os.replace(tmp, target)
    finally:
        Path(tmp).unlink(missing_ok=True)


def library() -> ctypes.CDLL | None:
    """The loaded kernel, compiling it on first use; None when unavailable."""
    global _LIB
    if _LIB is None:
        _LIB = False
        if os.environ.get("ATVSIM_KERNEL", "1") == "0":
            return None
        key = SOURCE.read_bytes() + " ".join((os.environ.get("CC", "cc"), *CFLAGS)).encode()
        digest = hashlib.sha256(key).hexdigest()[:16]
        target = _cache_dir() / f"kernel-{digest}.so"
        try:
            if not target.is_file():
                _compile(target)
            lib = ctypes.CDLL(str(target))
            lib.atv_step.argtypes = [
                ctypes.POINTER(Node),
                _c_ll,
                _c_ll,
                ctypes.c_double,
                ctypes.c_double,
                ctypes.c_int,
            ]
            lib.atv_step.restype = ctypes.c_int
            _LIB = lib
        except (OSError, subprocess.SubprocessError) as err:
            log.debug("C kernel unavailable, using the Python path: %s", err)
    return _LIB or None


def _array(ctype: type, values: list) -> ctypes.Array:
    return (ctype * max(len(values), 1))(*values)


def _fn_address(fn: object) -> int:
    return ctypes.cast(fn, ctypes.c_void_p).value or 0


class KernelPlan:
    """The ctypes nodes of one system, with every array they point to kept alive.

    Preconditions: every slave is FMI 2.0 and instantiated; every link is Real -> Real.
    ``nodes[i]`` is the algorithm's i-th node in stepping order.
    """

    def __init__(self, py_nodes: list) -> None:
        self._keep: list[object] = []
        self.count = len(py_nodes)
        self.nodes = (Node * self.count)()
        for i, pn in enumerate(py_nodes):
            self._fill(self.nodes[i], pn)

    def _keep_array(self, ctype: type, values: list) -> ctypes.Array:
        arr = _array(ctype, values)
        self._keep.append(arr)
        return arr

    def _fill(self, node: Node, pn: object) -> None:
        fns = pn.slave._fns
        node.component = pn.slave.handle
        node.do_step = _fn_address(fns["fmi2DoStep"])
        node.set_real = _fn_address(fns["fmi2SetReal"])
        node.get_real = _fn_address(fns["fmi2GetReal"])
        node.factor = pn.factor
        links = pn.links
        node.n_in = len(links)
        in_vrs = list(pn.inputs.groups[0].vrs) if pn.inputs is not None else []
        node.in_vr = self._keep_array(ctypes.c_uint, in_vrs)
        node.in_val = self._keep_array(ctypes.c_double, [0.0] * len(links))
        node.src_node = self._keep_array(_c_ll, [src for _, src, *_ in links])
        node.src_pos = self._keep_array(_c_ll, [pos for _, _, pos, *_ in links])
        node.gain = self._keep_array(ctypes.c_double, [g for _, _, _, g, _, _ in links])
        node.offset = self._keep_array(ctypes.c_double, [o for _, _, _, _, o, _ in links])
        node.delayed = self._keep_array(ctypes.c_int, [int(d) for *_, d in links])
        out_vrs = list(pn.outputs.groups[0].vrs) if pn.outputs is not None else []
        node.n_out = len(out_vrs)
        node.out_vr = self._keep_array(ctypes.c_uint, out_vrs)
        published = list(pn.published) if pn.outputs is not None else []
        node.published = self._keep_array(ctypes.c_double, published)
        node.at_start = self._keep_array(ctypes.c_double, published)
        node.pending = self._keep_array(ctypes.c_double, [0.0] * len(out_vrs))
        node.pending_k = 0
        node.has_pending = 0
