"""The fixed-step co-simulation algorithm: move values along connections, step slaves.

Time is ``t = t0 + k*h`` with an integer macro-step counter ``k`` and base step ``h``.
A slave of decimation factor ``m`` steps at every ``k`` divisible by ``m``, over
``m*h``, with its inputs held over the step (zero-order hold).

Publication rule: a slave's outputs become visible to others at the end of its step
(``k + m``). Under Gauss-Seidel, a slave of factor 1 publishes at once, so the slaves
after it in the order see its fresh outputs in the same macro step; under Jacobi every
slave sees the values of the previous communication point. A connection with
``delay = true`` always reads the values published at the start of the macro step.

With ``extrapolation = "linear"``, a Real input fed by a source whose last publication
is older than the current time is extrapolated from the source's last two published
values; otherwise it is held.

Call order: ``FixedStepAlgorithm(...)`` -> ``initialize()`` (slaves in initialization
mode) -> ``after_initialization()`` -> ``do_step(k)`` for k = 0, 1, ...
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

from . import kernel
from .errors import FmuCallError, StepFailedError
from .slave import Accessor, Slave
from .system import Algorithm, Connection, Extrapolation, split_ref


@dataclass
class _Node:
    """A slave with its connected inputs and outputs and its published values."""

    slave: Slave
    factor: int
    inputs: Accessor | None = None
    outputs: Accessor | None = None
    # (input position, source node, source output position, gain, offset, delayed)
    links: list[tuple[int, int, int, float, float, bool]] = field(default_factory=list)
    linear: list[bool] = field(default_factory=list)
    published: list = field(default_factory=list)
    published_k: int = 0
    previous: list | None = None
    previous_k: int = 0
    at_start: list = field(default_factory=list)
    pending: list | None = None
    pending_k: int = 0
    #: (source node, position) per input when no link has a delay, a transform or
    #: extrapolation: the hot path copies values without arithmetic.
    plain_links: list[tuple[_Node, int]] | None = None


@dataclass(frozen=True)
class StepOutcome:
    """What one macro step produced: the components that asked to terminate."""

    terminated: tuple[str, ...] = ()


_NO_TERMINATION = StepOutcome()


class FixedStepAlgorithm:
    """Jacobi or Gauss-Seidel stepping of slaves with per-slave decimation.

    Args:
        slaves: name -> instantiated slave.
        factors: name -> decimation factor (>= 1).
        order: the Gauss-Seidel order (also used for initial propagation).
        connections: validated connections.
        t0, h: start time [s] and base step [s].
    """

    def __init__(
        self,
        slaves: dict[str, Slave],
        factors: dict[str, int],
        order: Sequence[str],
        connections: Sequence[Connection],
        t0: float,
        h: float,
        algorithm: Algorithm = Algorithm.JACOBI,
        extrapolation: Extrapolation = Extrapolation.HOLD,
    ) -> None:
        self.t0, self.h = t0, h
        self.gauss_seidel = algorithm == Algorithm.GAUSS_SEIDEL
        self.names = list(order)
        self.nodes = [_Node(slaves[n], factors[n]) for n in self.names]
        index = {n: i for i, n in enumerate(self.names)}
        out_names: list[list[str]] = [[] for _ in self.nodes]
        in_names: list[list[str]] = [[] for _ in self.nodes]
        for conn in connections:
            (sc, sv), (dc, dv) = split_ref(conn.source), split_ref(conn.target)
            s, d = index[sc], index[dc]
            if sv not in out_names[s]:
                out_names[s].append(sv)
            in_names[d].append(dv)
            gain = 1.0 if conn.gain is None else conn.gain
            offset = 0.0 if conn.offset is None else conn.offset
            link = (len(in_names[d]) - 1, s, out_names[s].index(sv), gain, offset, conn.delay)
            self.nodes[d].links.append(link)
            src_var = slaves[sc].package.variables[sv]
            self.nodes[d].linear.append(extrapolation == Extrapolation.LINEAR and src_var.kind == "real")
        for node, ins, outs in zip(self.nodes, in_names, out_names, strict=True):
            node.inputs = node.slave.accessor(ins) if ins else None
            node.outputs = node.slave.accessor(outs) if outs else None
        self._kernel_ok = (
            all(n.slave.fmi2 and not n.slave.package.model_exchange for n in self.nodes)
            and not any(any(n.linear) for n in self.nodes)
            and all(
                acc is None or all(g.name.endswith("Real") for g in acc.groups)
                for n in self.nodes
                for acc in (n.inputs, n.outputs)
            )
        )
        self.plan: kernel.KernelPlan | None = None
        for node in self.nodes:
            if not any(
                lin or g != 1.0 or o != 0.0 or dl
                for (_, _, _, g, o, dl), lin in zip(node.links, node.linear, strict=True)
            ):
                node.plain_links = [(self.nodes[s], pos) for _, s, pos, *_ in node.links]

    def time(self, k: int) -> float:
        """The time [s] of macro step ``k``: always from the counter, never accumulated."""
        return self.t0 + k * self.h

    def _input_values(self, node: _Node, k: int) -> list:
        if node.plain_links is not None:
            return [src.published[pos] for src, pos in node.plain_links]
        nodes = self.nodes
        values = []
        for (_, s, pos, gain, offset, delayed), linear in zip(node.links, node.linear, strict=True):
            src = nodes[s]
            v = (src.at_start if delayed else src.published)[pos]
            if linear and src.previous is not None and src.published_k < k:
                slope = (v - src.previous[pos]) / (src.published_k - src.previous_k)
                v = v + slope * (k - src.published_k)
            values.append(v * gain + offset if gain != 1.0 or offset != 0.0 else v)
        return values

    def _publish(self, node: _Node, values: list, k: int) -> None:
        node.previous, node.previous_k = node.published, node.published_k
        node.published, node.published_k = values, k

    def _propagate(self, k: int) -> None:
        """One pass in order: set each slave's inputs, then read its outputs."""
        for node in self.nodes:
            if node.outputs is not None:
                node.published, node.published_k = node.outputs.get(), k
            node.at_start = node.published
        for node in self.nodes:
            if node.inputs is not None:
                node.inputs.set(self._input_values(node, k))
            if node.outputs is not None:
                node.published = node.outputs.get()
            node.previous = None

    def initialize(self) -> None:
        """Propagate initial values while the slaves are in initialization mode."""
        self._propagate(0)

    def after_initialization(self) -> None:
        """Propagate again after exitInitializationMode, which may change outputs."""
        self._propagate(0)
        for node in self.nodes:
            node.at_start = node.published
        lib = kernel.library() if self._kernel_ok else None
        if lib is not None:
            self._lib, self.plan = lib, kernel.KernelPlan(self.nodes)

    def do_step(self, k: int) -> StepOutcome:
        """Step every slave due at macro step ``k`` from t(k); gather every failure."""
        if self.plan is not None:
            return self._kernel_step(k)
        t = self.t0 + k * self.h
        for node in self.nodes:
            if node.pending is not None and node.pending_k <= k:
                self._publish(node, node.pending, node.pending_k)
                node.pending = None
            node.at_start = node.published
        failures: list[FmuCallError] = []
        terminated: list[str] = []
        gauss_seidel, h = self.gauss_seidel, self.h
        for node in self.nodes:
            factor = node.factor
            if factor != 1 and k % factor:
                continue
            try:
                if node.inputs is not None:
                    node.inputs.set(self._input_values(node, k))
                if node.slave.do_step(t, factor * h):
                    terminated.append(node.slave.name)
                if node.outputs is not None:
                    values = node.outputs.get()
                    if gauss_seidel and factor == 1:
                        self._publish(node, values, k + 1)
                    else:
                        node.pending, node.pending_k = values, k + factor
            except FmuCallError as err:
                failures.append(err)
        if failures:
            raise StepFailedError(t, failures)
        return StepOutcome(tuple(terminated)) if terminated else _NO_TERMINATION

    def _kernel_step(self, k: int) -> StepOutcome:
        """The same macro step in C (``_kernel.c``); statuses are handled here."""
        plan = self.plan
        worst = self._lib.atv_step(plan.nodes, plan.count, k, self.t0, self.h, self.gauss_seidel)
        if worst == 0:
            return _NO_TERMINATION
        t = self.t0 + k * self.h
        failures: list[FmuCallError] = []
        terminated: list[str] = []
        for cnode, node in zip(plan.nodes, self.nodes, strict=True):
            status = cnode.status
            if status == 0:
                continue
            slave = node.slave
            slave.time = t
            function = kernel.CALL_NAMES.get(cnode.failed_call, "fmi2DoStep")
            if status == 1:
                slave._status(status, function)  # logs the Warning
            elif status == 2 and function == "fmi2DoStep" and slave._terminated():
                terminated.append(slave.name)
            elif status == 2:
                failures.append(slave._error(function, status, "Discard without a termination request"))
            else:
                failures.append(slave._error(function, status))
        if failures:
            raise StepFailedError(t, failures)
        return StepOutcome(tuple(terminated)) if terminated else _NO_TERMINATION
