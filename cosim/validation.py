"""Check a system against its FMUs before anything is instantiated.

Call order: ``validate_system(spec) -> ResolvedSystem``; it raises one
:class:`~cosim.errors.InvalidSystemError` listing *every* problem found, each naming the
file, component and variable. Nothing is instantiated here: FMUs are only opened and
their model descriptions read.
"""

from __future__ import annotations

import difflib
import fnmatch
import math
from collections import defaultdict
from dataclasses import dataclass, field, replace
from pathlib import Path

from .conditions import Condition
from .errors import ConditionError, Problems
from .fmu import FmuPackage, Variable, check_fmu, element_names
from .graph import algebraic_loops, stable_topological_order
from .system import Connection, CouplingScheme, SystemSpec, split_ref
from .units import conversion, unit_of

_STEP_TOL = 1e-9


@dataclass
class ResolvedSystem:
    """A validated system: the spec plus what the master derives from the FMUs.

    Attributes:
        packages: component name -> opened FMU.
        factors: component name -> its step as a multiple of the base step.
        n_steps: base steps from start to stop.
        record_every: base steps between two recorded rows.
        order: the Gauss-Seidel order of the components.
        recorded: the ``component.variable`` names to record, in column order.
        conditions: the parsed stop conditions.
        watched: the watched variables (``simulation.watch``).
    """

    spec: SystemSpec
    packages: dict[str, FmuPackage]
    factors: dict[str, int]
    n_steps: int
    record_every: int
    order: list[str]
    recorded: list[str]
    conditions: list[Condition] = field(default_factory=list)
    #: the spec's connections, those between convertible units with the conversion as
    #: their gain and offset: what the algorithms move values along
    connections: list[Connection] = field(default_factory=list)
    #: ``simulation.watch``'s variables, each once, in its order
    watched: list[str] = field(default_factory=list)
    #: the algebraic loops (each a cycle ``[a, b, ..., a]`` of ``component.variable``) that
    #: the Jacobi coupling steps with every connection read one communication step late;
    #: always empty under Gauss-Seidel, where a loop is refused
    loops: list[list[str]] = field(default_factory=list)

    def variable(self, ref: str) -> Variable:
        comp, var = split_ref(ref)
        return self.packages[comp].variables[var]


