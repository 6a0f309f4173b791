"""Scenario files: what a quad-bike run needs, in the user's terms, turned into a system.

A scenario names a standard system (``"plant"``, ``"plant+wsm"``) or a system file,
the vehicle configuration, the ground, the rider's input profiles, timed events, the
stop time and conditions, the outputs, and expectations to check. See
``docs/scenarios.md`` for the format.

Call order: ``doc = load_scenario(path)`` (parsed and checked: every problem named by
file and key, with the valid range) → ``spec = scenario_system(doc)`` → run, or directly
``run_scenario(doc, outdir) -> RunResult``. A campaign edits ``doc`` (a plain nested
dict) before running it.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import math
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InvalidSystemError, Problem, SystemFileError
from .system import (
    ComponentSpec,
    Connection,
    InputProfile,
    Interpolation,
    RecordSpec,
    SimulationSpec,
    SystemSpec,
    load_system,
)

STANDARD_SYSTEMS = ("plant", "plant+wsm", "plant+wsm+controller")
MORPHOLOGIES = {"ISM": 0, "SISM": 1}
DRIVES = {"2WD": 2, "4WD": 4}
LEANS = ("none", "in", "out", "back", "forward")
PROFILE_KINDS = ("constant", "table", "ramp", "step", "sine")
NAMED_INPUTS = {
    "speed": "plant.speed_ref",
    "steering": "plant.steering",
    "brake": "plant.brake",
    "drive_torque": "plant.drive_torque",
    "tilt": "plant.ground_tilt",
}
WSM_CONNECTIONS = (
    ("plant.speed", "wsm.v"),
    ("plant.steering_angle", "wsm.delta"),
    ("plant.yaw_rate", "wsm.yaw_rate_measured"),
    ("plant.cross_slope", "wsm.bank_angle"),  # the inclinometer: the ground's bank across the heading
)
#: The closed loop: the rider's commands go to the controller, its commands to the plant.
#: The class reaches the controller one sample late (a delay): it depends on the steering
#: the controller itself commands, and the loop would otherwise be algebraic.
CONTROLLER_CONNECTIONS = (
    ("controller.v_cmd", "plant.speed_ref", False),
    ("controller.brake", "plant.brake", False),
    ("controller.delta_cmd", "plant.steering", False),
    ("plant.speed", "controller.v_measured", False),
    ("plant.yaw_rate", "controller.yaw_rate_measured", False),
    ("plant.cross_slope", "controller.bank_angle", False),
    ("wsm.selected_class", "controller.selected_class", True),
)
CLOSED_LOOP_INPUTS = {"speed": "controller.v_rider", "steering": "controller.delta_rider"}

_TOP = {
    "description",
    "system",
    "step",
    "stop",
    "stop_when",
    "vehicle",
    "ground",
    "inputs",
    "events",
    "outputs",
    "expect",
    "wsm",
    "controller",
    "algorithm",
    "__source__",
}
_VEHICLE = {
    "morphology",
    "pilot",
    "lean",
    "lean_gain",
    "lean_max",
    "front_arb_rate",
    "rear_arb_rate",
    "drive",
    "parameters",
}
_GROUND = {"mu", "bank_angle", "patch"}
_PATCH = {"x_min", "x_max", "mu"}
_OUTPUTS = {"variables", "interval"}
_EXPECT = {"kind", "variable", "below", "above", "min", "max", "start", "end", "time", "name"}
EXPECT_KINDS = (
    "max_abs_below",
    "max_abs_above",
    "no_rollover",
    "rollover",
    "alarm_before",
    "no_alarm",
    "band",
    "final_below",
    "final_above",
)


class _Checker:
    def __init__(self, source: str) -> None:
        self.source = source
        self.problems: list[Problem] = []

    def add(self, key: str, what: str) -> None:
        self.problems.append(Problem(f"{self.source}: {key}", what))

    def keys(self, table: Mapping, allowed: set[str], key: str) -> None:
        for k in table:
            if k not in allowed:
                self.add(
                    f"{key}.{k}" if key else k,
                    f"unknown key; valid keys: {', '.join(sorted(allowed - {'__source__'}))}",
                )

    def number(
        self,
        table: Mapping,
        k: str,
        key: str,
        lo: float = -math.inf,
        hi: float = math.inf,
        required: bool = False,
    ) -> None:
        if k not in table:
            if required:
                self.add(f"{key}.{k}" if key else k, "missing; it is required (a number)")
            return
        v = table[k]
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or not lo <= v <= hi:
            rng = f" in [{lo:g}, {hi:g}]" if math.isfinite(lo) or math.isfinite(hi) else ""
            self.add(f"{key}.{k}" if key else k, f"must be a finite number{rng}, got {v!r}")

    def choice(self, table: Mapping, k: str, key: str, valid) -> None:
        if k in table and table[k] not in valid:
            self.add(f"{key}.{k}", f"{table[k]!r} is not valid; valid values: {', '.join(map(repr, valid))}")


def _check_profile(c: _Checker, prof: Any, key: str) -> None:
    if isinstance(prof, int | float) and not isinstance(prof, bool):
        return  # a constant
    if not isinstance(prof, dict):
        c.add(key, "must be a number or a table with 'kind' (constant, table, ramp, step, sine)")
        return
    kind = prof.get("kind", "table" if "times" in prof else "constant")
    if kind not in PROFILE_KINDS:
        c.add(f"{key}.kind", f"{kind!r} is not valid; valid values: {', '.join(map(repr, PROFILE_KINDS))}")
        return
    need = {
        "constant": ("value",),
        "table": ("times", "values"),
        "ramp": ("start", "end", "from", "to"),
        "step": ("time", "from", "to"),
        "sine": ("amplitude", "frequency"),
    }[kind]
    allowed = {"kind", "unit", *need, "offset", "start"}
    c.keys(prof, allowed, key)
    c.choice(prof, "unit", key, ("si", "deg"))
    if kind == "table":
        t, v = prof.get("times"), prof.get("values")
        ok = all(
            isinstance(x, list)
            and x
            and all(isinstance(e, int | float) and not isinstance(e, bool) for e in x)
            for x in (t, v)
        )
        if not ok or len(t) != len(v):
            c.add(key, "'times' and 'values' must be non-empty lists of numbers of equal length")
        elif any(b < a for a, b in itertools.pairwise(t)):
            c.add(f"{key}.times", "must not decrease")
        return
    for k in need:
        c.number(prof, k, key, required=True)
    for k in ("offset", "start"):
        c.number(prof, k, key)
    if (
        kind == "ramp"
        and all(isinstance(prof.get(k), int | float) for k in ("start", "end"))
        and prof["end"] < prof["start"]
    ):
        c.add(f"{key}.end", f"must be >= start ({prof['start']}), got {prof['end']}")
    if kind == "sine":
        c.number(prof, "frequency", key, lo=0.0)


def check_scenario(doc: Mapping[str, Any], source: str = "<scenario>") -> list[Problem]:
    """Every problem of a scenario document, each naming the file and the key."""
    c = _Checker(source)
    c.keys(doc, _TOP, "")
    system = doc.get("system", "plant")
    if not isinstance(system, str):
        c.add("system", f"must be one of {', '.join(map(repr, STANDARD_SYSTEMS))} or a system file path")
    elif system not in STANDARD_SYSTEMS and not system.endswith(".toml"):
        c.add(
            "system",
            f"{system!r} is not valid; valid: {', '.join(map(repr, STANDARD_SYSTEMS))} or a .toml path",
        )
    c.number(doc, "stop", "", lo=0.0, required=True)
    c.number(doc, "step", "", lo=1e-6, hi=1.0)
    c.choice(doc, "algorithm", "", ("jacobi", "gauss-seidel"))
    veh = doc.get("vehicle", {})
    if not isinstance(veh, dict):
        c.add("vehicle", "must be a table")
        veh = {}
    c.keys(veh, _VEHICLE, "vehicle")
    c.choice(veh, "morphology", "vehicle", tuple(MORPHOLOGIES))
    c.choice(veh, "drive", "vehicle", tuple(DRIVES))
    c.choice(veh, "lean", "vehicle", LEANS)
    c.choice(veh, "pilot", "vehicle", (True, False))
    for k in ("front_arb_rate", "rear_arb_rate"):
        c.number(veh, k, "vehicle", lo=0.0)
    c.number(veh, "lean_gain", "vehicle", lo=0.0, hi=10.0)
    c.number(veh, "lean_max", "vehicle", lo=0.0, hi=math.radians(45))
    if veh.get("lean", "none") != "none" and not veh.get("pilot", False):
        c.add("vehicle.lean", "a lean behaviour needs a pilot: set vehicle.pilot = true")
    ground = doc.get("ground", {})
    if not isinstance(ground, dict):
        c.add("ground", "must be a table")
        ground = {}
    c.keys(ground, _GROUND, "ground")
    c.number(ground, "mu", "ground", lo=0.01, hi=2.0)
    c.number(ground, "bank_angle", "ground", lo=-0.5, hi=0.5)
    patches = ground.get("patch", [])
    if not isinstance(patches, list) or len(patches) > 1:
        c.add("ground.patch", "at most one [[ground.patch]] (x_min, x_max, mu) is supported by the plant")
    else:
        for i, p in enumerate(patches):
            c.keys(p, _PATCH, f"ground.patch[{i}]")
            for k in ("x_min", "x_max"):
                c.number(p, k, f"ground.patch[{i}]", required=True)
            c.number(p, "mu", f"ground.patch[{i}]", lo=0.01, hi=2.0, required=True)
    inputs = doc.get("inputs", {})
    if not isinstance(inputs, dict):
        c.add("inputs", "must be a table of input profiles")
        inputs = {}
    for name, prof in inputs.items():
        if name not in NAMED_INPUTS and "." not in name:
            c.add(
                f"inputs.{name}", f"unknown input; valid: {', '.join(NAMED_INPUTS)} or 'component.variable'"
            )
        _check_profile(c, prof, f"inputs.{name}")
    for i, ev in enumerate(doc.get("events", [])):
        if not isinstance(ev, dict):
            c.add(f"events[{i}]", "must be a table with 'time' and 'set'")
            continue
        c.keys(ev, {"time", "set"}, f"events[{i}]")
        c.number(ev, "time", f"events[{i}]", lo=0.0, required=True)
        if not isinstance(ev.get("set"), dict) or not ev["set"]:
            c.add(f"events[{i}].set", "must be a table of input = value")
    out = doc.get("outputs", {})
    if isinstance(out, dict):
        c.keys(out, _OUTPUTS, "outputs")
        c.number(out, "interval", "outputs", lo=1e-6)
    for i, ex in enumerate(doc.get("expect", [])):
        c.keys(ex, _EXPECT, f"expect[{i}]")
        c.choice(ex, "kind", f"expect[{i}]", EXPECT_KINDS)
        if "kind" not in ex:
            c.add(f"expect[{i}].kind", f"missing; valid: {', '.join(EXPECT_KINDS)}")
    return c.problems


def load_scenario(path: Path | str) -> dict[str, Any]:
    """Read and check a scenario file; ``"__source__"`` holds its path.

    Raises SystemFileError (missing, not TOML) or InvalidSystemError (every problem).
    """
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError as err:
        raise SystemFileError(f"{path}: no such scenario file") from err
    except tomllib.TOMLDecodeError as err:
        raise SystemFileError(f"{path}: not valid TOML: {err}") from err
    doc["__source__"] = str(path)
    problems = check_scenario(doc, str(path))
    if problems:
        raise InvalidSystemError(problems, str(path))
    return doc


# ------------------------------------------------------------------ to a system


def profile_table(
    prof: Any, stop: float, dt: float
) -> tuple[tuple[float, ...], tuple[float, ...], Interpolation]:
    """(times, values, interpolation) of a profile over [0, stop]; angles in 'deg' converted."""
    scale = math.pi / 180.0 if isinstance(prof, dict) and prof.get("unit") == "deg" else 1.0
    if not isinstance(prof, dict):
        return (0.0,), (float(prof),), Interpolation.PREVIOUS
    kind = prof.get("kind", "table" if "times" in prof else "constant")
    if kind == "constant":
        return (0.0,), (prof["value"] * scale,), Interpolation.PREVIOUS
    if kind == "table":
        return (
            tuple(map(float, prof["times"])),
            tuple(v * scale for v in prof["values"]),
            Interpolation.LINEAR,
        )
    if kind == "ramp":
        t = (0.0, float(prof["start"]), float(prof["end"]))
        return t, (prof["from"] * scale, prof["from"] * scale, prof["to"] * scale), Interpolation.LINEAR
    if kind == "step":
        return (0.0, float(prof["time"])), (prof["from"] * scale, prof["to"] * scale), Interpolation.PREVIOUS
    # sine: sampled on the base step (linear between samples)
    start = float(prof.get("start", 0.0))
    t = np.arange(0.0, stop + dt / 2, dt)
    wave = prof.get("offset", 0.0) + prof["amplitude"] * np.sin(
        2 * np.pi * prof["frequency"] * np.maximum(t - start, 0)
    )
    return tuple(t), tuple(wave * scale), Interpolation.LINEAR


def _lean_profiles(doc: Mapping, steering: tuple, stop: float, dt: float) -> list[InputProfile]:
    veh = doc.get("vehicle", {})
    lean = veh.get("lean", "none")
    if lean == "none":
        return []
    times, values, interp = steering
    t = np.arange(0.0, stop + dt / 2, dt)
    delta = (
        np.interp(t, times, values)
        if interp is Interpolation.LINEAR
        else np.asarray(values)[np.maximum(np.searchsorted(times, t, side="right") - 1, 0)]
    )
    gain, cap = float(veh.get("lean_gain", 1.5)), float(veh.get("lean_max", math.radians(20)))
    if lean in ("in", "out"):
        cmd = np.clip((1.0 if lean == "in" else -1.0) * gain * delta, -cap, cap)
        target = "plant.lean_lateral"
    else:
        cmd = np.clip((-1.0 if lean == "back" else 1.0) * gain * np.abs(delta), -cap, cap)
        target = "plant.lean_fore_aft"
    return [InputProfile(target, tuple(t), tuple(cmd), Interpolation.LINEAR)]


def _plant_parameters(doc: Mapping) -> dict[str, Any]:
    veh, ground = doc.get("vehicle", {}), doc.get("ground", {})
    params: dict[str, Any] = {
        "morphology": MORPHOLOGIES[veh.get("morphology", "ISM")],
        "drive": DRIVES[veh.get("drive", "2WD")],
        "pilot": bool(veh.get("pilot", False)),
    }
    for k in ("front_arb_rate", "rear_arb_rate"):
        if k in veh:
            params[k] = float(veh[k])
    if "mu" in ground:
        params["mu"] = float(ground["mu"])
    if "bank_angle" in ground:
        params["bank_angle"] = float(ground["bank_angle"])
    for patch in ground.get("patch", []):
        params.update(
            patch_x_min=float(patch["x_min"]), patch_x_max=float(patch["x_max"]), patch_mu=float(patch["mu"])
        )
    params.update(veh.get("parameters", {}))
    return params


def _learnt_file(doc: Mapping[str, Any]) -> Path | None:
    """The learnt parameter file of the scenario's vehicle (see :func:`_learnt_parameters`)."""
    from fmus.wsm.learn import vehicle_file

    veh = doc.get("vehicle", {})
    pilot = bool(veh.get("pilot", False))
    for path in (vehicle_file(veh.get("morphology", "ISM"), pilot), vehicle_file("ISM", pilot)):
        if path.is_file():
            return path
    return None


