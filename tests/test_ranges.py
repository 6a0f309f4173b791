"""One source for every parameter's range (issue 23 §2): the model, its FMU and the
master agree at every edge.

For every parameter of the WSM, controller, sensor and estimator FMUs, at both ends of its range:
the edge is accepted and one step past it (``math.nextafter``; for integers 1) refused,
alike by

- the Python model (``problems()`` of the parameters the FMU runs with),
- the real C FMU (FMPy's ``FMU2Slave``: instantiate, set the value, initialise),
- the master's validation (``cosim.validate_system``), and
- the application's check before a run (``fmus/*/build.py`` ``parameter_problems``,
  which ``atvsim`` scenarios and campaigns use).

Where a rule between parameters would bind at an edge (``steer_margin < llt_limit``, the
network's LLTs ascending, a sensor's latency * rate), the case sets the other parameters
so that it does not: each
edge is tested as a range, in use. The rules themselves are tested apart, by the model,
the FMU and the application (the master cannot know them).

The plant's parameters (``plant_exudyn.interface.RANGES``) the same way, against the
plant's own check (``FlatPlant.params``, no Exudyn model built), the master and the
application, and a handful of edges on the real plant FMUs (FMI 2.0 and 3.0). Last, the
command line: ``atvsim validate``, ``run``, ``campaign plan`` and ``campaign run`` refuse
an out-of-range parameter with exit 3 before anything runs.
"""

from __future__ import annotations

import contextlib
import math
import re
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, defaultCallbacks, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

from controllers import estimator, indicator, limiter, sampling, sensors, wsm
from controllers.ranges import Range
from cosim import ComponentSpec, InvalidSystemError, SimulationSpec, SystemSpec, validate_system
from fmus.catalog import parameter_problems as catalog_problems
from fmus.catalog import standard_fmu
from fmus.controller import build as controller_build
from fmus.ctable import VEHICLE_PARAMETERS, Var
from fmus.estimator import build as estimator_build
from fmus.sensors import build as sensors_build
from fmus.wsm import build as wsm_build
from plant_exudyn.errors import PlantParameterError
from plant_exudyn.interface import (
    INTEGER_PARAMETERS,
    MORPHOLOGY_DEFAULT,
    PATCH_PARAMETERS,
    REAL_PARAMETERS,
    FlatPlant,
    parameter_types,
)
from plant_exudyn.interface import RANGES as PLANT_RANGES

pytestmark = pytest.mark.compiler

BUILDS = {
    "wsm": wsm_build,
    "controller": controller_build,
    "sensors": sensors_build,
    "estimator": estimator_build,
}
#: the vehicle's and the ground classes' parameters are the WSM's and the controller's
INDICATOR_FMUS = ("wsm", "controller")
#: each FMU's parameters at least (so that no table is silently left out)
MIN_PARAMETERS = {"wsm": 120, "controller": 120, "sensors": 50, "estimator": 15}


def _parameters(name: str) -> list[Var]:
    return [v for v in BUILDS[name].MODEL.variables if v.causality == "parameter"]


def _starts(name: str) -> dict[str, Any]:
    return dict(BUILDS[name]._default_starts())


# ------------------------------------------------------------------ the one source


CLASS_VARIABLE = re.compile(r"class_(C|S|n_load|load_llt|load_C|load_S)_(\d+)(?:_(\d+))?")


def _class_slot(name: str) -> tuple[str, int, int | None] | None:
    """(field, class k, network point j or None) of a class variable, else None."""
    match = CLASS_VARIABLE.fullmatch(name)
    if match is None:
        return None
    field, k, j = match.groups()
    return field, int(k), None if j is None else int(j)


def _model_range(fmu: str, name: str) -> Range:
    """The controllers/ range record an FMU parameter's range must come from."""
    if fmu == "sensors":
        return {**sensors.RANGES, "seed": sensors.SEED}[name]
    if fmu == "estimator":
        return estimator.RANGES[name]
    if name in sampling.RANGES:  # a sampled device's own (the WSM's and the controller's)
        return sampling.RANGES[name]
    if name in {n for n, _, _ in VEHICLE_PARAMETERS}:
        return wsm.RANGES[name]
    if name == "n_classes":
        return indicator.N_CLASSES
    slot = _class_slot(name)
    if slot is not None:
        return indicator.CLASS_RANGES[slot[0]]
    return (indicator.RANGES if fmu == "wsm" else limiter.RANGES)[name]