class _Checker(Problems):
    """The system's problems (:class:`~cosim.errors.Problems`) and what is learnt on the way."""

    def __init__(self, spec: SystemSpec) -> None:
        super().__init__(spec.source or "<system>")
        self.spec = spec
        self.packages: dict[str, FmuPackage] = {}
        #: (source, target) -> (gain, offset) converting the source's unit to the target's
        self.conversions: dict[tuple[str, str], tuple[float, float]] = {}
        #: the algebraic loops a Jacobi coupling steps (each a named cycle): see loops_and_order
        self.loops: list[list[str]] = []
        #: input profile index -> (gain, offset) converting its values to its target's unit
        self.input_conversions: dict[int, tuple[float, float]] = {}

    def multiple(self, value: float, what: str, where: str) -> int:
        base = self.spec.simulation.step
        ratio = value / base
        n = round(ratio)
        if n < 1 or abs(ratio - n) > _STEP_TOL * max(1.0, ratio):
            self.add(where, f"{what} {value:g} s is not an integer multiple of the base step {base:g} s")
            return max(n, 1)
        return n

    def resolve(self, ref: str, where: str) -> tuple[str, Variable] | None:
        try:
            comp, var = split_ref(ref)
        except ValueError as err:
            self.add(where, str(err))
            return None
        if comp not in self.packages:
            known = {c.name for c in self.spec.components}
            if comp not in known:
                self.add(where, f"component '{comp}' does not exist (components: {', '.join(sorted(known))})")
            return None  # an unusable FMU was reported already
        variables = self.packages[comp].variables
        shape = self.packages[comp].arrays.get(var)
        if shape is not None:
            self.add(
                where,
                f"'{ref}' is an array of shape {shape}; connect, drive or watch its elements "
                f"'{var}[1]'...'{element_names(var, shape)[-1]}' one by one",
            )
            return None
        if var not in variables:
            close = difflib.get_close_matches(var, list(variables), n=5, cutoff=0.6)
            close += [v for v in fnmatch.filter(variables, f"*{var[:3]}*") if v not in close][
                : 5 - len(close)
            ]
            if close:
                hint = f"; similar: {', '.join(close)}"
            elif len(variables) <= 12:
                hint = f"; its variables: {', '.join(variables)}"
            else:
                hint = f"; `atvsim info` on its FMU lists its {len(variables)} variables"
            self.add(where, f"component '{comp}' has no variable '{var}'{hint}")
            return None
        return comp, variables[var]

    # ----------------------------------------------------------------- components
    def components(self) -> dict[str, int]:
        factors: dict[str, int] = {}
        seen: set[str] = set()
        for c in self.spec.components:
            where = f"component '{c.name}'"
            if c.name in seen:
                self.add(where, "the name is used twice; component names must be unique")
            seen.add(c.name)
            if not c.name or "." in c.name:
                self.add(where, "a component name must be non-empty and contain no '.'")
            package, problems = check_fmu(Path(c.fmu), f"{self.source}: {where}")
            self.extend(problems)
            if package is not None:
                self.packages[c.name] = package
                self.start_values(c.name, package, c.parameters, parameters=True)
                self.start_values(c.name, package, c.start, parameters=False)
            factors[c.name] = 1 if c.step is None else self.multiple(c.step, "the step", where)
        return factors

    def start_values(self, comp: str, package: FmuPackage, values: dict, parameters: bool) -> None:
        table = "parameters" if parameters else "start"
        for name, value in values.items():
            where = f"component '{comp}', {table}.{name}"
            try:
                scalars = package.scalar_values({name: value})
            except ValueError as err:
                self.add(where, str(err))
                continue
            for element, element_value in scalars.items():
                self.start_value(package, element, element_value, parameters, where)

    def start_value(
        self, package: FmuPackage, name: str, value: object, parameters: bool, where: str
    ) -> None:
        """Check one scalar start value (an array's elements one by one)."""
        if name in package.structural:
            self.add(
                where,
                f"'{name}' is a structural parameter that array sizes depend on; atvsim runs "
                "an FMU at its declared sizes (it does not use FMI 3.0 configuration mode), "
                "so leave it at its start value",
            )
            return
        var = package.variables.get(name)
        if var is None:
            self.add(where, f"the FMU '{package.path.name}' has no variable '{name}'")
            return
        if not _value_fits(var, value):
            self.add(where, f"{value!r} does not fit the variable's type {var.type}")
        elif isinstance(value, float) and not math.isfinite(value):
            self.add(where, f"{value!r} is not a finite number: give '{name}' a finite value")
        elif var.kind in ("real", "int") and not _in_range(var, value):
            lo = "-inf" if var.minimum is None else f"{var.minimum:g}"
            hi = "inf" if var.maximum is None else f"{var.maximum:g}"
            self.add(where, f"{value!r} is outside the variable's range [{lo}, {hi}] (its FMU's min and max)")
        if parameters and var.causality not in ("parameter", "structuralParameter"):
            self.add(
                where,
                f"'{name}' has causality '{var.causality}', not 'parameter'; "
                "set it under 'start' if it is settable",
            )
        elif not parameters and not _start_settable(var):
            self.add(
                where,
                f"'{name}' (causality '{var.causality}', variability "
                f"'{var.variability}', initial '{var.initial}') cannot be given a "
                "start value; settable are inputs and variables with initial exact or approx",
            )

    # ----------------------------------------------------------------- simulation
    def simulation(self) -> tuple[int, int]:
        sim = self.spec.simulation
        if sim.stop <= sim.start:
            self.add("simulation.stop", f"stop time {sim.stop:g} s must be after start time {sim.start:g} s")
            return 0, 1
        n_steps = self.multiple(sim.stop - sim.start, "the duration (stop - start)", "simulation.stop")
        interval = self.spec.record.interval
        every = 1 if interval is None else self.multiple(interval, "the record interval", "record.interval")
        return n_steps, every

    # ----------------------------------------------------------------- connections
    def connections(self) -> None:
        sources: dict[str, list[str]] = defaultdict(list)
        for i, conn in enumerate(self.spec.connections):
            where = f"connections[{i}] '{conn}'"
            src = self.resolve(conn.source, where)
            dst = self.resolve(conn.target, where)
            sources[conn.target].append(f"connection '{conn}'")
            if src is not None and dst is not None:
                self.connection_types(conn, src[1], dst[1], where)
                if not conn.has_transform and src[1].unit != dst[1].unit and src[1].unit and dst[1].unit:
                    self.unit_conversion(conn, src, dst, where)
        for i, profile in enumerate(self.spec.inputs):
            where = f"inputs[{i}] '{profile.target}'"
            dst = self.resolve(profile.target, where)
            sources[profile.target].append(f"input profile inputs[{i}]")
            if dst is not None:
                if dst[1].causality != "input":
                    self.add(
                        where,
                        f"'{profile.target}' has causality '{dst[1].causality}'; "
                        "an input profile must drive an input",
                    )
                if dst[1].kind not in ("real", "int"):
                    self.add(where, f"'{profile.target}' is {dst[1].type}; profiles drive numeric inputs")
                elif profile.unit is not None:
                    self.profile_unit(i, profile.unit, dst, where)
        for target, srcs in sources.items():
            if len(srcs) > 1:
                self.add(
                    f"input '{target}'",
                    f"has {len(srcs)} sources ({'; '.join(srcs)}); an input takes exactly one",
                )

    def connection_types(self, conn: Connection, src: Variable, dst: Variable, where: str) -> None:
        if src.causality != "output":
            self.add(
                where,
                f"source '{conn.source}' has causality '{src.causality}'; "
                "a connection must start at an output",
            )
        if dst.causality != "input":
            self.add(
                where,
                f"target '{conn.target}' has causality '{dst.causality}'; a connection must end at an input",
            )
        if src.kind is None or dst.kind is None or (src.kind == "string" and dst.kind != "string"):
            if src.kind != dst.kind:
                self.add(where, f"type mismatch: {src.type} -> {dst.type}")
            return
        if conn.has_transform:
            if src.kind not in ("real", "int") or dst.kind != "real":
                self.add(
                    where,
                    f"a gain/offset needs a numeric source and a Real target, not {src.type} -> {dst.type}",
                )
        else:
            if src.kind != dst.kind:
                self.add(
                    where,
                    f"type mismatch: {src.type} -> {dst.type}; connect equal types "
                    "or add a gain to convert a number to Real",
                )

    def unit_conversion(
        self, conn: Connection, src: tuple[str, Variable], dst: tuple[str, Variable], where: str
    ) -> None:
        """A connection between differing units: converted when they measure the same
        quantity (FMI BaseUnits, or cosim.units.KNOWN), else refused."""
        a, b = unit_of(src[1].unit, self.packages[src[0]]), unit_of(dst[1].unit, self.packages[dst[0]])
        factors = None if a is None or b is None else conversion(a, b)
        if factors is not None:
            self.conversions[(conn.source, conn.target)] = factors
            return
        if a is None or b is None:
            unknown = " and ".join(f"'{n}'" for u, n in ((a, src[1].unit), (b, dst[1].unit)) if u is None)
            why = f"{unknown} has no BaseUnit in its FMU and is not one atvsim knows (cosim/units.py)"
        else:
            why = f"'{a.name}' is {a.dimension()} and '{b.name}' is {b.dimension()}"
        self.add(
            where,
            f"unit mismatch: '{src[1].unit}' -> '{dst[1].unit}' cannot be converted ({why}); "
            "add gain/offset to convert (any transform accepts the units as given)",
        )

    def profile_unit(self, i: int, unit: str, dst: tuple[str, Variable], where: str) -> None:
        """An input profile's values in ``unit``: refused unless ``unit`` has the dimension
        of the target's unit; converted into it (:attr:`input_conversions`) when it differs."""
        comp, var = dst
        a = unit_of(unit, self.packages[comp])
        if a is None:
            self.add(
                where, f"the unit '{unit}' is not defined in the FMU nor one atvsim knows (cosim/units.py)"
            )
            return
        b = unit_of(var.unit, self.packages[comp])
        if b is None:  # the target declares no unit (or one of its own without a BaseUnit)
            return
        factors = conversion(a, b)
        if factors is None:
            self.add(
                where,
                f"the profile's unit '{unit}' is {a.dimension()}, but '{comp}.{var.name}' is in "
                f"'{var.unit}', {b.dimension()}: give its values in '{var.unit}' or a unit of its dimension",
            )
        elif factors != (1.0, 0.0):
            self.input_conversions[i] = factors

    # ----------------------------------------------------------------- structure
    def loops_and_order(self) -> list[str]:
        names = [c.name for c in self.spec.components if c.name in self.packages]
        var_edges: dict[str, list[str]] = defaultdict(list)
        comp_edges: dict[str, set[str]] = defaultdict(set)
        for comp in names:
            for out, ins in self.packages[comp].feedthrough.items():
                for i in ins:
                    var_edges[f"{comp}.{i}"].append(f"{comp}.{out}")
        for conn in self.spec.connections:
            if conn.delay:
                continue
            try:
                (sc, _), (dc, dv) = split_ref(conn.source), split_ref(conn.target)
            except ValueError:
                continue
            if sc not in self.packages or dc not in self.packages:
                continue
            var_edges[conn.source].append(conn.target)
            if any(dv in ins for ins in self.packages[dc].feedthrough.values()):
                comp_edges[sc].add(dc)
        nodes = sorted(set(var_edges) | {n for v in var_edges.values() for n in v})
        loops = algebraic_loops(nodes, var_edges)
        if self.spec.simulation.algorithm == CouplingScheme.JACOBI:
            # Jacobi reads every connection at the previous communication point, so a
            # cycle of feedthrough is no equation to solve: it steps as libcosim's does.
            self.loops = loops
        else:
            for cycle in loops:
                self.add(
                    "connections",
                    f"algebraic loop: {' -> '.join(cycle)}; Gauss-Seidel cannot order it. Couple "
                    "with Jacobi, where every connection reads the previous communication point "
                    '(simulation.algorithm = "jacobi"; for an SSP, atvsim run --algorithm jacobi), '
                    "or put 'delay = true' on one of its connections",
                )
        return stable_topological_order(names, comp_edges)

    def recorded(self) -> list[str]:
        out: list[str] = []
        seen: set[str] = set()
        for pattern in self.spec.record.variables:
            if self._names_a_variable(pattern):  # an exact name, brackets and all: 'p_Crane.e[1]'
                out.extend([pattern] if pattern not in out else [])
                continue
            wildcard = any(ch in pattern for ch in "*?[")
            hits = []
            for comp in (c.name for c in self.spec.components if c.name in self.packages):
                for var in self.packages[comp].variables.values():
                    ref = f"{comp}.{var.name}"
                    if var.kind is None or (wildcard and var.causality != "output"):
                        continue
                    if fnmatch.fnmatchcase(ref, pattern) or (pattern == "*" and wildcard):
                        hits.append(ref)
            # A wildcard may match nothing (a pattern shared by systems with and without a
            # component); an exact name must exist.
            if not hits and not wildcard and len(self.packages) == len(self.spec.components):
                self.add(
                    f"record.variables '{pattern}'",
                    "matches no variable (wildcards match outputs; name other variables exactly)",
                )
            fresh = [h for h in hits if h not in seen]  # a set: 200 000 outputs stay linear
            seen.update(fresh)
            out.extend(fresh)
        return out

    def _names_a_variable(self, ref: str) -> bool:
        comp, _, var = ref.partition(".")
        package = self.packages.get(comp)
        return package is not None and var in package.variables and package.variables[var].kind is not None

    def watched(self) -> list[str]:
        out: list[str] = []
        for i, ref in enumerate(self.spec.simulation.watch):
            if self.resolve(ref, f"simulation.watch[{i}] '{ref}'") is not None and ref not in out:
                out.append(ref)
        return out

    def conditions(self) -> list[Condition]:
        result = []
        for i, text in enumerate(self.spec.simulation.stop_when):
            where = f"simulation.stop_when[{i}]"
            try:
                cond = Condition.parse(text)
            except ConditionError as err:
                self.add(where, str(err))
                continue
            for name in cond.names:
                self.resolve(name, f"{where} '{text}'")
            result.append(cond)
        return result


