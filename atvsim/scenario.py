"""Scenario files: what a quad-bike run needs, in the user's terms, turned into a system.

A scenario names a standard system (``"plant"``, ``"plant+wsm"``,
``"plant+wsm+controller"``) or a system file, the vehicle configuration, the ground, the
rider's input profiles, timed events, the stop time and conditions, the outputs, and
expectations to check. See ``docs/scenarios.md`` for the format.

Call order::

    doc = read_document(path)           # the TOML document (a campaign edits it here)
    scenario = parse_scenario(doc)      # frozen records; every problem named by file and key
    spec = scenario_system(scenario)    # the master's SystemSpec
    result = run_scenario(scenario, outdir)

``load_scenario(path)`` is the first two steps. The defaults of every optional key are
the defaults of the records below, and nowhere else.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from controllers.estimator import INPUTS as ESTIMATOR_INPUTS
from controllers.sensors import TRUTHS as SENSOR_TRUTHS
from cosim.errors import InvalidSystemError, Problems, SystemFileError
from cosim.system import (
    ComponentSpec,
    Connection,
    CouplingScheme,
    InputProfile,
    Interpolation,
    RecordSpec,
    SimulationSpec,
    SystemSpec,
    load_system,
    read_toml,
)
from cosim.units import si_name, unit_of
from fmus.catalog import STANDARD as STANDARD_FMUS

from .expectations import Expectation, parse_expectations, variables_needed
from .profiles import KINDS as PROFILE_KINDS
from .profiles import MAX_SAMPLES, Profile, Table, parse_profile

MORPHOLOGIES = {"ISM": 0, "SISM": 1}
DRIVES = {"2WD": 2, "4WD": 4}
LEANS = ("none", "in", "out", "back", "forward")
NAMED_INPUTS = {
    "speed": "plant.speed_ref",
    "steering": "plant.steering",
    "brake": "plant.brake",
    "drive_torque": "plant.drive_torque",
    "tilt": "plant.ground_tilt",
}
#: The plant's outputs the sensors read: what a sensor measures, and nothing else (the
#: plant's truth: angular velocity, specific force at the IMU's mount, wheel spins, the
#: steering angle, and its speed, which the GNSS reads).
SENSOR_CONNECTIONS = tuple(
    (f"plant.{'steering_angle' if truth == 'steering' else truth}", f"sensors.{truth}", False)
    for truth in SENSOR_TRUTHS
)
#: Every reading to the estimator, which writes the speed, yaw rate and the ground's bank.
ESTIMATOR_CONNECTIONS = tuple((f"sensors.{name}", f"estimator.{name}", False) for name in ESTIMATOR_INPUTS)
#: The WSM reads the estimator and the steering sensor, no plant state (issue 25 §3).
WSM_CONNECTIONS = (
    ("estimator.speed", "wsm.v", False),
    ("sensors.steering_angle", "wsm.delta", False),
    ("estimator.yaw_rate", "wsm.yaw_rate_measured", False),
    ("estimator.bank_angle", "wsm.bank_angle", False),  # the ground's bank across the heading
)
#: The closed loop: the rider's commands go to the controller, its commands to the plant.
#: The class reaches the controller one sample late (a delay): it depends on the steering
#: the controller itself commands. (The sensors and the estimator declare no direct
#: feedthrough, which breaks that loop too; the delay is kept, so the controller's
#: behaviour does not change with it.)
CONTROLLER_CONNECTIONS = (
    ("controller.v_cmd", "plant.speed_ref", False),
    ("controller.brake", "plant.brake", False),
    ("controller.delta_cmd", "plant.steering", False),
    ("estimator.speed", "controller.v_measured", False),
    ("estimator.yaw_rate", "controller.yaw_rate_measured", False),
    ("estimator.bank_angle", "controller.bank_angle", False),
    ("wsm.selected_class", "controller.selected_class", True),
)
CLOSED_LOOP_INPUTS = {"speed": "controller.v_rider", "steering": "controller.delta_rider"}


@dataclass(frozen=True)
class StandardSystem:
    """A system a scenario names instead of a system file: atvsim's standard FMUs
    (``fmus.catalog.REGISTRY``), joined by ``connections`` (source, target, delayed).

    The plant takes the scenario's vehicle and ground; every other component its
    scenario section of the same name (``[wsm]``: step and parameters, over those learnt
    for the vehicle). ``inputs`` names where the rider's named inputs go when not to the
    plant (:data:`NAMED_INPUTS`)."""

    components: tuple[str, ...]
    connections: tuple[tuple[str, str, bool], ...] = ()
    inputs: Mapping[str, str] = field(default_factory=dict)


#: The standard systems, by the name a scenario's ``system`` gives. A new one is one entry.
SYSTEMS: dict[str, StandardSystem] = {
    "plant": StandardSystem(("plant",)),
    "plant+wsm": StandardSystem(
        ("plant", "sensors", "estimator", "wsm"),
        (*SENSOR_CONNECTIONS, *ESTIMATOR_CONNECTIONS, *WSM_CONNECTIONS),
    ),
    "plant+wsm+controller": StandardSystem(
        ("plant", "sensors", "estimator", "wsm", "controller"),
        (*SENSOR_CONNECTIONS, *ESTIMATOR_CONNECTIONS, *WSM_CONNECTIONS, *CONTROLLER_CONNECTIONS),
        CLOSED_LOOP_INPUTS,
    ),
}
#: the standard FMUs a scenario sets up with a section of its own (all but the plant)
DEVICES = tuple(name for name in STANDARD_FMUS if name != "plant")
#: the devices stepped at the base step unless their section says otherwise (the sensors
#: sample at 100 Hz and more, and the estimator reads each of their steps); the others at
#: two base steps
BASE_STEP_DEVICES = ("sensors", "estimator")
#: the devices that keep their own sample period (their FMUs' ``sample_period``,
#: ``controllers.sampling``), which their section's step sets: the master still steps them
#: at that step (docs/ARCHITECTURE.md, "Sampled devices")
SAMPLED_DEVICES = ("wsm", "controller")
ROLLOVER_STOP = "plant.rollover >= 1"  #: added to every system with a plant
#: What a standard system's run reports on (``SimulationSpec.watch``; summary.json's
#: ``watch`` and ``outcome``): the rollover, the LLT's peak, the alarm's and the
#: controller's every change (events.jsonl), those of its components that exist.
OUTCOME_WATCH = ("plant.rollover", "plant.LLT", "wsm.alarm", "controller.intervening")


# ------------------------------------------------------------------ the records


@dataclass(frozen=True)
class Vehicle:
    """``[vehicle]``: the quad bike's configuration.

    ``lean``: the pilot's torso follows the steering angle δ: ``"in"`` leans by +gain·δ
    (into the turn), ``"out"`` by −gain·δ, ``"back"``/``"forward"`` by ∓/± gain·|δ| fore-aft,
    clipped at ``lean_max`` [rad]. Anti-roll bar rates [N/m]; None keeps the morphology's
    own. ``start_speed`` [m/s]: the vehicle starts in steady straight motion at it (the
    plant's ``start_speed``); None: at rest. ``parameters``: any other plant FMU parameter
    by name.
    """

    morphology: str = "ISM"
    drive: str = "2WD"
    pilot: bool = False
    lean: str = "none"
    lean_gain: float = 1.5
    lean_max: float = math.radians(20)
    front_arb_rate: float | None = None
    rear_arb_rate: float | None = None
    start_speed: float | None = None
    parameters: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Patch:
    """``[[ground.patch]]``: the region ``x_min`` <= x <= ``x_max``, ``y_min`` <= y <= ``y_max``
    [m] (y: everywhere when not given) of grip ``mu``."""

    x_min: float
    x_max: float
    mu: float
    y_min: float | None = None
    y_max: float | None = None


@dataclass(frozen=True)
class Bump:
    """``[[ground.bump]]``: a bump of profile (1 - cos)/2 across x from ``x_start`` [m], ``length`` [m] long,
    ``height`` [m] high (< 0: a hollow or a ditch), over ``y_min`` <= y <= ``y_max`` [m]
    (everywhere when not given): ``plant_exudyn.params.Bump``."""

    x_start: float
    length: float
    height: float
    y_min: float | None = None
    y_max: float | None = None


@dataclass(frozen=True)
class TerrainPart:
    """``[ground.terrain]`` (or each of ``[[ground.terrain]]``): ``kind`` is ``"slope"``
    (``x_start``, ``transition``, ``angle``), ``"iso8608"`` (``class``, ``seed``,
    ``length``) or ``"file"`` (``path``, relative to the scenario's folder); ``values``
    holds its keys, a file's path resolved."""

    kind: str
    values: Mapping[str, Any]


@dataclass(frozen=True)
class Ground:
    """``[ground]``: friction coefficient, bank angle [rad] (> 0 raises the left side) of the
    whole ground, and on it any number of grip patches and bumps, and the terrain's parts
    (at most one of each kind). None keeps the plant FMU's own value."""

    mu: float | None = None
    bank_angle: float | None = None
    patches: tuple[Patch, ...] = ()
    bumps: tuple[Bump, ...] = ()
    terrain: tuple[TerrainPart, ...] = ()

    @property
    def patch(self) -> Patch | None:
        """The first grip patch, if any."""
        return self.patches[0] if self.patches else None

    @property
    def natural(self) -> bool:
        """Whether it has bumps or terrain (or a patch limited across the path): more than
        a banked plane of grip patches."""
        return bool(self.bumps or self.terrain) or any(
            q.y_min is not None or q.y_max is not None for q in self.patches
        )


@dataclass(frozen=True)
class Settings:
    """A device's section (``[wsm]``, ``[controller]``, ``[sensors]``, ``[estimator]``): the
    component's step [s] (None: the base step for :data:`BASE_STEP_DEVICES`, two base steps
    for the others) and parameters (over those learnt for, or set from, the vehicle)."""

    step: float | None = None
    parameters: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Sensors:
    """``[sensors]``' own keys: the grade (``preset``: ``controllers.sensors.PRESETS``), the
    random draws' ``seed``, and the IMU's ``mount`` [m] from the rear-axle centre in the
    chassis frame (x ahead, y left, z up; None: the plant's default), which the plant's
    ``imu_x/y/z`` and the estimator's take alike. ``[sensors.parameters]`` (its
    :class:`Settings`) override any channel parameter of the preset by name."""

    preset: str = "automotive"
    seed: int = 0
    mount: tuple[float | None, float | None, float | None] = (None, None, None)


@dataclass(frozen=True)
class Event:
    """``[[events]]``: at ``time`` [s], each input of ``values`` steps to its value."""

    time: float
    values: Mapping[str, float]


@dataclass(frozen=True)
class Outputs:
    """``[outputs]``: glob patterns of the recorded variables, and the interval [s] (None:
    two base steps); ``pose = true`` also records the plant's ``pose_*`` variables, what
    ``atvsim replay`` draws (off by default: campaigns stay lean)."""

    variables: tuple[str, ...] = ("*",)
    interval: float | None = None
    pose: bool = False
    #: results.csv's header names each column's unit (``plant.LLT [1]``)
    header_units: bool = False


@dataclass(frozen=True)
class Scenario:
    """A checked scenario. ``document`` is the TOML document it was parsed from (with
    ``"__source__"``), which campaigns hash for their run ids.

    ``algorithm``: Gauss-Seidel by default (the master's own default is Jacobi): in the
    standard systems the plant steps first and the indicator and the controller then read
    its outputs of the same communication point, not of the previous one.
    """

    source: str
    stop: float
    system: str = "plant"
    description: str = ""
    step: float = 0.01
    algorithm: CouplingScheme = CouplingScheme.GAUSS_SEIDEL
    #: of the standard systems' FMUs: "2.0", or "3.0" for the all-FMI-3.0 system
    fmi_version: str = "2.0"
    stop_when: tuple[str, ...] = ()
    vehicle: Vehicle = Vehicle()
    ground: Ground = Ground()
    inputs: Mapping[str, Profile] = field(default_factory=dict)
    events: tuple[Event, ...] = ()
    outputs: Outputs = Outputs()
    expect: tuple[Expectation, ...] = ()
    #: each device's section (:data:`DEVICES`): ``[wsm]``, ``[controller]``
    settings: Mapping[str, Settings] = field(default_factory=dict)
    #: ``[sensors]``' preset, seed and mount (its step and parameters are in ``settings``)
    sensors: Sensors = Sensors()
    document: Mapping[str, Any] = field(default_factory=dict, repr=False, compare=False)
    #: what the checks noticed without refusing the file (a file profile ending before stop)
    notes: tuple[str, ...] = field(default=(), compare=False)

    @property
    def angle_unit(self) -> str:
        """``"deg"`` when an input profile is written in degrees, else ``"rad"``: the
        unit plots show angles in."""
        return "deg" if any(p.unit == "deg" for p in self.inputs.values()) else "rad"

    @property
    def standard(self) -> bool:
        """Whether the system is one of :data:`SYSTEMS` (not a system file)."""
        return self.system in SYSTEMS

    def system_path(self) -> Path:
        """The system file, relative paths taken from the scenario's folder."""
        path = Path(self.system)
        return path if path.is_absolute() else Path(self.source).parent / path


_DEFAULT = Scenario(source="", stop=0.0)
#: the Exudyn solution file a run with ``[outputs] pose = true`` writes into its folder
SOLUTION_FILE = "exudyn_solution.txt"
#: recorded with ``[outputs] pose = true`` beside the poses: what ``atvsim replay`` shows
REPLAY_OUTPUTS = (
    *(f"plant.{n}" for n in ("x", "y", "z", "roll", "pitch", "yaw", "LLT", "speed", "rollover")),
    *(f"plant.Fn_{w}" for w in ("FL", "FR", "RL", "RR")),
    "wsm.alarm",
    "wsm.llt_predicted",
    "controller.intervening",
    "controller.v_cmd",
)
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
    *DEVICES,
    "algorithm",
    "fmi_version",
    "__source__",
}


# ------------------------------------------------------------------ parsing


def _plant_range(name: str) -> dict[str, float]:
    """``lo`` and ``hi`` of the plant parameter ``name``'s range (``plant_exudyn.interface``),
    for :meth:`Problems.number`: a scenario's ground and vehicle keys have no range of their own."""
    from plant_exudyn.interface import RANGES

    return {"lo": RANGES[name].lo, "hi": RANGES[name].hi}


def _parse_vehicle(p: Problems, doc: Mapping[str, Any]) -> Vehicle:
    veh = p.table(doc, "vehicle")
    d = _DEFAULT.vehicle
    p.keys(veh, {"morphology", "drive", "pilot", "lean", "lean_gain", "lean_max", "front_arb_rate",
                 "rear_arb_rate", "start_speed", "parameters"}, "vehicle")  # fmt: skip
    vehicle = Vehicle(
        morphology=p.choice(veh, "morphology", "vehicle", tuple(MORPHOLOGIES), d.morphology),
        drive=p.choice(veh, "drive", "vehicle", tuple(DRIVES), d.drive),
        pilot=p.choice(veh, "pilot", "vehicle", (True, False), d.pilot),
        lean=p.choice(veh, "lean", "vehicle", LEANS, d.lean),
        lean_gain=p.number(veh, "lean_gain", "vehicle", d.lean_gain, lo=0.0, hi=10.0),
        lean_max=p.number(veh, "lean_max", "vehicle", d.lean_max, lo=0.0, hi=math.radians(45)),
        # the plant's own ranges (its -1, the morphology's bar, is what leaving them out says)
        front_arb_rate=p.number(veh, "front_arb_rate", "vehicle", **_plant_range("front_arb_rate")),
        rear_arb_rate=p.number(veh, "rear_arb_rate", "vehicle", **_plant_range("rear_arb_rate")),
        start_speed=_start_speed(p, veh),
        parameters=_parse_values(p, veh, "parameters", "vehicle"),
    )
    if veh.get("lean", "none") != "none" and not veh.get("pilot", False):
        p.add("vehicle.lean", "a lean behaviour needs a pilot: set vehicle.pilot = true")
    return vehicle


def _start_speed(p: Problems, veh: Mapping[str, Any]) -> float | None:
    """``vehicle.start_speed`` [m/s] in the plant's range, the range and its unit named when
    refused."""
    from plant_exudyn.interface import RANGES

    rng = RANGES["start_speed"]
    value = veh.get("start_speed")
    if value is None or (not isinstance(value, bool) and isinstance(value, int | float) and value in rng):
        return None if value is None else float(value)
    p.add(
        "vehicle.start_speed",
        f"must be a speed in [{rng.lo:g}, {rng.hi:g}] {rng.unit} (forward, at most the 30 m/s of a "
        f"speed profile), got {value!r}",
    )
    return None


def _parse_values(p: Problems, table: Mapping[str, Any], k: str, key: str) -> dict[str, Any]:
    values = p.table(table, k, key, "a table of name = value")
    for name, value in values.items():
        if not isinstance(value, bool | int | float | str):
            p.add(f"{key}.{k}.{name}", f"must be a number, boolean or string, got {value!r}")
        elif isinstance(value, float) and not math.isfinite(value):
            p.add(f"{key}.{k}.{name}", f"{value!r} is not a finite number: give a finite value")
    return dict(values)


#: the scenario's keys of each terrain kind, and the plant's ground section they fill
TERRAIN_KINDS = {
    "slope": ("x_start", "transition", "angle"),
    "iso8608": ("class", "seed", "length"),
    "file": ("path",),
}


def _ground_number(
    p: Problems, table: Mapping[str, Any], k: str, key: str, section: str, **kw: Any
) -> float | None:
    """A number of a ground entry, in the range the plant's terrain gives it."""
    from plant_exudyn.terrain import GROUND_KEYS

    lo, hi = GROUND_KEYS[section][k]  # type: ignore[misc]
    return p.number(table, k, key, lo=lo, hi=hi, **kw)


def _entries(p: Problems, ground: Mapping[str, Any], k: str) -> list[tuple[str, dict]]:
    """(key, table) of each entry of the array of tables ``[[ground.k]]``."""
    items = ground.get(k, [])
    if isinstance(items, dict):
        items = [items]
    if not isinstance(items, list) or not all(isinstance(x, dict) for x in items):
        p.add(f"ground.{k}", f"must be an array of tables ([[ground.{k}]])")
        return []
    return [(f"ground.{k}[{i}]", x) for i, x in enumerate(items)]


def _parse_ground(p: Problems, doc: Mapping[str, Any]) -> Ground:
    ground = p.table(doc, "ground")
    p.keys(ground, {"mu", "bank_angle", "patch", "bump", "terrain"}, "ground")
    patches, bumps, parts = [], [], []
    for key, t in _entries(p, ground, "patch"):
        p.keys(t, {"x_min", "x_max", "y_min", "y_max", "mu"}, key)
        values = [
            _ground_number(p, t, k, key, "patch", required=k in ("x_min", "x_max", "mu"))
            for k in ("x_min", "x_max", "mu", "y_min", "y_max")
        ]
        if None not in values[:3]:
            patches.append(Patch(*values))  # type: ignore[arg-type]
    for key, t in _entries(p, ground, "bump"):
        p.keys(t, {"x_start", "length", "height", "y_min", "y_max"}, key)
        values = [
            _ground_number(p, t, k, key, "bump", required=k in ("x_start", "length", "height"))
            for k in ("x_start", "length", "height", "y_min", "y_max")
        ]
        if None not in values[:3]:
            bumps.append(Bump(*values))  # type: ignore[arg-type]
    source = doc.get("__source__", "<scenario>")
    for key, t in _entries(p, ground, "terrain"):
        part = _parse_terrain_part(p, t, key, source)
        if part is not None:
            if any(q.kind == part.kind for q in parts):
                p.add(key, f"a second terrain of kind {part.kind!r}; the ground has at most one of each kind")
            parts.append(part)
    return Ground(
        mu=p.number(ground, "mu", "ground", **_plant_range("mu")),
        bank_angle=p.number(ground, "bank_angle", "ground", **_plant_range("bank_angle")),
        patches=tuple(patches),
        bumps=tuple(bumps),
        terrain=tuple(parts),
    )


def _parse_terrain_part(p: Problems, t: Mapping[str, Any], key: str, source: str) -> TerrainPart | None:
    kind = t.get("kind")
    if kind not in TERRAIN_KINDS:
        p.add(f"{key}.kind", f"{kind!r} is not a terrain kind; valid: {', '.join(map(repr, TERRAIN_KINDS))}")
        return None
    p.keys(t, {"kind", *TERRAIN_KINDS[kind]}, key)
    values: dict[str, Any] = {}
    if kind == "slope":
        for k in TERRAIN_KINDS[kind]:
            values[k] = _ground_number(p, t, k, key, "slope", required=True)
    elif kind == "iso8608":
        from plant_exudyn.terrain import ISO8608_GD

        values["class"] = p.choice(t, "class", key, tuple(ISO8608_GD))
        if "class" not in t:
            p.add(f"{key}.class", "missing; it is required (an ISO 8608 road class, A to H)")
        seed = t.get("seed", 0)
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            p.add(f"{key}.seed", f"must be an integer >= 0, got {seed!r}")
        values["seed"] = seed
        values["length"] = _ground_number(p, t, "length", key, "iso8608", required=True)
    else:
        path = t.get("path")
        if not isinstance(path, str) or not path:
            p.add(f"{key}.path", "missing; it is required (a CSV file of x,y,z[,mu] on a regular grid)")
            return None
        full = Path(path) if Path(path).is_absolute() else Path(source).parent / path
        values["path"] = str(full.resolve())
    return None if None in values.values() else TerrainPart(kind, values)


def _parse_inputs(p: Problems, doc: Mapping[str, Any]) -> dict[str, Profile]:
    inputs = p.table(doc, "inputs", what="a table of input profiles")
    out = {}
    for name, value in inputs.items():
        key = f"inputs.{name}"
        if name not in NAMED_INPUTS and "." not in name:
            p.add(key, f"unknown input; valid: {', '.join(NAMED_INPUTS)} or 'component.variable'")
        profile = parse_profile(value, p, key)
        if profile is not None:
            out[name] = profile
    return out


def _parse_events(p: Problems, doc: Mapping[str, Any]) -> tuple[Event, ...]:
    items = doc.get("events", [])
    if not isinstance(items, list):
        p.add("events", "must be an array of tables ([[events]]) with 'time' and 'set'")
        return ()
    out = []
    for i, ev in enumerate(items):
        key = f"events[{i}]"
        if not isinstance(ev, dict):
            p.add(key, "must be a table with 'time' and 'set'")
            continue
        p.keys(ev, {"time", "set"}, key)
        time = p.number(ev, "time", key, lo=0.0, required=True)
        values = ev.get("set")
        if not isinstance(values, dict) or not values:
            p.add(f"{key}.set", "must be a table of input = value")
            continue
        for name in values:
            if name not in NAMED_INPUTS and "." not in name:
                p.add(
                    f"{key}.set.{name}",
                    f"unknown input; valid: {', '.join(NAMED_INPUTS)} or 'component.variable'",
                )
            p.number(values, name, f"{key}.set")
        if time is not None:
            out.append(Event(time, dict(values)))
    return tuple(out)


def _parse_settings(p: Problems, doc: Mapping[str, Any], name: str) -> Settings:
    table = p.table(doc, name)
    p.keys(table, {"step", "parameters", *(SENSOR_KEYS if name == "sensors" else ())}, name)
    return Settings(p.number(table, "step", name, positive=True), _parse_values(p, table, "parameters", name))


#: ``[sensors]``' keys beside ``step`` and ``parameters``
SENSOR_KEYS = ("preset", "seed", "mount")
#: ``[sensors] mount``'s keys and the plant parameter each sets
MOUNT_KEYS = {"x": "imu_x", "y": "imu_y", "z": "imu_z"}


def _parse_sensors(p: Problems, doc: Mapping[str, Any]) -> Sensors:
    """``[sensors]``' preset, seed and mount, each checked (the mount in the plant's ranges)."""
    from controllers.sensors import PRESETS, SEED

    table = p.table(doc, "sensors")
    d = _DEFAULT.sensors
    preset = p.choice(table, "preset", "sensors", tuple(PRESETS), d.preset)
    seed = table.get("seed", d.seed)
    problem = SEED.problem("seed", seed)
    if problem is not None:
        p.add("sensors.seed", problem.split(": ", 1)[1])
        seed = d.seed
    mount = p.table(table, "mount", "sensors", "a table of x, y, z [m]")
    p.keys(mount, set(MOUNT_KEYS), "sensors.mount")
    xyz = tuple(p.number(mount, k, "sensors.mount", **_plant_range(name)) for k, name in MOUNT_KEYS.items())
    return Sensors(preset, seed, xyz)  # type: ignore[arg-type]


def _parse_outputs(p: Problems, doc: Mapping[str, Any]) -> Outputs:
    out = p.table(doc, "outputs")
    p.keys(out, {"variables", "interval", "pose", "header_units"}, "outputs")
    d = _DEFAULT.outputs
    return Outputs(
        p.strings(out, "variables", "outputs", d.variables),
        p.number(out, "interval", "outputs", lo=1e-6),
        p.choice(out, "pose", "outputs", (True, False), d.pose),
        p.choice(out, "header_units", "outputs", (True, False), d.header_units),
    )


#: Each named input's SI unit (a profile's ``unit`` must have its dimension) and the
#: largest magnitude a quad bike gives it, with the unit a value past it was probably
#: written in: 30 m/s (108 km/h) is past any quad bike's top speed; the front wheels lock
#: at about 35-40 deg of steering; a slope of 60 deg is past any a vehicle can stand on.
INPUT_LIMITS: dict[str, tuple[str, float, str]] = {
    "speed": ("m/s", 30.0, "km/h"),
    "steering": ("rad", math.radians(45.0), "deg"),
    "tilt": ("rad", math.radians(60.0), "deg"),
}


def _check_profiles(p: Problems, scenario: Scenario) -> list[str]:
    """Each named input's profile against its dimension and a quad bike's physical limits
    (:data:`INPUT_LIMITS`), with a hint at the unit meant ("steering reaches 229 deg; did
    you mean unit = "deg"?"); a file profile that ends before ``stop`` is a note (its last
    value is held). Returns the notes."""
    notes = []
    for name, profile in scenario.inputs.items():
        key = f"inputs.{name}"
        limit = INPUT_LIMITS.get(name)
        if _unit_problem(p, key, name, profile):
            continue
        too_long = profile.SAMPLED and scenario.stop / scenario.step > MAX_SAMPLES  # refused apart
        if scenario.stop > 0 and limit is not None and not too_long:
            _, values = (np.asarray(a, dtype=float) for a in profile.table(scenario.stop, scenario.step)[:2])
            peak = float(np.max(np.abs(values))) if values.size else 0.0
            si_unit, most, meant = limit
            if peak > most:
                shown = (
                    f"{peak / unit_of(profile.unit).factor:.4g} {profile.unit}"
                    if profile.unit != "si"
                    else f"{peak:.4g} {si_unit}"
                )
                hint = ""
                guess = unit_of(meant)
                if profile.unit in ("si", si_unit) and guess is not None and peak * guess.factor <= most:
                    hint = f'; did you mean unit = "{meant}"? (then it reaches {peak:.4g} {meant})'
                if si_unit == "rad" and profile.unit in ("si", "rad"):
                    shown += f" ({math.degrees(peak):.4g} deg)"
                most_shown = f"{most / guess.factor:.4g} {meant}" if guess is not None else f"{most:g}"
                p.add(key, f"{name} reaches {shown}, past a quad bike's {most_shown}{hint}")
        times = getattr(profile, "times", ())
        if profile.KIND == "file" and times and times[-1] < scenario.stop - 1e-9:
            notes.append(
                f"{key}: {profile.path} ends at t = {times[-1]:.6g} s, before stop = {scenario.stop:g} s: "
                "its last value is held to the end"
            )
    return notes


def _start_speed_notes(scenario: Scenario) -> list[str]:
    """A note when ``vehicle.start_speed`` is not where the speed profile starts: the
    driver's reference then steps at t = 0 (which a run may mean: a stop from speed)."""
    v0 = scenario.vehicle.start_speed
    if v0 is None or not scenario.standard:
        return []
    speed = scenario.inputs.get("speed")
    first = 0.0
    if speed is not None:
        times, values = speed.table(scenario.stop, scenario.step)[:2]
        first = float(np.interp(0.0, times, values))
    if abs(first - v0) <= 1e-6:
        return []
    where = "inputs.speed starts at" if speed is not None else "no inputs.speed: the reference is"
    return [
        f"vehicle.start_speed: the vehicle starts at {v0:g} m/s, but {where} {first:g} m/s: the "
        "driver's speed reference steps at t = 0"
    ]


def _unit_problem(p: Problems, key: str, name: str, profile: Profile) -> bool:
    """Whether the unit ``profile``'s values were given in (its ``unit``, or its file
    column's) has another dimension than the plant input it drives (the plant's declared
    unit: ``plant_exudyn.interface.units``), adding the problem, naming both."""
    from plant_exudyn.interface import units as plant_units

    declared = profile.declared_unit
    comp, _, var = NAMED_INPUTS.get(name, name).partition(".")
    want_name = plant_units().get(var) if comp == "plant" else None
    want, have = unit_of(want_name), unit_of(declared)
    if want is None or have is None or want.exponents == have.exponents:
        return False
    file = getattr(profile, "file_unit", None)
    target = f"plant.{var} is in {want_name!r} ({want.dimension()})"
    if file:
        p.add(
            f"{key}.column",
            f"{profile.path}'s column '{profile.column}' is in {file!r} ({have.dimension()}), not a unit "
            f"of {name}: {target}; give the column in {want_name} or a unit of its dimension",
        )
    else:
        p.add(
            f"{key}.unit",
            f"{declared!r} is not a unit of {name}; give {want_name} or a unit of its kind "
            f"({declared!r} is {have.dimension()}; {target})",
        )
    return True


def _check_sampled_size(p: Problems, scenario: Scenario) -> None:
    """Refuse a run whose sampled profiles would not fit in memory, before anything runs."""
    sampled = [f"inputs.{k} ({prof.KIND})" for k, prof in scenario.inputs.items() if prof.SAMPLED]
    if scenario.vehicle.lean != "none":
        sampled.append("the pilot's lean (vehicle.lean)")
    stop, step = scenario.stop, scenario.step
    n = stop / step
    if sampled and n > MAX_SAMPLES:
        p.add(
            "stop",
            f"{stop:g} s at the step {step:g} s samples {', '.join(sampled)} at {n:.3g} points, more "
            f"than the limit of {MAX_SAMPLES:.0e}: shorten the run, lengthen the step, or give the "
            "profile as a table",
        )


def _plant_keys(scenario: Scenario) -> dict[str, str]:
    """The scenario key each plant parameter of :func:`_plant_parameters` comes from."""
    keys = {
        "morphology": "vehicle.morphology",
        "drive": "vehicle.drive",
        "pilot": "vehicle.pilot",
        "front_arb_rate": "vehicle.front_arb_rate",
        "rear_arb_rate": "vehicle.rear_arb_rate",
        "start_speed": "vehicle.start_speed",
        "mu": "ground.mu",
        "bank_angle": "ground.bank_angle",
        "ground": "ground",
        **{name: f"sensors.mount.{k}" for k, name in MOUNT_KEYS.items()},
    }
    keys.update({name: f"vehicle.parameters.{name}" for name in scenario.vehicle.parameters})
    return keys


def _check_ground(p: Problems, scenario: Scenario) -> None:
    """The ground as the plant will build it (``plant_exudyn.terrain.parse_ground``: the
    terrain file read and its grid checked, patches that overlap with different grips),
    each problem at its scenario key; and no bump longer than the run can drive (the
    distance the speed profile covers)."""
    from plant_exudyn.terrain import GroundSpecError, parse_ground

    text = ground_text(scenario.ground)
    if not text:
        return
    try:
        parse_ground(text)
    except GroundSpecError as err:
        head, _, rest = err.key.partition(".")
        name = head.split("[")[0]
        if name in TERRAIN_KINDS:
            index = [q.kind for q in scenario.ground.terrain].index(name)
            head = f"terrain[{index}]"
        p.add(f"ground.{head}" + (f".{rest}" if rest else ""), str(err).split(": ", 1)[1])
    speed = scenario.inputs.get("speed")
    if speed is None or not scenario.stop:
        return
    times, values = (np.asarray(a, dtype=float) for a in speed.table(scenario.stop, scenario.step)[:2])
    v = np.abs(values)
    distance = float(
        np.sum(0.5 * (v[1:] + v[:-1]) * np.diff(times)) + v[-1] * max(0.0, scenario.stop - times[-1])
    )
    for i, b in enumerate(scenario.ground.bumps):
        if b.length > distance:
            p.add(
                f"ground.bump[{i}].length",
                f"{b.length:g} m is longer than the run, which drives at most {distance:.4g} m "
                "(the speed profile over the stop time): the vehicle cannot cross it",
            )


def device_step(scenario: Scenario, name: str) -> float:
    """The step [s] of device ``name`` in the scenario's standard system: its section's,
    else the base step (:data:`BASE_STEP_DEVICES`) or two base steps."""
    step = scenario.settings[name].step
    if step is not None:
        return step
    return scenario.step if name in BASE_STEP_DEVICES else 2 * scenario.step


def sample_period(scenario: Scenario, name: str) -> float:
    """The ``sample_period`` [s] of a :data:`SAMPLED_DEVICES` device: its step as the
    master steps it, the whole number of base steps times the base step (the very double
    the master steps it by, so that one sample per step advances the model as before)."""
    return max(round(device_step(scenario, name) / scenario.step), 1) * scenario.step


def _check_sampling(p: Problems, scenario: Scenario, used: list[str]) -> None:
    """A sampled device's sample period is its section's step: a ``sample_period`` among
    its parameters is refused (set the step), and a step outside the period's range too."""
    from controllers.sampling import RANGES

    for name in (n for n in used if n in SAMPLED_DEVICES):
        if "sample_period" in scenario.settings[name].parameters:
            p.add(
                f"{name}.parameters.sample_period",
                f"the {name}'s sample period is its step: set [{name}] step instead (the master "
                f"steps it there, and its FMU samples at that period)",
            )
        problem = RANGES["sample_period"].problem("sample_period", sample_period(scenario, name))
        if problem is not None:
            p.add(f"{name}.step", f"{problem.split(': ', 1)[1]} (the step is the {name}'s sample_period)")


def _check_parameters(p: Problems, scenario: Scenario) -> None:
    """Every parameter a scenario gives its standard system's FMUs, checked as each FMU
    checks it, before anything is built or run: their own ranges (the tables their model
    descriptions' min and max come from) and the rules between parameters that their
    initialisation checks (``fmus.catalog.parameter_problems``). So an out-of-range value
    stops ``atvsim validate``, ``atvsim run`` and a campaign's ``plan`` and ``run`` with
    every such key named (exit 3), not a run that fails when the FMU starts (exit 4). A
    system file's FMUs are checked by the master's validation when it runs."""
    from fmus.catalog import parameter_problems

    if not scenario.standard:
        return
    scalar = bool | int | float | str  # anything else _parse_values has named already
    plant = {k: v for k, v in _plant_parameters(scenario).items() if isinstance(v, scalar)}
    keys = _plant_keys(scenario)
    for name, problem in parameter_problems("plant", plant):
        p.add(keys.get(name or "", "vehicle.parameters"), problem)
    used = [name for name in SYSTEMS[scenario.system].components if name != "plant"]
    _check_sampling(p, scenario, used)
    given = {
        name: {k: v for k, v in scenario.settings[name].parameters.items() if isinstance(v, scalar)}
        for name in used
    }
    if not any(given.values()):
        return  # the learnt and the vehicle's parameters alone are valid (load_params checks them)
    try:
        base = _device_parameters(scenario)
    except SystemFileError as err:
        p.add("vehicle", str(err))
        return
    for name in used:
        for param, problem in parameter_problems(name, given[name], base[name]) if given[name] else ():
            where = f"{name}.parameters" + (f".{param}" if param else "")
            p.add(where, problem if param else f"{problem} (the other parameters {_BASE_TEXT[name]})")


#: what a device's parameters are set over, as a refusal names it
_BASE_TEXT = {
    "wsm": "as learnt for the vehicle",
    "controller": "as learnt for the vehicle",
    "sensors": "the preset's",
    "estimator": "as set for the vehicle",
}


def parse_scenario(doc: Mapping[str, Any], source: str | None = None) -> Scenario:
    """The :class:`Scenario` of a TOML document; raises one :class:`InvalidSystemError`
    listing every problem, each naming the file and the key and what would be valid.

    ``source`` names the file in messages (default: the document's ``"__source__"``).
    """
    source = source or doc.get("__source__", "<scenario>")
    p = Problems(source)
    p.keys(doc, _TOP, "")
    system = doc.get("system", _DEFAULT.system)
    if not isinstance(system, str):
        p.add("system", f"must be one of {', '.join(map(repr, SYSTEMS))} or a system file path")
        system = _DEFAULT.system
    elif system not in SYSTEMS and not system.endswith(".toml"):
        p.add(
            "system",
            f"{system!r} is not valid; valid: {', '.join(map(repr, SYSTEMS))} or a .toml path",
        )
    description = doc.get("description", "")
    if not isinstance(description, str):
        p.add("description", "must be a string")
    stop = p.number(doc, "stop", "", lo=0.0, required=True)
    scenario = Scenario(
        source=source,
        stop=stop if stop is not None else 0.0,
        system=system,
        description=description if isinstance(description, str) else "",
        step=p.number(doc, "step", "", _DEFAULT.step, lo=1e-6, hi=1.0),
        algorithm=p.enum(doc, "algorithm", "", CouplingScheme, _DEFAULT.algorithm),
        fmi_version=p.choice(doc, "fmi_version", "", ("2.0", "3.0"), _DEFAULT.fmi_version),
        stop_when=p.strings(doc, "stop_when", "", _DEFAULT.stop_when),
        vehicle=_parse_vehicle(p, doc),
        ground=_parse_ground(p, doc),
        inputs=_parse_inputs(p, doc),
        events=_parse_events(p, doc),
        outputs=_parse_outputs(p, doc),
        expect=parse_expectations(p, doc.get("expect", [])),
        settings={name: _parse_settings(p, doc, name) for name in DEVICES},
        sensors=_parse_sensors(p, doc),
        document=copy.deepcopy(dict(doc)),
    )
    notes = _check_profiles(p, scenario) + _start_speed_notes(scenario)
    _check_sampled_size(p, scenario)
    _check_ground(p, scenario)
    _check_parameters(p, scenario)
    p.raise_if_any()
    return dataclasses.replace(scenario, notes=tuple(notes)) if notes else scenario


def read_document(path: Path | str) -> dict[str, Any]:
    """The TOML document of a scenario file, with ``"__source__"`` holding its path.

    Raises SystemFileError (missing, unreadable, not TOML).
    """
    doc = read_toml(path, "scenario")
    doc["__source__"] = str(path)
    return doc


def load_scenario(path: Path | str) -> Scenario:
    """Read and parse a scenario file.

    Raises SystemFileError (missing, not TOML) or InvalidSystemError (every problem).
    """
    return parse_scenario(read_document(path))


# ------------------------------------------------------------------ to a system


def _lean_profiles(vehicle: Vehicle, steering: Table, stop: float, dt: float) -> list[InputProfile]:
    if vehicle.lean == "none":
        return []
    times, values, interp = steering
    t = np.arange(0.0, stop + dt / 2, dt)
    delta = (
        np.interp(t, times, values)
        if interp is Interpolation.LINEAR
        else np.asarray(values)[np.maximum(np.searchsorted(times, t, side="right") - 1, 0)]
    )
    gain, cap = vehicle.lean_gain, vehicle.lean_max
    if vehicle.lean in ("in", "out"):
        cmd = np.clip((1.0 if vehicle.lean == "in" else -1.0) * gain * delta, -cap, cap)
        target = "plant.lean_lateral"
    else:
        cmd = np.clip((-1.0 if vehicle.lean == "back" else 1.0) * gain * np.abs(delta), -cap, cap)
        target = "plant.lean_fore_aft"
    return [InputProfile(target, tuple(t), tuple(cmd), Interpolation.LINEAR)]


def _plant_parameters(scenario: Scenario) -> dict[str, Any]:
    veh, ground = scenario.vehicle, scenario.ground
    params: dict[str, Any] = {
        "morphology": MORPHOLOGIES[veh.morphology],
        "drive": DRIVES[veh.drive],
        "pilot": veh.pilot,
    }
    for k in ("front_arb_rate", "rear_arb_rate", "start_speed"):
        if getattr(veh, k) is not None:
            params[k] = getattr(veh, k)
    if ground.mu is not None:
        params["mu"] = ground.mu
    if ground.bank_angle is not None:
        params["bank_angle"] = ground.bank_angle
    text = ground_text(ground)
    if text:
        params["ground"] = text
    for (_, name), value in zip(MOUNT_KEYS.items(), scenario.sensors.mount, strict=True):
        if value is not None:
            params[name] = value
    params.update(veh.parameters)
    return params


def ground_text(ground: Ground) -> str:
    """The plant FMU's ``ground`` parameter for ``ground``: its patches, bumps and terrain
    as the JSON ``plant_exudyn.terrain.parse_ground`` reads (a file by its absolute path
    and its SHA-256, so that the run reads the file that was checked); "" for none."""
    import json

    def drop_none(d: dict) -> dict:
        return {k: v for k, v in d.items() if v is not None}

    doc: dict[str, Any] = {}
    if ground.patches:
        doc["patch"] = [drop_none(dataclasses.asdict(q)) for q in ground.patches]
    if ground.bumps:
        doc["bump"] = [drop_none(dataclasses.asdict(b)) for b in ground.bumps]
    for part in ground.terrain:
        values = dict(part.values)
        sha = _file_sha256(Path(values["path"])) if part.kind == "file" else None
        if sha is not None:
            values["sha256"] = sha
        doc[part.kind] = values
    return json.dumps(doc, sort_keys=True) if doc else ""


def _file_sha256(path: Path) -> str | None:
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        return None  # the plant's reading names the file and the error


def _learnt_file(vehicle: Vehicle) -> Path | None:
    """The learnt parameter file of the scenario's vehicle (see :func:`_learnt_parameters`)."""
    from fmus.wsm.build import vehicle_file

    for path in (vehicle_file(vehicle.morphology, vehicle.pilot), vehicle_file("ISM", vehicle.pilot)):
        if path.is_file():
            return path
    return None


def _file_hash(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()[:16]


def model_identity(scenario: Scenario | Mapping[str, Any]) -> dict[str, str]:
    """What a scenario's models are, beyond its document, for a campaign's run ids.

    For a standard system: the source hash of each atvsim FMU it uses
    (``fmus.catalog.source_hash``) and the hash of the learnt parameter file. For a
    system file: the hashes of the file and of each FMU it names. A document that does
    not parse, or a file that cannot be read, is left out: the run then fails with its
    own clear error.
    """
    from fmus.catalog import source_hash

    if not isinstance(scenario, Scenario):
        try:
            scenario = parse_scenario(scenario)
        except InvalidSystemError:
            return {}
    out: dict[str, str] = {}
    if scenario.standard:
        components = SYSTEMS[scenario.system].components
        for name in components:
            out[name] = source_hash(name)
        learnt = _learnt_file(scenario.vehicle) if set(components) & set(DEVICES) else None
        if learnt is not None:
            out["learnt"] = _file_hash(learnt)
        return out
    path = scenario.system_path()
    try:
        out["system"] = _file_hash(path)
        for comp in load_system(path).components:
            out[comp.name] = _file_hash(Path(comp.fmu))
    except (OSError, SystemFileError, InvalidSystemError):
        pass
    return out


def _learnt_parameters(vehicle: Vehicle) -> dict[str, dict[str, Any]]:
    """The WSM's and the controller's parameters learnt for the scenario's vehicle.

    ``fmus/wsm/vehicles/<morphology>_<pilot|nopilot>.json`` (``python -m atvsim.learn --all``):
    the indicator and the controller must know the vehicle they are on. Each of the four
    vehicles has its own file; a morphology without one would take the ISM's with the
    same pilot (the pilot's mass and height matter more to the LLT than the suspension).
    Without either file the FMUs' defaults (the ISM without pilot) stay. Scenario
    parameters override.
    """
    from controllers.indicator import ParameterFileError, load_params
    from controllers.limiter import LimiterParams
    from fmus.controller.build import start_values as controller_starts
    from fmus.wsm.build import start_values as wsm_starts

    path = _learnt_file(vehicle)
    if path is None:
        return {"wsm": {}, "controller": {}}
    try:
        params = load_params(path)
    except ParameterFileError as err:  # a broken learnt file is invalid input, not an internal error
        raise SystemFileError(
            f"{err} (the learnt parameters of the scenario's vehicle: rerun "
            "`python -m atvsim.learn --all`, or remove the file to use the FMUs' defaults)"
        ) from err
    return {"wsm": wsm_starts(params), "controller": controller_starts(LimiterParams(indicator=params))}


def _device_parameters(scenario: Scenario) -> dict[str, dict[str, Any]]:
    """Each device's parameters before its section's ``parameters``: the WSM's and the
    controller's learnt for the vehicle (:func:`_learnt_parameters`), the sensors' preset
    and seed (``[sensors]``), and the estimator's from the vehicle: its drive, its wheels'
    radii, its roll model (``controllers.estimator.ROLL_MODELS``, measured on each
    of the four vehicles) and the IMU's mount, as the plant has them."""
    from controllers.estimator import ROLL_MODELS
    from fmus.sensors.build import preset_values

    veh = scenario.vehicle
    estimator: dict[str, Any] = {"drive": DRIVES[veh.drive]}
    key = f"{veh.morphology}_{'pilot' if veh.pilot else 'nopilot'}"
    if key in ROLL_MODELS:
        estimator.update(ROLL_MODELS[key].values())
    plant = _plant_parameters(scenario)
    for name in ("wheel_radius_front", "wheel_radius_rear", "wheelbase", *MOUNT_KEYS.values()):
        if name in plant:
            estimator[name] = plant[name]
    sensors = preset_values(scenario.sensors.preset, scenario.sensors.seed)
    return {**_learnt_parameters(veh), "sensors": sensors, "estimator": estimator}


def _standard_system(scenario: Scenario) -> SystemSpec:
    """The components and connections of the scenario's standard system (:data:`SYSTEMS`)."""
    from fmus.catalog import standard_fmu

    dt, system = scenario.step, SYSTEMS[scenario.system]
    version = scenario.fmi_version
    base = _device_parameters(scenario) if set(system.components) & set(DEVICES) else {}
    comps = []
    for name in system.components:
        fmu = standard_fmu(name, version)
        if name == "plant":
            comps.append(ComponentSpec(name, fmu, parameters=_plant_parameters(scenario)))
            continue
        parameters = {**base.get(name, {}), **scenario.settings[name].parameters}
        if name in SAMPLED_DEVICES:  # its FMU samples at its step, in any master (SSP export)
            parameters["sample_period"] = sample_period(scenario, name)
        comps.append(ComponentSpec(name, fmu, step=device_step(scenario, name), parameters=parameters))
    conns = [Connection(a, b, delay=d) for a, b, d in system.connections]
    return SystemSpec(comps, SimulationSpec(step=dt, stop=scenario.stop), conns, source=scenario.source)


def scenario_system(scenario: Scenario) -> SystemSpec:
    """The :class:`SystemSpec` of a scenario."""
    stop, dt = scenario.stop, scenario.step
    base = _standard_system(scenario) if scenario.standard else load_system(scenario.system_path())
    inputs: list[InputProfile] = []
    steering = None
    named = {**NAMED_INPUTS, **(SYSTEMS[scenario.system].inputs if scenario.standard else {})}
    for name, profile in scenario.inputs.items():
        table = profile.table(stop, dt)
        declared = unit_of(profile.declared_unit)  # values in SI: the master checks the dimension
        inputs.append(InputProfile(named.get(name, name), *table, unit=declared and si_name(declared)))
        if name == "steering":
            steering = table
    if steering is not None:
        inputs += _lean_profiles(scenario.vehicle, steering, stop, dt)
    for ev in scenario.events:
        for target, value in ev.values.items():
            target = NAMED_INPUTS.get(target, target)
            inputs = [p for p in inputs if p.target != target] + [
                InputProfile(target, (0.0, float(ev.time)), (0.0, float(value)), Interpolation.PREVIOUS)
            ]
    stop_when = scenario.stop_when
    if any(c.name == "plant" for c in base.components) and ROLLOVER_STOP not in stop_when:
        stop_when = (ROLLOVER_STOP, *stop_when)
    names = list(scenario.outputs.variables)
    names += [n for n in variables_needed(scenario.expect) if n not in names]
    if scenario.outputs.pose and any(c.name == "plant" for c in base.components):
        from plant_exudyn.outputs import POSE_UNITS

        # locals, named exactly ("*" leaves them out), and what the replay shows beside them
        present = {c.name for c in base.components}
        shown = [n for n in REPLAY_OUTPUTS if n.split(".")[0] in present]
        names += [n for n in [*(f"plant.{n}" for n in POSE_UNITS), *shown] if n not in names]
    interval = scenario.outputs.interval
    record = RecordSpec(
        tuple(names), interval if interval is not None else 2 * dt, scenario.outputs.header_units
    )
    present = {c.name for c in base.components}
    watch = base.simulation.watch
    if scenario.standard:
        watch = (*watch, *(w for w in OUTCOME_WATCH if w.split(".")[0] in present and w not in watch))
    sim = SimulationSpec(
        step=dt, stop=stop, start=0.0, algorithm=scenario.algorithm, stop_when=stop_when, watch=watch
    )
    return SystemSpec(
        base.components, sim, base.connections, [*base.inputs, *inputs], record, scenario.source
    )


def run_scenario(
    scenario: Scenario | Mapping[str, Any],
    outdir: Path | str | None = None,
    progress: bool = False,
    trace_fmi: Any = None,
    log_categories: tuple[str, ...] = (),
    step_timeout: float | None = None,
):
    """Build and run a scenario (a record, or a document a campaign edited, parsed here).
    ``trace_fmi``, ``log_categories`` and ``step_timeout``: as :func:`cosim.execution.simulate`'s."""
    from cosim.execution import simulate

    if not isinstance(scenario, Scenario):
        scenario = parse_scenario(scenario)
    # the scenario as resolved (a campaign's overrides applied), for summary.json's provenance
    metadata = {"scenario": {"source": scenario.source, "document": dict(scenario.document)}}
    spec = scenario_system(scenario)
    if scenario.outputs.pose and outdir is not None:
        # the plant also writes its Exudyn coordinates beside the results (atvsim replay --exudyn)
        solution = {"solution_file": str(Path(outdir).resolve() / SOLUTION_FILE)}
        spec = dataclasses.replace(
            spec,
            components=[
                dataclasses.replace(c, parameters={**c.parameters, **solution}) if c.name == "plant" else c
                for c in spec.components
            ],
        )
    from cosim.errors import CosimError

    try:
        result = simulate(
            spec,
            outdir,
            progress=progress,
            metadata=metadata,
            trace_fmi=trace_fmi,
            log_categories=log_categories,
            step_timeout=step_timeout,
            inputs=scenario_inputs(scenario),
            results=(SOLUTION_FILE,),
        )
    except CosimError as err:
        partial = getattr(err, "result", None)
        if partial is not None:
            _write_outcome(partial, outdir)
        raise
    _write_outcome(result, outdir)
    return result


def scenario_inputs(scenario: Scenario) -> list[Path]:
    """The files a scenario reads: itself, its ``file`` profiles' and its terrain files
    (none may lie in the run's output folder, which the run writes)."""
    out = [Path(scenario.source)] if scenario.source and Path(scenario.source).is_file() else []
    base = Path(scenario.source).parent if scenario.source else Path()
    for profile in scenario.inputs.values():
        path = getattr(profile, "path", None)
        if isinstance(path, str) and path:
            out.append(Path(path) if Path(path).is_absolute() else base / path)
    out += [Path(part.values["path"]) for part in scenario.ground.terrain if part.kind == "file"]
    return out


def outcome(result: Any) -> dict[str, Any]:
    """What happened in a run (a :class:`cosim.result.RunResult` of a standard system, its
    ``watch``: :data:`OUTCOME_WATCH`): the rollover and when; the first alarm and the
    number of alarm episodes (rising edges of ``wsm.alarm``); the first intervention and
    their number; the peak |LLT| and its time; the failure and its cause. A quantity of a
    component the system lacks is None."""
    from cosim.observers import EventKind
    from cosim.result import RunStatus

    watch = result.watch

    def rises(ref: str) -> tuple[float | None, int | None]:
        if ref not in watch:
            return None, None
        comp, var = ref.split(".", 1)
        times = [
            e.time
            for e in result.events
            if e.kind is EventKind.CHANGE and e.component == comp and e.message == f"{var}: false -> true"
        ]
        if watch[ref]["initial"]:
            times.insert(0, 0.0)  # on from the start
        return (times[0] if times else None), len(times)

    rolled = watch.get("plant.rollover")
    first_alarm, alarms = rises("wsm.alarm")
    first_intervention, interventions = rises("controller.intervening")
    llt = watch.get("plant.LLT")
    return {
        "status": result.status.value,
        "rollover": None if rolled is None else bool(rolled["final"]),
        "rollover_time": None if rolled is None else rolled["first_change"],
        "first_alarm": first_alarm,
        "alarm_episodes": alarms,
        "first_intervention": first_intervention,
        "interventions": interventions,
        "peak_abs_llt": None if llt is None else llt["peak_abs"],
        "peak_abs_llt_time": None if llt is None else llt["peak_time"],
        "end_time": result.end_time,
        "failure": result.reason if result.status is RunStatus.FAILED else None,
    }


def outcome_line(o: Mapping[str, Any]) -> str:
    """:func:`outcome` in one line, as ``atvsim run`` ends."""
    parts = []
    if o["rollover"] is not None:
        parts.append(f"rollover at {o['rollover_time']:.6g} s" if o["rollover"] else "no rollover")
    if o["alarm_episodes"] is not None:
        parts.append(
            f"first alarm at {o['first_alarm']:.6g} s ({o['alarm_episodes']} alarm episode"
            f"{'s' if o['alarm_episodes'] != 1 else ''})"
            if o["alarm_episodes"]
            else "no alarm"
        )
    if o["interventions"] is not None:
        parts.append(
            f"first intervention at {o['first_intervention']:.6g} s ({o['interventions']} in all)"
            if o["interventions"]
            else "no intervention"
        )
    if o["peak_abs_llt"] is not None:
        parts.append(f"peak |LLT| {o['peak_abs_llt']:.3f} at {o['peak_abs_llt_time']:.6g} s")
    if o["failure"]:
        parts.append(f"failed: {o['failure'].splitlines()[0]}")
    return "outcome: " + ("; ".join(parts) if parts else o["status"])


def _write_outcome(result: Any, outdir: Path | str | None) -> None:
    """Put :func:`outcome` into the run's summary.json."""
    import json

    from cosim.observers import atomic_write

    path = Path(outdir) / "summary.json" if outdir is not None else None
    if path is None or not path.is_file():
        return
    summary = json.loads(path.read_text(encoding="utf-8"))
    summary["outcome"] = outcome(result)
    with atomic_write(path) as f:
        json.dump(summary, f, indent=2)


__all__ = [
    "PROFILE_KINDS",
    "Event",
    "Ground",
    "Outputs",
    "Patch",
    "Scenario",
    "Settings",
    "Vehicle",
    "load_scenario",
    "model_identity",
    "parse_scenario",
    "read_document",
    "run_scenario",
    "scenario_system",
]