@pytest.mark.parametrize("fmu", BUILDS)
def test_every_parameter_has_the_range_of_its_model_table(fmu):
    """Each FMU parameter's min, max and unit are those of the model's Range record, and
    every Range of the model is some FMU parameter's (none is left unused)."""
    used = set()
    for var in _parameters(fmu):
        rng = _model_range(fmu, var.name)
        used.add(id(rng))
        assert (var.lo, var.hi) == (rng.lo, rng.hi), var.name
        assert (var.unit or "1") == rng.unit and (var.type == "Integer") == rng.integer, var.name
    if fmu == "sensors":
        tables = [sensors.RANGES, {"seed": sensors.SEED}]
    elif fmu == "estimator":
        tables = [estimator.RANGES]
    else:
        tables = [wsm.RANGES, indicator.CLASS_RANGES, {"n": indicator.N_CLASSES}, sampling.RANGES]
        tables.append(indicator.RANGES if fmu == "wsm" else limiter.RANGES)
    unused = [n for t in tables for n, r in t.items() if id(r) not in used and n not in ("C", "S")]
    assert unused == []  # the vehicle's C and S are the classes' (same records)


@pytest.mark.parametrize("fmu", BUILDS)
def test_the_model_description_writes_the_table_ranges(fmu):
    md = read_model_description(str(standard_fmu(fmu)))
    declared = {v.name: v for v in md.modelVariables if v.causality == "parameter"}
    for var in _parameters(fmu):
        assert (float(declared[var.name].min), float(declared[var.name].max)) == (var.lo, var.hi), var.name


def test_defaults_and_learnt_files_are_inside_the_ranges():
    for path in [wsm_build.DEFAULT_PARAMETERS, *sorted(wsm_build.VEHICLE_DIR.glob("*.json"))]:
        params = indicator.load_params(path)  # load_params refuses any problem
        assert params.problems() == [], path
        assert limiter.LimiterParams(indicator=params).problems() == [], path
        for fmu in INDICATOR_FMUS:
            build = BUILDS[fmu]
            starts = build.start_values(params if fmu == "wsm" else limiter.LimiterParams(indicator=params))
            assert build.parameter_problems(starts) == [], (path, fmu)


def test_every_sensor_preset_is_inside_the_ranges():
    for name in sensors.PRESETS:
        assert sensors_build.parameter_problems(sensors_build.preset_values(name, seed=2**31 - 1)) == [], name


# ------------------------------------------------------------------ the edges


@dataclass(frozen=True, eq=False)
class Case:
    """One value of one parameter, with the other parameters it needs (``context``)."""

    fmu: str
    name: str
    value: float | int
    context: dict[str, Any]
    edge: str  # "lo", "hi", "below lo", "above hi"
    used: bool = True  # the Python model holds the parameter (a used class slot)

    @property
    def valid(self) -> bool:
        return self.edge in ("lo", "hi")

    def __str__(self) -> str:
        return f"{self.fmu}.{self.name} = {self.value!r} ({self.edge})"


#: network points that ascend and leave 1 free, for a class whose points are in use
ASCENDING = (0.25, 0.5, 0.75)


def _context(fmu: str, name: str, edge: str) -> tuple[dict[str, Any], bool]:
    """The other parameters' values that put ``name`` in use with no rule binding at
    ``edge``, and whether the Python model then holds ``name``."""
    ctx: dict[str, Any] = {}
    used = True
    slot = _class_slot(name)
    if slot is not None:
        field, k, j = slot
        ctx["n_classes"] = indicator.MAX_CLASSES  # every class slot in use
        ctx.update({f"class_load_llt_{k}_{i}": llt for i, llt in enumerate(ASCENDING)})
        ctx[f"class_n_load_{k}"] = indicator.MAX_LOAD_POINTS
        if field == "load_llt":
            del ctx[name]
            if edge.endswith("lo"):
                # an LLT at or below its range's 0 can never be in use: the LLTs ascend from
                # the class's own point at LLT 0 (a rule, tested below); tested unused
                ctx[f"class_n_load_{k}"], used = j, False
            else:
                ctx[f"class_n_load_{k}"] = j + 1
        elif field == "n_load":
            del ctx[name]
    rules = {  # limiter: steer_margin < llt_limit, v_search_max > min_speed
        ("steer_margin", "hi"): {"llt_limit": limiter.RANGES["llt_limit"].hi},
        ("llt_limit", "lo"): {"steer_margin": 0.0},
        ("min_speed", "hi"): {"v_search_max": limiter.RANGES["v_search_max"].hi},
        ("v_search_max", "lo"): {"min_speed": limiter.RANGES["min_speed"].lo},
    }
    if fmu == "controller":
        ctx.update(rules.get((name, edge.split()[-1]), {}))
    if fmu == "sensors":
        ctx.update(_sensor_context(name))
    return ctx, used