def _value_fits(var: Variable, value: object) -> bool:
    if var.kind == "real":
        return isinstance(value, int | float) and not isinstance(value, bool)
    if var.kind == "int":
        return isinstance(value, int) and not isinstance(value, bool)
    if var.kind == "bool":
        return isinstance(value, bool)
    if var.kind == "string":
        return isinstance(value, str)
    return False


def _in_range(var: Variable, value: object) -> bool:
    v = float(value)  # type: ignore[arg-type]
    if v != v:  # NaN is in no range
        return var.minimum is None and var.maximum is None and var.kind == "real"
    return (var.minimum is None or v >= var.minimum) and (var.maximum is None or v <= var.maximum)


def _start_settable(var: Variable) -> bool:
    if var.variability == "constant" or var.causality in ("independent", "calculatedParameter"):
        return False
    if var.causality in ("input", "parameter"):
        return True
    return var.initial in ("exact", "approx")


def validate_system(spec: SystemSpec) -> ResolvedSystem:
    """Check ``spec`` against its FMUs; raise one error listing every problem."""
    checker = _Checker(spec)
    factors = checker.components()
    n_steps, every = checker.simulation()
    checker.connections()
    order = checker.loops_and_order()
    recorded = checker.recorded()
    conditions = checker.conditions()
    watched = checker.watched()
    checker.raise_if_any()
    connections = []
    for c in spec.connections:  # a unit conversion becomes the connection's gain and offset
        gain_offset = checker.conversions.get((c.source, c.target))
        connections.append(
            c if gain_offset is None else replace(c, gain=gain_offset[0], offset=gain_offset[1])
        )
    if checker.input_conversions:  # a profile's unit becomes its target's
        inputs = [
            p
            if (gain_offset := checker.input_conversions.get(i)) is None
            else replace(p, values=tuple(gain_offset[0] * v + gain_offset[1] for v in p.values), unit=None)
            for i, p in enumerate(spec.inputs)
        ]
        spec = replace(spec, inputs=inputs)
    return ResolvedSystem(
        spec,
        checker.packages,
        factors,
        n_steps,
        every,
        order,
        recorded,
        conditions,
        connections,
        watched,
        checker.loops,
    )
