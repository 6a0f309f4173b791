"""The plant as a flat set of named variables: what an FMU of it exposes, and the code
that maps those variables onto the stepping API (``QuadBikeModel``).

This module knows nothing of FMI: the FMU scripts (``fmus/plant/atvsim_plant.py`` on
pythonfmu for FMI 2.0, ``atvsim_plant3.py`` on pythonfmu3 for FMI 3.0) register these
names with their library's variable types and inherit :class:`FlatPlant` for the rest,
so both FMUs are the same plant by construction.

Call order (the FMU's, on an object whose attributes are the variables)::

    self.init_variables()        # every variable at its start value
    ... the importer sets parameters and inputs as attributes ...
    self.start_model()           # builds and initialises the Exudyn model
    rolled = self.step_model(t, h)   # True when the vehicle has rolled over and stops
    self.close_model()
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from types import MappingProxyType

from .errors import PlantParameterError
from .outputs import OUTPUT_UNITS, POSE_UNITS, PlantInputs
from .params import Drive, GripPatch, Morphology, default_params
from .solution import SolutionRecorder
from .terrain import GroundSpecError, parse_ground

# .model (Exudyn) is imported when the model is built (FlatPlant.start_model), so that the
# application reads these tables without importing Exudyn

# name -> (path in QuadBikeParams, unit, description): the Real parameters exposed.
REAL_PARAMETERS = {
    "mu": ("tire.mu", "1", "Coulomb friction coefficient of the ground"),
    "bank_angle": ("ground.bank_angle", "rad", "ground bank angle, > 0 raises the left side"),
    "vehicle_mass": ("masses.vehicle_mass", "kg", "vehicle mass without pilot"),
    "wheelbase": ("geometry.wheelbase", "m", "wheelbase L"),
    "track": ("geometry.track", "m", "track c"),
    "cg_height": ("geometry.cg_height", "m", "CG height at rest, without pilot"),
    "cg_ahead_of_rear_axle": ("geometry.cg_ahead_of_rear_axle", "m", "CG ahead of the rear axle"),
    "wheel_radius_front": ("geometry.wheel_radius_front", "m", "front wheel radius"),
    "wheel_radius_rear": ("geometry.wheel_radius_rear", "m", "rear wheel radius"),
    "front_stiffness": ("suspension.front_stiffness", "N/m", "front wheel rate"),
    "rear_stiffness": ("suspension.rear_stiffness", "N/m", "rear wheel rate"),
    "front_damping": ("suspension.front_damping", "N.s/m", "front strut damping"),
    "rear_damping": ("suspension.rear_damping", "N.s/m", "rear strut damping"),
    "front_arb_rate": (
        "suspension.front_arb_rate",
        "N/m",
        "front anti-roll bar rate, 0: none, -1: the morphology's (ISM 8000, SISM none)",
    ),
    "rear_arb_rate": (
        "suspension.rear_arb_rate",
        "N/m",
        "rear anti-roll bar rate, 0: none, -1: the morphology's (ISM 8000; the SISM has none)",
    ),
    "max_drive_torque": ("drivetrain.max_drive_torque", "N.m", "drive torque limit"),
    "speed_kp": ("drivetrain.speed_kp", "N.s", "PI driver proportional gain"),
    "speed_ki": ("drivetrain.speed_ki", "N", "PI driver integral gain"),
    "internal_step": ("solver.step_size", "s", "Exudyn's internal step; 0: the morphology's"),
    "imu_x": ("imu.x", "m", "IMU mounting point ahead of the rear-axle centre (chassis frame)"),
    "imu_y": ("imu.y", "m", "IMU mounting point left of the rear-axle centre (chassis frame)"),
    "imu_z": ("imu.z", "m", "IMU mounting point above the rear-axle centre (chassis frame)"),
    "start_speed": (
        "start_speed",
        "m/s",
        "speed of steady straight motion at t = 0 along the heading (+x): every body moves at it, the "
        "wheels roll at start_speed / R without slip, the PI driver's integral holds it, the suspension "
        "in its static equilibrium; 0: at rest",
    ),
}

#: Parameters whose start value (here) means the morphology's own default (default_params):
#: the paper's ISM has two anti-roll bars, the SISM none, so a SISM that was not given a
#: bar rate must not inherit the ISM's.
MORPHOLOGY_DEFAULT = {"internal_step": 0.0, "front_arb_rate": -1.0, "rear_arb_rate": -1.0}


@dataclass(frozen=True)
class Range:
    """The valid values of one plant parameter: ``lo <= value <= hi`` (both inclusive),
    in ``unit`` (FMI's spelling; ``"1"``: dimensionless).

    ``integer``: only ``int`` values. ``choices``: only these values of ``[lo, hi]`` (the
    driven wheels, 2 or 4). ``sentinel``: a value outside ``[lo, hi]`` that is valid too
    and means the morphology's own default (:data:`MORPHOLOGY_DEFAULT`). FMI's min and
    max can say an interval only: a model description declares ``[min(lo, sentinel), hi]``
    and the values between it and this range (a bar rate of -0.5, a step of 1e-6 s, 3
    driven wheels) are refused by :func:`parameter_problems`, when the plant starts and,
    before any run, by the application. (``controllers.ranges.Range`` is the same record
    for the models; ``plant_exudyn`` imports nothing beside it.)
    """

    lo: float
    hi: float
    unit: str = "1"
    integer: bool = False
    choices: tuple[int, ...] = ()
    sentinel: float | None = None

    @property
    def declared(self) -> tuple[float, float]:
        """The model description's (min, max): the interval holding every valid value."""
        return (self.lo if self.sentinel is None else min(self.lo, self.sentinel)), self.hi

    def __contains__(self, value: object) -> bool:
        if isinstance(value, bool) or not isinstance(value, int | float):
            return False
        if self.integer and not isinstance(value, int):
            return False
        if self.sentinel is not None and value == self.sentinel:
            return True
        return self.lo <= value <= self.hi and (not self.choices or value in self.choices)

    def problem(self, name: str, value: object) -> str | None:
        """None when ``value`` is valid; else a message naming it and what would be valid."""
        if value in self:
            return None
        unit = "" if self.unit == "1" else f" {self.unit}"
        if self.choices:
            return f"{name} = {value!r}: must be {' or '.join(map(str, self.choices))}"
        lo, hi = f"{self.lo:.15g}", f"{self.hi:.15g}"
        if self.sentinel is not None:
            return (
                f"{name} = {value!r}{unit}: valid are >= {lo}, or {self.sentinel:.15g} (the morphology's "
                f"own), up to {hi}{unit}"
            )
        return f"{name} = {value!r}: must be {'an integer ' if self.integer else ''}in [{lo}, {hi}]{unit}"


#: The valid range of every Real and Integer parameter: physical and wide (a quad bike of
#: 100-600 kg and 1-2 m, a pilot on it), the only statement of them. Both plant FMUs
#: declare them as min and max (``fmus/build.py``); the plant refuses a value outside
#: when it starts (:meth:`FlatPlant.params`), and the application before any run.
RANGES: dict[str, Range] = {
    # the tire model's Coulomb friction: from ice to a racing tire on dry asphalt
    "mu": Range(0.01, 2.0),
    # beyond 0.5 rad (29 deg) the vehicle has no static equilibrium (docs/plant.md, tilt table)
    "bank_angle": Range(-0.5, 0.5, "rad"),
    # the chassis gets what the wheels (4 x 10 kg) and the SISM's swing arm (15 kg) leave
    "vehicle_mass": Range(100.0, 2000.0, "kg"),
    "wheelbase": Range(0.5, 3.0, "m"),
    "track": Range(0.5, 2.0, "m"),
    "cg_height": Range(0.2, 2.0, "m"),
    "cg_ahead_of_rear_axle": Range(0.0, 3.0, "m"),
    "wheel_radius_front": Range(0.15, 0.6, "m"),
    "wheel_radius_rear": Range(0.15, 0.6, "m"),
    "front_stiffness": Range(1e3, 1e6, "N/m"),
    "rear_stiffness": Range(1e3, 1e6, "N/m"),
    "front_damping": Range(0.0, 1e5, "N.s/m"),
    "rear_damping": Range(0.0, 1e5, "N.s/m"),
    "front_arb_rate": Range(0.0, 1e6, "N/m", sentinel=MORPHOLOGY_DEFAULT["front_arb_rate"]),
    "rear_arb_rate": Range(0.0, 1e6, "N/m", sentinel=MORPHOLOGY_DEFAULT["rear_arb_rate"]),
    "max_drive_torque": Range(0.0, 1e4, "N.m"),
    "speed_kp": Range(0.0, 1e5, "N.s"),
    "speed_ki": Range(0.0, 1e5, "N"),
    # Exudyn's fixed step: below 10 us a run costs 200 times the default's 2 ms
    "internal_step": Range(1e-5, 0.01, "s", sentinel=MORPHOLOGY_DEFAULT["internal_step"]),
    # a point on the vehicle: from 1 m behind the rear axle to 3 m ahead of it (the longest
    # wheelbase), 1 m to either side, from 0.5 m below the axle to 2 m above it
    "imu_x": Range(-1.0, 3.0, "m"),
    "imu_y": Range(-1.0, 1.0, "m"),
    "imu_z": Range(-0.5, 2.0, "m"),
    # forward only, up to the 30 m/s (108 km/h) past any quad bike's top speed, the bound of a
    # scenario's speed profile (atvsim/scenario.py INPUT_LIMITS)
    "start_speed": Range(0.0, 30.0, "m/s"),
    # a position on the ground (1e9: beyond any run, as the patch's lateral extent)
    "patch_x_min": Range(-1e9, 1e9, "m"),
    "patch_x_max": Range(-1e9, 1e9, "m"),
    "patch_mu": Range(0.01, 2.0),
    "solution_interval": Range(1e-4, 1e3, "s"),
    "morphology": Range(0, 1, integer=True),
    "drive": Range(2, 4, integer=True, choices=(2, 4)),
}


#: each ranged parameter's (min, max) as a model description declares it (fmus/build.py)
DECLARED_RANGES = {name: rng.declared for name, rng in RANGES.items()}


def parameter_problems(values: Mapping[str, object]) -> list[str]:
    """Every value of ``values`` (parameter name -> value) outside its :data:`RANGES`
    entry, as messages naming the parameter and what would be valid. Names without a
    range (the Booleans, the solution file) are not checked here."""
    out = []
    for name, value in values.items():
        rng = RANGES.get(name)
        problem = None if rng is None else rng.problem(name, value)
        if problem is not None:
            out.append(problem)
    return out


def _get(obj, path: str):
    for part in path.split("."):
        obj = getattr(obj, part)
    return obj


def _set(obj, path: str, value):
    head, _, rest = path.partition(".")
    if not rest:
        return replace(obj, **{head: value})
    return replace(obj, **{head: _set(getattr(obj, head), rest, value)})


#: The Real inputs (PlantInputs' fields of the same names).
INPUTS = ("steering", "speed_ref", "drive_torque", "brake", "lean_lateral", "lean_fore_aft", "ground_tilt")

# PlantOutputs.flat() names that the FMU spells otherwise ("drive_torque" is an input here)
FMU_NAME = {
    "a_y": "lateral_acceleration",
    "a_y_cg": "lateral_acceleration_cg",
    "drive_torque": "drive_torque_applied",
}


def units() -> dict[str, str]:
    units = {name: unit for name, (_, unit, _) in REAL_PARAMETERS.items()}
    units.update(
        {
            "steering": "rad",
            "speed_ref": "m/s",
            "drive_torque": "N.m",
            "brake": "1",
            "lean_lateral": "rad",
            "lean_fore_aft": "rad",
            "ground_tilt": "rad",
            "steering_angle": "rad",
            "patch_x_min": "m",
            "patch_x_max": "m",
            "patch_mu": "1",
        }
    )
    units.update({FMU_NAME.get(n, n): u for n, u in OUTPUT_UNITS.items() if u})  # booleans have none
    units.update(POSE_UNITS)
    units["solution_interval"] = "s"
    return units


# The outputs: every name of PlantOutputs.flat() (as the FMU spells it), Boolean where it
# has no unit
OUTPUTS_REAL = tuple(FMU_NAME.get(n, n) for n, unit in OUTPUT_UNITS.items() if unit)
OUTPUTS_BOOL = tuple(FMU_NAME.get(n, n) for n, unit in OUTPUT_UNITS.items() if not unit)


#: Every output is a function of the state (no direct feedthrough) but the steering
#: sensor, which reads the steering input.
OUTPUT_DEPENDENCIES = {
    **{name: [] for name in (*OUTPUTS_REAL, *OUTPUTS_BOOL)},
    "steering_angle": ["steering"],
}

#: Integer and Boolean parameters: name -> description.
INTEGER_PARAMETERS = {"morphology": "0: ISM, 1: SISM", "drive": "driven wheels: 2 (rear) or 4"}
BOOLEAN_PARAMETERS = {"pilot": "pilot on board", "stop_on_rollover": "request termination at rollover"}
#: the Exudyn solution file the plant writes when it stops (plant_exudyn/solution.py), and
#: its interval; "" writes none
SOLUTION_PARAMETERS = {
    "solution_file": ("String", "", "write the Exudyn coordinates into this file (empty: none)"),
    "solution_interval": ("Real", 0.02, "interval of the Exudyn solution file's rows [s]"),
}
PATCH_PARAMETERS = ("patch_x_min", "patch_x_max", "patch_mu")
#: the terrain, as text: so that any master and any SSP archive runs the same ground
GROUND_PARAMETERS = {
    "ground": (
        "String",
        "",
        "the terrain as JSON (plant_exudyn.terrain.parse_ground): bumps, grip patches, a side slope, "
        "ISO 8608 roughness, a height-field file; empty: flat (the bank is bank_angle)",
    ),
}


_WHEELS = {"FL": "front left", "FR": "front right", "RL": "rear left", "RR": "rear right"}

#: Every input's and output's description, with its sign convention (axes: ISO, x forward,
#: y left, z up; "left" is the driver's left), as the model description carries it.
DESCRIPTIONS: dict[str, str] = {
    "steering": "front wheels' steering angle command, > 0 turns left",
    "speed_ref": "the PI driver's speed reference (speed_control true), > 0 forward",
    "drive_torque": "total drive torque at the driven wheels when speed_control is false, > 0 forward",
    "brake": "brake command, 0 (none) to 1 (the full brake torque)",
    "lean_lateral": "the pilot's commanded torso lean, > 0 to the left (into a left turn)",
    "lean_fore_aft": "the pilot's commanded torso lean, > 0 forward",
    "ground_tilt": "a tilt of the ground added to bank_angle, > 0 raises the left side (a tilt table)",
    "speed_control": "true: the PI driver follows speed_ref; false: drive_torque is applied as given",
    "LLT": "lateral load transfer (right - left) / total of the normal forces: > 0 loads the right "
    "wheels (a left turn), +-1 when one side carries everything",
    "yaw_rate": "chassis angular velocity about the chassis z axis, > 0 turning left",
    "roll": "chassis roll against the ground, > 0 with the left side up",
    "pitch": "chassis pitch against the ground, > 0 nose down (ISO: about y, left)",
    "yaw": "chassis heading against the world x axis, > 0 to the left",
    "speed": "horizontal speed of the rear-axle centre, >= 0",
    "forward_speed": "rear-axle centre velocity along the chassis heading, > 0 forward",
    "lateral_acceleration": "rear-axle centre acceleration to the heading's horizontal left (kinematic, "
    "without gravity), > 0 in a left turn",
    "lateral_acceleration_cg": "the same acceleration at the chassis CG, > 0 to the left",
    "x": "rear-axle centre x in the world frame (the start heading)",
    "y": "rear-axle centre y in the world frame, > 0 left of the start",
    "z": "rear-axle centre height in the world frame",
    "drive_torque_applied": "total drive torque applied at the wheels during the step, > 0 forward",
    "cross_slope": "the ground's bank across the heading (an inclinometer's reading), > 0 with the left "
    "side higher",
    "seat_acc_z": "the seat's vertical acceleration against gravity (kinematic), > 0 up",
    "steering_angle": "steering angle sensor: the steering applied, > 0 left",
    "rollover": "rollover declared (two wheels of one side lifted, or roll past tipping); latched",
    **{
        f"omega_{a}": f"chassis angular velocity about the chassis {a} axis (a gyro's truth), right-handed"
        for a in "xyz"
    },
    **{
        f"specific_force_{a}": "specific force (acceleration minus gravity) at the IMU mount along the "
        f"chassis {a} axis (an accelerometer's truth): +9.81 along z at rest on level ground"
        for a in "xyz"
    },
    **{
        f"Fn_{w}": f"{n} tire normal force, unclamped (< 0: the penalty contact pulls)"
        for w, n in _WHEELS.items()
    },
    **{
        f"alpha_{w}": f"{n} tire sideslip angle atan(V_y / V_x), > 0 when it slides left"
        for w, n in _WHEELS.items()
    },
    **{
        f"g_{w}": f"{n} longitudinal slip (R omega - V_x) / max(|V_x|, |R omega|), > 0 driving"
        for w, n in _WHEELS.items()
    },
    **{
        f"lifted_{w}": f"{n} wheel lifted (its normal force below the lift threshold)"
        for w, n in _WHEELS.items()
    },
    **{
        f"wheel_spin_{w}": f"{n} wheel's spin about its axle, > 0 rolling forward" for w, n in _WHEELS.items()
    },
    "patch_x_min": "a grip patch across the whole path from x = patch_x_min ...",
    "patch_x_max": "... to x = patch_x_max (none when patch_x_max <= patch_x_min)",
    "patch_mu": "the grip patch's friction coefficient",
}


#: The inputs' and outputs' ranges by definition, declared as their min and max (a
#: parameter's are its :data:`RANGES`)
SIGNAL_RANGES: dict[str, tuple[float, float]] = {
    "brake": (0.0, 1.0),
    "LLT": (-1.0, 1.0),
    **{f"g_{w}": (-1.0, 1.0) for w in _WHEELS},
}


def _pose_description(name: str) -> str:
    """``pose_chassis_qw`` -> "replay pose: chassis orientation quaternion w (world frame)"."""
    body, _, axis = name.removeprefix("pose_").rpartition("_")
    body = body.replace("wheel_", "wheel ").replace("travel", "suspension travel")
    if name.startswith("pose_travel_"):
        return f"replay pose: {_WHEELS.get(axis, axis)} suspension travel"
    what = "orientation quaternion " + axis[1:] if axis.startswith("q") else "position " + axis
    return f"replay pose: {body} {what} (world frame)"


def variables(plant) -> list[tuple[str, str, str, str | None, dict]]:
    """Every variable as ``(type, name, causality, variability, extra)``, in value-reference
    order: type ``Real``, ``Integer`` or ``Boolean``; causality ``parameter``, ``input`` or
    ``output``; variability ``fixed``, ``discrete`` or None (the FMI default); ``extra``
    the description and, for the steering sensor, the getter reading ``plant``'s input.
    An FMU script maps these onto its library's variable classes."""
    out: list[tuple[str, str, str, str | None, dict]] = []
    out += [("Real", n, "parameter", "fixed", {"description": d}) for n, (_, _, d) in REAL_PARAMETERS.items()]
    out += [("Real", n, "parameter", "fixed", {"description": DESCRIPTIONS[n]}) for n in PATCH_PARAMETERS]
    out += [("Integer", n, "parameter", "fixed", {"description": d}) for n, d in INTEGER_PARAMETERS.items()]
    out += [("Boolean", n, "parameter", "fixed", {"description": d}) for n, d in BOOLEAN_PARAMETERS.items()]
    out += [("Real", n, "input", None, {"description": DESCRIPTIONS[n]}) for n in INPUTS]
    out.append(
        ("Boolean", "speed_control", "input", "discrete", {"description": DESCRIPTIONS["speed_control"]})
    )
    out += [("Real", n, "output", None, {"description": DESCRIPTIONS[n]}) for n in OUTPUTS_REAL]
    sensor = {
        "description": DESCRIPTIONS["steering_angle"],
        "getter": lambda: plant.steering,
    }
    out.append(("Real", "steering_angle", "output", None, sensor))
    out += [("Boolean", n, "output", "discrete", {"description": DESCRIPTIONS[n]}) for n in OUTPUTS_BOOL]
    # the poses for a replay: locals, read on demand, so that "*" (every output) leaves
    # them out and only a run that asks for them pays for them
    out += [
        (
            "Real",
            n,
            "local",
            None,
            {"description": _pose_description(n), "getter": lambda n=n: plant.pose_value(n)},
        )
        for n in POSE_UNITS
    ]
    out += [
        (typ, n, "parameter", "fixed", {"description": d}) for n, (typ, _, d) in SOLUTION_PARAMETERS.items()
    ]
    out += [
        (typ, n, "parameter", "fixed", {"description": d}) for n, (typ, _, d) in GROUND_PARAMETERS.items()
    ]
    return out


def parameter_types() -> dict[str, str]:
    """Every parameter's name -> its type (``Real``, ``Integer``, ``Boolean``, ``String``)."""
    return {name: typ for typ, name, causality, _, _ in variables(None) if causality == "parameter"}


class FlatPlant:
    """The plant behind flat variables (attributes named as in the tables above).

    An FMU script's class derives from this and from its library's slave class; the
    class attributes are what the FMU builder (``fmus/build.py``) and pythonfmu read."""

    author = "atvsim"
    description = "Exudyn multibody quad bike (ISM/SISM) with tire contact, pilot, anti-roll bars, drivetrain"
    atvsim_units = units()
    atvsim_output_dependencies = OUTPUT_DEPENDENCIES
    atvsim_ranges = MappingProxyType({**DECLARED_RANGES, **SIGNAL_RANGES})

    def register_variables(self, types: dict, causality: type, variability: type) -> None:
        """Register :func:`variables` with an FMU library: ``types`` maps ``Real``,
        ``Integer``, ``Boolean`` and ``String`` to its variable classes, ``causality`` and
        ``variability`` are its enumerations (looked up by member name)."""
        for typ, name, caus, var, extra in variables(self):
            kinds = {"causality": causality[caus]}
            if var is not None:
                kinds["variability"] = variability[var]
            self.register_variable(types[typ](name, **kinds, **extra))

    def init_variables(self) -> None:
        """Set every variable to its start value."""
        defaults = default_params()
        self.model = None
        self._pose_flat: tuple[float, dict[str, float]] | None = None
        self.morphology = 0
        self.drive = 2
        self.pilot = False
        self.stop_on_rollover = True
        self.patch_x_min = 0.0
        self.patch_x_max = 0.0
        self.patch_mu = 1.0
        for name, (_, start, _) in (*SOLUTION_PARAMETERS.items(), *GROUND_PARAMETERS.items()):
            setattr(self, name, start)
        self._solution = None
        for name, (path, _, _) in REAL_PARAMETERS.items():
            setattr(self, name, MORPHOLOGY_DEFAULT.get(name, float(_get(defaults, path))))
        self.speed_control = True
        for name in INPUTS:
            setattr(self, name, 0.0)
        for name in OUTPUTS_REAL:
            setattr(self, name, 0.0)
        for name in OUTPUTS_BOOL:
            setattr(self, name, False)

    def params(self):
        """The QuadBikeParams described by the parameters.

        Raises PlantParameterError (a ValueError) naming every parameter outside its
        range (:data:`RANGES`) and what would be valid."""
        problems = parameter_problems({name: getattr(self, name) for name in RANGES})
        if problems:
            raise PlantParameterError(problems)
        p = default_params(Morphology.ISM if self.morphology == 0 else Morphology.SISM)
        for name, (path, _, _) in REAL_PARAMETERS.items():
            value = float(getattr(self, name))
            if name in MORPHOLOGY_DEFAULT and value == MORPHOLOGY_DEFAULT[name]:
                continue  # the morphology's own default (default_params)
            p = _set(p, path, value)
        p = _set(p, "drivetrain.drive", Drive.RWD if self.drive == 2 else Drive.AWD)
        p = _set(p, "pilot.enabled", bool(self.pilot))
        patches: tuple[GripPatch, ...] = ()
        if self.patch_x_max > self.patch_x_min:
            patches = (GripPatch(self.patch_x_min, self.patch_x_max, -1e9, 1e9, float(self.patch_mu)),)
        if self.ground:
            try:
                terrain = parse_ground(self.ground)
            except GroundSpecError as err:
                raise PlantParameterError([f"ground: {err}"]) from err
            terrain["patches"] = (*patches, *terrain["patches"])
            p = replace(p, ground=replace(p.ground, **terrain))
        elif patches:
            p = _set(p, "ground.patches", patches)
        return p

    def start_model(self) -> None:
        """Build the model from the parameters in force and compute its outputs.

        Raises PlantParameterError for a parameter outside its range, before anything is
        built."""
        from .model import build_quad_bike

        self.model = build_quad_bike(self.params())
        self.model.initialize()
        self._copy_outputs(self.model.outputs())
        if self.solution_file:
            self._solution = SolutionRecorder(float(self.solution_interval))
            self._solution.record(self.model)

    def _copy_outputs(self, out) -> None:
        for name, value in out.flat().items():
            name = FMU_NAME.get(name, name)
            setattr(self, name, bool(value) if name in OUTPUTS_BOOL else value)

    def step_model(self, current_time: float, step_size: float) -> bool:
        """One step with the inputs in force; True when the vehicle rolled over and the
        run should stop (``stop_on_rollover``)."""
        self.model.set_inputs(
            PlantInputs(
                steering=self.steering,
                speed_ref=self.speed_ref,
                drive_torque=self.drive_torque,
                speed_control=bool(self.speed_control),
                brake=self.brake,
                lean_lateral=self.lean_lateral,
                lean_fore_aft=self.lean_fore_aft,
                ground_tilt=self.ground_tilt,
            )
        )
        self._copy_outputs(self.model.step(current_time, step_size))
        if self._solution is not None:
            self._solution.record(self.model)
        return bool(self.rollover and self.stop_on_rollover)

    def pose_value(self, name: str) -> float:
        """One ``pose_*`` value at the model's time (0 before the model is built)."""
        if self.model is None:  # built and initialised together, in start_model
            return 0.0
        if self._pose_flat is None or self._pose_flat[0] != self.model.time:
            self._pose_flat = (self.model.time, self.model.pose().flat())
        return self._pose_flat[1][name]

    def rollover_message(self, current_time: float, step_size: float) -> str:
        return f"rollover at t = {current_time + step_size:.4f} s (LLT = {self.LLT:.3f})"

    def close_model(self) -> None:
        """Finish the model; write the Exudyn solution file if one was asked for."""
        if self._solution is not None and self._solution.rows:
            self._solution.write(self.solution_file)
            self._solution = None
        if self.model is not None:
            self.model.close()

    def save_model(self) -> dict:
        return {"plant": self.model.save_state(), "rollover": self.rollover}

    def restore_model(self, state: dict) -> None:
        self.model.restore_state(state["plant"])
        self._copy_outputs(self.model.outputs())


#: the start values an SSP export gives the plant FMU, in its ``resources/`` folder
#: (``fmus.build.set_python_fmu_starts``)
DEFAULTS_RESOURCE = "atvsim_defaults.json"


def read_defaults(resources: str | None) -> dict:
    """The start values in ``resources/atvsim_defaults.json`` of the running FMU (name ->
    value), or none: the FMU's slaves set them over :meth:`FlatPlant.init_variables`'
    defaults, so that an exported component runs its parameters in a master that sets
    none. A file that is not a JSON object of names raises PlantParameterError."""
    import json
    from pathlib import Path

    if not resources:
        return {}
    path = Path(resources) / DEFAULTS_RESOURCE
    if not path.is_file():
        return {}
    try:
        values = json.loads(path.read_text())
    except (OSError, ValueError) as err:
        raise PlantParameterError(f"{DEFAULTS_RESOURCE}: not readable JSON ({err})") from err
    if not isinstance(values, dict) or not all(isinstance(k, str) for k in values):
        raise PlantParameterError(f"{DEFAULTS_RESOURCE}: not an object of variable names and values")
    return values