def _sensor_context(name: str) -> dict[str, Any]:
    """The sensors' rules, latency * rate <= 254 and wheel_gate * wheel_rate <= 255: at
    any edge of a rate, no latency and the shortest gate; at a latency's or the gate's,
    the lowest rate."""
    group, _, field = name.partition("_")
    lowest = sensors.RANGES[f"{group}_rate"].lo if group in sensors.GROUPS else None
    if field == "rate":
        return {
            f"{group}_latency": 0.0,
            **({"wheel_gate": sensors.RANGES["wheel_gate"].lo} if group == "wheel" else {}),
        }
    if field in ("latency", "gate"):
        return {f"{group}_rate": lowest}
    return {}


def _step_past(var: Var, edge: str) -> float | int:
    bound = var.lo if edge == "lo" else var.hi
    if var.type == "Integer":
        return int(bound) + (-1 if edge == "lo" else 1)
    return math.nextafter(bound, -math.inf if edge == "lo" else math.inf)


def cases(fmu: str) -> list[Case]:
    out = []
    for var in _parameters(fmu):
        assert var.lo is not None and var.hi is not None, f"{var.name} has no range"
        for edge in ("lo", "hi"):
            bound = var.lo if edge == "lo" else var.hi
            value = int(bound) if var.type == "Integer" else float(bound)
            past = "below lo" if edge == "lo" else "above hi"
            for what, x in ((edge, value), (past, _step_past(var, edge))):
                ctx, used = _context(fmu, var.name, what)
                out.append(Case(fmu, var.name, x, ctx, what, used))
    return out


def _python_accepts(case: Case) -> bool:
    values = {**_starts(case.fmu), **case.context, case.name: case.value}
    if case.fmu == "sensors":  # the model's own check: its problems() and the seed's range
        try:
            sensors.initial_state(sensors_build.params_from_values(values), values["seed"])
        except ValueError:
            return False
        return True
    if not case.used:  # a slot the model does not hold: its field's Range, which problems() reads
        return case.value in _model_range(case.fmu, case.name)
    try:
        params = BUILDS[case.fmu].params_from_values(values)
    except ValueError:  # a negative count: the model has no such table
        return False
    if not all(n in values for n in sampling.RANGES):  # no sample-and-hold (the estimator)
        return params.problems() == []
    # the sample-and-hold's parameters are the device wrapper's (controllers.sampling)
    device = sampling.Sampling(**{n: values[n] for n in sampling.RANGES})
    return params.problems() == [] and device.problems() == []


def _app_accepts(case: Case) -> bool:
    return BUILDS[case.fmu].parameter_problems({**case.context, case.name: case.value}) == []