def _file_hash(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()[:16]


def model_identity(doc: Mapping[str, Any]) -> dict[str, str]:
    """What a scenario's models are, beyond its document, for a campaign's run ids.

    For a standard system: the source hash of each atvsim FMU it uses
    (``fmus.catalog.source_hash``) and the hash of the learnt parameter file. For a
    system file: the hashes of the file and of each FMU it names. A file that cannot be
    read is left out: the run then fails with its own clear error.
    """
    from fmus.catalog import source_hash

    system = doc.get("system", "plant")
    out: dict[str, str] = {}
    if system in STANDARD_SYSTEMS:
        for name in ("plant", "wsm", "controller")[: STANDARD_SYSTEMS.index(system) + 1]:
            out[name] = source_hash(name)
        learnt = _learnt_file(doc) if system != "plant" else None
        if learnt is not None:
            out["learnt"] = _file_hash(learnt)
        return out
    path = Path(system)
    if not path.is_absolute():
        path = Path(doc.get("__source__", ".")).parent / path
    try:
        out["system"] = _file_hash(path)
        for comp in load_system(path).components:
            out[comp.name] = _file_hash(Path(comp.fmu))
    except (OSError, SystemFileError, InvalidSystemError):
        pass
    return out


def _learnt_parameters(doc: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """The WSM's and the controller's parameters learnt for the scenario's vehicle.

    ``fmus/wsm/vehicles/<morphology>_<pilot|nopilot>.json`` (``fmus/wsm/learn.py --all``):
    the indicator and the controller must know the vehicle they are on. A morphology
    without a file of its own takes the ISM's with the same pilot: the pilot's mass and
    height matter more to the LLT than the suspension (the SISM's identification
    degenerates, docs/controller.md). Without either file the FMUs' defaults (the ISM
    without pilot) stay. Scenario parameters override.
    """
    from controllers.indicator import load_params
    from controllers.limiter import LimiterParams
    from fmus.controller.build import start_values as controller_starts
    from fmus.wsm.build import start_values as wsm_starts

    path = _learnt_file(doc)
    if path is None:
        return {"wsm": {}, "controller": {}}
    try:
        params = load_params(path)
    except ValueError as err:  # a broken learnt file is invalid input, not an internal error
        raise SystemFileError(
            f"{err} (the learnt parameters of the scenario's vehicle: rerun "
            "`python -m fmus.wsm.learn --all`, or remove the file to use the FMUs' defaults)"
        ) from err
    return {"wsm": wsm_starts(params), "controller": controller_starts(LimiterParams(indicator=params))}


def scenario_system(doc: Mapping[str, Any]) -> SystemSpec:
    """The :class:`SystemSpec` of a checked scenario document."""
    from fmus.catalog import standard_fmu

    source = doc.get("__source__", "<scenario>")
    stop, dt = float(doc["stop"]), float(doc.get("step", 0.01))
    system = doc.get("system", "plant")
    algorithm = doc.get("algorithm", "gauss-seidel")
    if system in STANDARD_SYSTEMS:
        comps = [ComponentSpec("plant", standard_fmu("plant"), parameters=_plant_parameters(doc))]
        conns: list[Connection] = []
        if system in ("plant+wsm", "plant+wsm+controller"):
            wsm = doc.get("wsm", {})
            learnt = _learnt_parameters(doc)
            comps.append(
                ComponentSpec(
                    "wsm",
                    standard_fmu("wsm"),
                    step=float(wsm.get("step", 2 * dt)),
                    parameters={**learnt["wsm"], **wsm.get("parameters", {})},
                )
            )
            conns = [Connection(a, b) for a, b in WSM_CONNECTIONS]
        if system == "plant+wsm+controller":
            ctl = doc.get("controller", {})
            comps.append(
                ComponentSpec(
                    "controller",
                    standard_fmu("controller"),
                    step=float(ctl.get("step", 2 * dt)),
                    parameters={**learnt["controller"], **ctl.get("parameters", {})},
                )
            )
            conns += [Connection(a, b, delay=d) for a, b, d in CONTROLLER_CONNECTIONS]
        base = SystemSpec(comps, SimulationSpec(step=dt, stop=stop), conns, source=source)
    else:
        path = Path(system)
        if not path.is_absolute():
            path = Path(source).parent / path
        base = load_system(path)
    inputs: list[InputProfile] = []
    steering = None
    named = {**NAMED_INPUTS, **(CLOSED_LOOP_INPUTS if system == "plant+wsm+controller" else {})}
    for name, prof in doc.get("inputs", {}).items():
        target = named.get(name, name)
        table = profile_table(prof, stop, dt)
        inputs.append(InputProfile(target, *table))
        if name == "steering":
            steering = table
    if steering is not None:
        inputs += _lean_profiles(doc, steering, stop, dt)
    for ev in doc.get("events", []):
        for target, value in ev["set"].items():
            target = NAMED_INPUTS.get(target, target)
            inputs = [p for p in inputs if p.target != target] + [
                InputProfile(target, (0.0, float(ev["time"])), (0.0, float(value)), Interpolation.PREVIOUS)
            ]
    stop_when = tuple(doc.get("stop_when", ()))
    if any(c.name == "plant" for c in base.components) and "plant.rollover >= 1" not in stop_when:
        stop_when = ("plant.rollover >= 1", *stop_when)
    out = doc.get("outputs", {})
    from .expectations import variables_needed

    names = list(out.get("variables", ("*",)))
    names += [n for n in variables_needed(doc.get("expect", [])) if n not in names]
    record = RecordSpec(tuple(names), out.get("interval", 2 * dt))
    from .system import Algorithm

    sim = SimulationSpec(step=dt, stop=stop, start=0.0, algorithm=Algorithm(algorithm), stop_when=stop_when)
    return SystemSpec(base.components, sim, base.connections, [*base.inputs, *inputs], record, source)


def run_scenario(doc: Mapping[str, Any], outdir: Path | str | None = None, progress: bool = False):
    """Check, build and run a scenario document (a campaign may have edited it)."""
    from .execution import simulate

    doc = copy.deepcopy(dict(doc))
    source = doc.get("__source__", "<scenario>")
    problems = check_scenario(doc, source)
    if problems:
        raise InvalidSystemError(problems, source)
    return simulate(scenario_system(doc), outdir, progress=progress)