class NativeFmu:
    """Instantiate, set, initialise: one FMU in this process, a fresh instance per case."""

    def __init__(self, path: Path) -> None:
        self.md = read_model_description(str(path))
        self.unzip = extract(str(path))
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.log: list[str] = []
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = fmi2CallbackLoggerTYPE(self._logger)
        self.callbacks.allocateMemory = defaultCallbacks.allocateMemory
        self.callbacks.freeMemory = defaultCallbacks.freeMemory

    def _logger(self, env, instance, status, category, message) -> None:
        self.log.append(message.decode(errors="replace") if message else "")

    def accepts(self, values: dict[str, Any]) -> bool:
        """Whether the FMU initialises with ``values`` set (the last one is the case's);
        ``self.log`` holds its log lines."""
        self.log.clear()
        slave = FMU2Slave(
            guid=self.md.guid, unzipDirectory=self.unzip, modelIdentifier=self.md.coSimulation.modelIdentifier
        )
        slave.instantiate(loggingOn=True, callbacks=self.callbacks)
        try:
            for name, value in values.items():
                vr = [self.vars[name].valueReference]
                if self.vars[name].type == "Integer":
                    slave.setInteger(vr, [value])
                else:
                    slave.setReal(vr, [value])
            slave.setupExperiment(startTime=0.0)
            slave.enterInitializationMode()
            slave.exitInitializationMode()
            return True
        except FMICallException:
            return False
        finally:
            with contextlib.suppress(FMICallException):
                slave.terminate()
            slave.freeInstance()


def _master_refusals(fmu: str, path: Path, parameters: dict[str, Any]) -> set[str]:
    """The parameters the master's validation refuses of ``parameters`` on one component."""
    spec = SystemSpec([ComponentSpec(fmu, path, parameters=parameters)], SimulationSpec(step=0.02, stop=0.1))
    try:
        validate_system(spec)
    except InvalidSystemError as err:
        return {p.where.rsplit("parameters.", 1)[-1] for p in err.problems}
    return set()


def _master_verdicts(fmu: str, path: Path, all_cases: list[Case]) -> dict[Case, bool]:
    """The master's verdict on every case. The master checks each parameter on its own, so
    one component per edge kind carries every parameter's value of that kind at once (four
    validations, not one per case) and a problem names the parameter it refuses; each
    context is validated as well (its values must pass)."""
    out = {}
    for kind in ("lo", "hi", "below lo", "above hi"):
        group = {c.name: c.value for c in all_cases if c.edge == kind}
        refused = _master_refusals(fmu, path, group)
        assert refused <= set(group), refused - set(group)
        out.update({c: c.name not in refused for c in all_cases if c.edge == kind})
    contexts: dict[str, Any] = {}
    for c in all_cases:
        for name, value in c.context.items():
            contexts.setdefault(name, set()).add(value)
    for i in range(max((len(v) for v in contexts.values()), default=0)):
        values = {n: sorted(v)[min(i, len(v) - 1)] for n, v in contexts.items()}
        assert _master_refusals(fmu, path, values) == set(), values
    return out


@pytest.mark.parametrize("fmu", BUILDS)
def test_every_range_edge_is_accepted_and_one_step_past_it_refused_by_all(fmu):
    t0 = time.perf_counter()
    path = standard_fmu(fmu)
    native = NativeFmu(path)
    all_cases = cases(fmu)
    master = _master_verdicts(fmu, path, all_cases)
    wrong = []
    for case in all_cases:
        verdicts = {
            "python": _python_accepts(case),
            "fmu": native.accepts({**case.context, case.name: case.value}),
            "master": master[case],
            "app": _app_accepts(case),
        }
        if set(verdicts.values()) != {case.valid}:
            wrong.append(f"{case}: {verdicts}; FMU log {native.log}")
        elif not case.valid:  # the FMU's refusal names the parameter and what is valid
            line = f"{case.name} = "
            if not any(line in m and "must be" in m and "[" in m for m in native.log):
                wrong.append(f"{case}: the FMU's log does not say what is valid: {native.log}")
    assert wrong == [], "\n".join(wrong[:20])
    n_params = len(_parameters(fmu))
    assert len(all_cases) == 4 * n_params and n_params > MIN_PARAMETERS[fmu]
    print(f"{fmu}: {len(all_cases)} cases ({2 * n_params} edges) in {time.perf_counter() - t0:.1f} s")


# ------------------------------------------------------------------ rules and named cases

#: values that passed the master's validation and then failed at initialisation (exit 4)
#: before the ranges had one source: now every one of them is out of range, refused by all
ONCE_ACCEPTED = [
    ("wsm", "hysteresis", 1.0),
    ("wsm", "hysteresis", 5.0),
    ("wsm", "hysteresis", 10.0),
    ("wsm", "u_min", 0.0),
    ("wsm", "phi_lift", 0.0),
    ("wsm", "k_lift", 0.0),
    ("wsm", "h", -1.0),
    ("wsm", "h_rc", -1.0),
    ("wsm", "threshold", 0.0005),
    ("controller", "u_min", 0.0),
    ("controller", "h_rc", -1.0),
]


@pytest.mark.parametrize(("fmu", "name", "value"), ONCE_ACCEPTED)
def test_values_once_accepted_then_failing_are_refused_by_all(fmu, name, value):
    path = standard_fmu(fmu)
    case = Case(fmu, name, value, {}, "named")
    native = NativeFmu(path)
    assert not native.accepts({name: value})
    assert any(f"{name} = " in m and "must be in [" in m for m in native.log), native.log
    assert _master_refusals(fmu, path, {name: value}) == {name}
    assert not _python_accepts(case) and not _app_accepts(case)


#: rules between parameters, which no single range says: the master accepts each value
#: (each is in its range), and the model, the FMU and the application refuse them together
RULES = [
    ("wsm", {"class_load_llt_0_0": 0.0}, "class load_llt = 0: must be ascending in (0, 1]"),
    ("wsm", {"class_load_llt_0_1": 0.2}, "class load_llt = 0.2: must be ascending in (0, 1]"),
    ("controller", {"class_load_llt_0_0": 0.0}, "class load_llt = 0: must be ascending in (0, 1]"),
    ("controller", {"llt_limit": 0.5, "steer_margin": 0.5}, "steer_margin = 0.5: must be in [0, llt_limit)"),
    ("controller", {"v_search_max": 2.0, "min_speed": 2.0}, "need v_search_max > min_speed"),
    ("sensors", {"gnss_latency": 5.0, "gnss_rate": 100.0}, "gnss_latency = 5: at most 254 samples"),
    ("sensors", {"wheel_gate": 3.0}, "wheel_gate = 3: at most 255 samples"),
    ("estimator", {"drive": 3}, "drive = 3: must be 2 (rear wheels driven) or 4"),
]


@pytest.mark.parametrize(("fmu", "values", "needle"), RULES)
def test_rules_between_parameters_are_refused_by_the_model_the_fmu_and_the_application(fmu, values, needle):
    path = standard_fmu(fmu)
    native = NativeFmu(path)
    assert _master_refusals(fmu, path, values) == set()  # each value in its range
    assert not native.accepts(values)
    assert any(needle in m for m in native.log), native.log
    assert BUILDS[fmu].params_from_values({**_starts(fmu), **values}).problems() != []
    problems = BUILDS[fmu].parameter_problems(values)
    assert problems and all(name is None for name, _ in problems), problems
    # and just inside each rule, all accept
    inside = {
        "class_load_llt_0_0": 0.01,
        "class_load_llt_0_1": 0.51,
        "steer_margin": 0.49,
        "v_search_max": 2.01,
        "gnss_latency": 2.5,  # 250 samples at 100 Hz
        "wheel_gate": 2.5,  # 250 samples at 100 Hz
        "drive": 4,
    }
    ok = {k: inside.get(k, v) for k, v in values.items()}
    assert native.accepts(ok), native.log
    assert BUILDS[fmu].parameter_problems(ok) == []


# ------------------------------------------------------------------ the plant


class _Plant(FlatPlant):
    """The plant's flat variables without an FMU library: ``params()`` is its own check."""

    def __init__(self) -> None:
        self.init_variables()


def _plant_accepts(values: dict[str, Any]) -> bool:
    plant = _Plant()
    for name, value in values.items():
        setattr(plant, name, value)
    try:
        plant.params()
    except PlantParameterError as err:
        assert all(any(n in p for n in values) for p in err.problems), err.problems
        return False
    return True


def _plant_cases() -> list[tuple[str, float | int, str]]:
    """(name, value, kind) for every plant parameter: its edges and one step past each
    ("lo", "hi", "below lo", "above hi"), and for a range with a sentinel or choices the
    sentinel ("sentinel") and the values between the declared min and max that are not
    valid ("gap": FMI's min and max cannot say them)."""
    out = []
    for name, rng in PLANT_RANGES.items():
        lo, hi = rng.declared
        for kind, bound in (("lo", lo), ("hi", hi)):
            if rng.integer:
                out.append((name, int(bound), kind))
                out.append(
                    (
                        name,
                        int(bound) + (-1 if kind == "lo" else 1),
                        f"{'below' if kind == 'lo' else 'above'} {kind}",
                    )
                )
            else:
                out.append((name, float(bound), kind))
                step = math.nextafter(bound, -math.inf if kind == "lo" else math.inf)
                out.append((name, step, f"{'below' if kind == 'lo' else 'above'} {kind}"))
        if rng.sentinel is not None:  # lo above is the sentinel: the range's own lo and its gap
            out += [(name, rng.lo, "lo of the range"), (name, math.nextafter(rng.lo, -math.inf), "gap")]
            out.append((name, math.nextafter(rng.sentinel, math.inf), "gap"))
        if rng.choices:
            out += [(name, c, "gap") for c in range(int(lo), int(hi) + 1) if c not in rng.choices]
    return out


def test_every_plant_parameter_has_a_range_and_both_plant_fmus_declare_it():
    numeric = {n for n, t in parameter_types().items() if t in ("Real", "Integer")}
    assert set(PLANT_RANGES) == numeric
    assert set(PLANT_RANGES) >= {*REAL_PARAMETERS, *PATCH_PARAMETERS, *INTEGER_PARAMETERS}
    for version in ("2.0", "3.0"):
        md = read_model_description(str(standard_fmu("plant", version)))
        declared = {v.name: v for v in md.modelVariables if v.causality == "parameter"}
        for name, rng in PLANT_RANGES.items():
            var = declared[name]
            assert (float(var.min), float(var.max)) == rng.declared, (version, name)
            assert rng.unit == (var.unit or "1"), (version, name)
            start = int(var.start) if rng.integer else float(var.start)
            assert start in rng, (version, name)  # every start value valid
    for name, sentinel in MORPHOLOGY_DEFAULT.items():
        assert PLANT_RANGES[name].sentinel == sentinel and sentinel in PLANT_RANGES[name]


def test_every_plant_range_edge_agrees_between_the_master_the_plant_and_the_application():
    t0 = time.perf_counter()
    path = standard_fmu("plant")
    all_cases = _plant_cases()
    master: dict[int, bool] = {}
    for kind in {k for _, _, k in all_cases}:  # one component per kind: one value per parameter
        group = [(i, n, v) for i, (n, v, k) in enumerate(all_cases) if k == kind]
        for chunk in _one_value_each(group):
            refused = _master_refusals("plant", path, {n: v for _, n, v in chunk})
            master.update({i: n not in refused for i, n, _ in chunk})
    wrong = []
    for i, (name, value, kind) in enumerate(all_cases):
        valid = kind in ("lo", "hi", "lo of the range")
        plant, app = _plant_accepts({name: value}), catalog_problems("plant", {name: value}) == []
        # a gap is the one place the master's min and max cannot follow: it accepts,
        # and the plant (when it starts) and the application (before any run) refuse
        expected_master = valid or kind == "gap"
        if (plant, app, master[i]) != (valid, valid, expected_master):
            wrong.append(f"plant.{name} = {value!r} ({kind}): plant {plant}, app {app}, master {master[i]}")
    assert wrong == [], "\n".join(wrong)
    assert len(all_cases) > 4 * len(PLANT_RANGES)
    print(f"plant: {len(all_cases)} cases in {time.perf_counter() - t0:.1f} s")


def _one_value_each(group: list[tuple[int, str, Any]]) -> list[list[tuple[int, str, Any]]]:
    """``group`` split so that no chunk names a parameter twice."""
    chunks: list[list[tuple[int, str, Any]]] = []
    for item in group:
        for chunk in chunks:
            if all(n != item[1] for _, n, _ in chunk):
                chunk.append(item)
                break
        else:
            chunks.append([item])
    return chunks


#: a handful of edges on the real plant FMU (each accepted one builds the Exudyn model)
PLANT_FMU_EDGES = [
    ("mu", 0.01, True),
    ("mu", math.nextafter(0.01, -math.inf), False),
    ("bank_angle", math.nextafter(0.5, math.inf), False),
    ("rear_arb_rate", -1.0, True),  # the morphology's bar
    ("rear_arb_rate", -0.5, False),  # a gap: within the declared min and max
    ("internal_step", 0.0, True),  # the morphology's step
    ("internal_step", 1e-6, False),  # a gap
    ("drive", 4, True),
    ("drive", 3, False),  # a gap
    ("morphology", 2, False),
]


@pytest.mark.exudyn
@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_the_plant_fmu_refuses_out_of_range_values_when_it_starts(version):
    from fmpy.fmi3 import FMU3Slave

    path = standard_fmu("plant", version)
    md = read_model_description(str(path))
    unzip = extract(str(path))
    refs = {v.name: v for v in md.modelVariables}
    for name, value, valid in PLANT_FMU_EDGES if version == "2.0" else PLANT_FMU_EDGES[3:5]:
        log: list[str] = []
        if version == "2.0":
            slave = FMU2Slave(
                guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier
            )
            callbacks = fmi2CallbackFunctions()
            callbacks.logger = fmi2CallbackLoggerTYPE(lambda e, i, s, c, m, log=log: log.append(m.decode()))
            callbacks.allocateMemory = defaultCallbacks.allocateMemory
            callbacks.freeMemory = defaultCallbacks.freeMemory
            slave.instantiate(loggingOn=True, callbacks=callbacks)
            setter = slave.setInteger if refs[name].type == "Integer" else slave.setReal
            slave.setupExperiment(startTime=0.0)
        else:
            slave = FMU3Slave(
                guid=md.instantiationToken,
                unzipDirectory=unzip,
                modelIdentifier=md.coSimulation.modelIdentifier,
            )
            slave.instantiate(loggingOn=True, logMessage=lambda *a, log=log: log.append(str(a[-1])))
            setter = slave.setInt32 if refs[name].type == "Int32" else slave.setFloat64
        setter([refs[name].valueReference], [value])
        try:
            slave.enterInitializationMode()
            slave.exitInitializationMode()
            accepted = True
        except FMICallException:
            accepted = False
        assert accepted == valid, (version, name, value, log)
        if accepted:
            slave.terminate()
            slave.freeInstance()
        else:  # nothing more on an instance after Fatal (docs/ARCHITECTURE.md): it is left
            assert any(f"{name} = " in m and ("must be" in m or "valid are" in m) for m in log), log


# ------------------------------------------------------------------ scenarios and campaigns

BIN = Path(sys.executable).parent
ROOT = Path(__file__).resolve().parents[1]
CLOSED_LOOP = ROOT / "scenarios" / "control" / "fig06_closed_loop.toml"


def _scenario(tmp_path: Path, extra: str, name: str = "base.toml") -> Path:
    path = tmp_path / name
    path.write_text(CLOSED_LOOP.read_text() + "\n" + extra)
    return path


def _atvsim(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([str(BIN / "atvsim"), *args], capture_output=True, text=True, timeout=300, cwd=cwd)


@pytest.mark.parametrize("command", ["plan", "run"])
def test_a_campaign_with_out_of_range_parameters_fails_before_any_run(tmp_path, command):
    """``wsm.parameters.threshold = 0.0005`` once passed ``campaign plan`` and failed every
    run (exit 4). Now plan and run refuse the campaign before anything runs (exit 3),
    naming each bad run's key, value and valid range, for all three FMUs."""
    _scenario(tmp_path, "[wsm.parameters]\nthreshold = 0.8\n[vehicle.parameters]\n[controller.parameters]\n")
    campaign = tmp_path / "campaign.toml"
    campaign.write_text(
        'base = "base.toml"\n[[sweep]]\nkind = "list"\n'
        '"wsm.parameters.threshold" = [0.0005, 0.5, 0.5]\n'
        '"vehicle.parameters" = [{}, { wheelbase = 5.0 }, {}]\n'
        '"controller.parameters" = [{}, {}, { llt_limit = 0.5, steer_margin = 0.6, hysteresis = 0.1 }]\n'
    )
    out = tmp_path / "out"
    done = _atvsim(
        "campaign", command, str(campaign), *(["-o", str(out)] if command == "run" else []), cwd=tmp_path
    )
    assert done.returncode == 3, (done.returncode, done.stdout, done.stderr)
    err = done.stderr
    assert str(campaign) in err and str(tmp_path / "base.toml") in err, err
    assert "wsm.parameters.threshold: 0.0005 is outside its range [0.001, 1]" in err, err
    assert "vehicle.parameters.wheelbase: wheelbase = 5.0: must be in [0.5, 3] m" in err, err
    assert (
        "controller.parameters.hysteresis: the atvsim_controller FMU has no parameter 'hysteresis'" in err
    ), err
    assert "run wsm.parameters.threshold = 0.0005" in err and "run wsm.parameters.threshold = 0.5" in err, err
    assert not (out / "index.sqlite").exists() and not (tmp_path / "out").exists()
    # the rule between two settings, each in its range: refused as well
    campaign.write_text(
        'base = "base.toml"\n[[sweep]]\nkind = "grid"\n'
        '"controller.parameters" = [{ llt_limit = 0.5, steer_margin = 0.6 }]\n'
    )
    done = _atvsim(
        "campaign", command, str(campaign), *(["-o", str(out)] if command == "run" else []), cwd=tmp_path
    )
    assert done.returncode == 3, (done.returncode, done.stdout, done.stderr)
    assert (
        "controller.parameters: steer_margin = 0.6: must be in [0, llt_limit) (llt_limit = 0.5)"
        in done.stderr
    )
    assert not (out / "index.sqlite").exists()


@pytest.mark.parametrize("command", ["validate", "run"])
def test_a_scenario_with_an_out_of_range_parameter_is_refused_before_it_runs(tmp_path, command):
    extra = "[wsm.parameters]\nhysteresis = 5.0\n[controller.parameters]\nu_min = 0.0\n"
    scenario = _scenario(tmp_path, extra, "bad.toml")
    out = tmp_path / "out"
    done = _atvsim(command, str(scenario), *(["-o", str(out)] if command == "run" else []), cwd=tmp_path)
    assert done.returncode == 3, (done.returncode, done.stdout, done.stderr)
    assert "wsm.parameters.hysteresis: 5.0 is outside its range [0, 0.99]" in done.stderr, done.stderr
    assert "controller.parameters.u_min: 0.0 is outside its range [0.001, 100] m/s" in done.stderr, (
        done.stderr
    )
    assert not (out / "results.csv").exists()
    # a rule between parameters, each in its range
    scenario.write_text(CLOSED_LOOP.read_text() + "\n[wsm.parameters]\nclass_load_llt_0_0 = 0.0\n")
    done = _atvsim(command, str(scenario), *(["-o", str(out)] if command == "run" else []), cwd=tmp_path)
    assert done.returncode == 3, (done.returncode, done.stdout, done.stderr)
    assert (
        "wsm.parameters: classes[0] 'class_0': network point 0 at LLT 0.0: the LLTs must ascend"
        in done.stderr
    )
    assert not (out / "results.csv").exists()


def test_the_scenario_parser_takes_the_plant_ranges():
    """ground.mu, ground.bank_angle, the patch and the bar rates have no range of their own:
    a scenario's are the plant's."""
    from atvsim.scenario import parse_scenario

    doc = {
        "stop": 1.0,
        "ground": {"mu": 2.5, "bank_angle": 0.6, "patch": [{"x_min": 0.0, "x_max": 2e9, "mu": 0.001}]},
        "vehicle": {"front_arb_rate": -1.0, "parameters": {"internal_step": 1e-6, "drive": 3}},
    }
    with pytest.raises(InvalidSystemError) as info:
        parse_scenario(doc, "s.toml")
    text = str(info.value)
    for key, rng in (
        ("ground.mu", PLANT_RANGES["mu"]),
        ("ground.bank_angle", PLANT_RANGES["bank_angle"]),
        ("ground.patch[0].x_max", PLANT_RANGES["patch_x_max"]),
        ("ground.patch[0].mu", PLANT_RANGES["patch_mu"]),
        ("vehicle.front_arb_rate", PLANT_RANGES["front_arb_rate"]),
    ):
        assert f"{key}: must be a finite number in [{rng.lo:g}, {rng.hi:g}]" in text, (key, text)
    assert "vehicle.parameters.internal_step: internal_step = 1e-06 s: valid are >= 1e-05, or 0" in text, text
    assert "vehicle.parameters.drive: drive = 3: must be 2 or 4" in text, text
