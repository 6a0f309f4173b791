"""The quad-bike plant as an FMI 2.0 co-simulation FMU (pythonfmu) over ``plant_exudyn``.

This file only maps FMI variables onto the stepping API of ``plant_exudyn`` (which knows
nothing of FMI). The model is built when initialization ends, from the parameters then
in force; each ``do_step`` is one ``QuadBikeModel.step``. A rollover makes ``do_step``
return False, which pythonfmu reports as Discard with a termination request: the master
stops cleanly. FMU states hold the full Exudyn state (``QuadBikeModel.save_state``).

The module name is unique to this FMU (pythonfmu issue #228). The ``plant_exudyn``
package travels inside the FMU's resources; the host needs Python 3.11 with exudyn and
numpy (see docs/plant.md).
"""

from __future__ import annotations

import math
from dataclasses import replace

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status

from plant_exudyn.model import build_quad_bike
from plant_exudyn.outputs import OUTPUT_UNITS, PlantInputs
from plant_exudyn.params import Drive, GripPatch, Morphology, default_params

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
}

#: Parameters whose start value (here) means the morphology's own default (default_params):
#: the paper's ISM has two anti-roll bars, the SISM none, so a SISM that was not given a
#: bar rate must not inherit the ISM's.
MORPHOLOGY_DEFAULT = {"internal_step": 0.0, "front_arb_rate": -1.0, "rear_arb_rate": -1.0}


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
_INPUTS = ("steering", "speed_ref", "drive_torque", "brake", "lean_lateral", "lean_fore_aft", "ground_tilt")

# PlantOutputs.flat() names that the FMU spells otherwise ("drive_torque" is an input here)
_FMU_NAME = {
    "a_y": "lateral_acceleration",
    "a_y_cg": "lateral_acceleration_cg",
    "drive_torque": "drive_torque_applied",
}


def _units() -> dict[str, str]:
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
    units.update({_FMU_NAME.get(n, n): u for n, u in OUTPUT_UNITS.items() if u})  # booleans have none
    return units


# The outputs: every name of PlantOutputs.flat() (as the FMU spells it), Boolean where it
# has no unit
_OUTPUTS_REAL = tuple(_FMU_NAME.get(n, n) for n, unit in OUTPUT_UNITS.items() if unit)
_OUTPUTS_BOOL = tuple(_FMU_NAME.get(n, n) for n, unit in OUTPUT_UNITS.items() if not unit)


class atvsim_plant(Fmi2Slave):
    author = "atvsim"
    description = "Exudyn multibody quad bike (ISM/SISM) with tire contact, pilot, anti-roll bars, drivetrain"
    atvsim_units = _units()
    # Every output is a function of the state (no direct feedthrough), but the steering
    # sensor, which reads the steering input.
    atvsim_output_dependencies = {
        **{name: [] for name in (*_OUTPUTS_REAL, *_OUTPUTS_BOOL)},
        "steering_angle": ["steering"],
    }

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        defaults = default_params()
        self.model = None
        self.morphology = 0
        self.drive = 2
        self.pilot = False
        self.stop_on_rollover = True
        self.patch_x_min = 0.0
        self.patch_x_max = 0.0
        self.patch_mu = 1.0
        self._register_parameters(defaults)
        self.speed_control = True
        for name in _INPUTS:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.input))
        self.register_variable(
            Boolean("speed_control", causality=Fmi2Causality.input, variability=Fmi2Variability.discrete)
        )
        for name in _OUTPUTS_REAL:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.output))
        self.register_variable(
            Real(
                "steering_angle",
                causality=Fmi2Causality.output,
                description="steering angle sensor: the steering input applied",
                getter=lambda: self.steering,
            )
        )
        for name in _OUTPUTS_BOOL:
            setattr(self, name, False)
            self.register_variable(
                Boolean(name, causality=Fmi2Causality.output, variability=Fmi2Variability.discrete)
            )

    def _register_parameters(self, defaults) -> None:
        fixed = {"causality": Fmi2Causality.parameter, "variability": Fmi2Variability.fixed}
        for name, (path, _, _) in REAL_PARAMETERS.items():
            setattr(self, name, MORPHOLOGY_DEFAULT.get(name, float(_get(defaults, path))))
            self.register_variable(Real(name, **fixed))
        for name in ("patch_x_min", "patch_x_max", "patch_mu"):
            self.register_variable(Real(name, **fixed))
        self.register_variable(Integer("morphology", description="0: ISM, 1: SISM", **fixed))
        self.register_variable(Integer("drive", description="driven wheels: 2 (rear) or 4", **fixed))
        self.register_variable(Boolean("pilot", description="pilot on board", **fixed))
        self.register_variable(
            Boolean("stop_on_rollover", description="request termination at rollover", **fixed)
        )

    def params(self):
        """The QuadBikeParams described by the FMU's parameters."""
        if self.morphology not in (0, 1) or self.drive not in (2, 4):
            raise ValueError(
                f"morphology must be 0 (ISM) or 1 (SISM), drive 2 or 4; got {self.morphology}, {self.drive}"
            )
        p = default_params(Morphology.ISM if self.morphology == 0 else Morphology.SISM)
        for name, (path, _, _) in REAL_PARAMETERS.items():
            value = float(getattr(self, name))
            if not math.isfinite(value):
                raise ValueError(f"parameter {name} = {value} is not finite")
            if name in MORPHOLOGY_DEFAULT and value == MORPHOLOGY_DEFAULT[name]:
                continue  # the morphology's own default (default_params)
            if name.endswith("_arb_rate") and value < 0.0:
                raise ValueError(
                    f"parameter {name} = {value} N/m: valid are >= 0, or -1 for the morphology's"
                )
            p = _set(p, path, value)
        p = _set(p, "drivetrain.drive", Drive.RWD if self.drive == 2 else Drive.AWD)
        p = _set(p, "pilot.enabled", bool(self.pilot))
        if self.patch_x_max > self.patch_x_min:
            patch = GripPatch(self.patch_x_min, self.patch_x_max, -1e9, 1e9, float(self.patch_mu))
            p = _set(p, "ground.patches", (patch,))
        return p

    def exit_initialization_mode(self):
        self.model = build_quad_bike(self.params())
        self.model.initialize()
        self._copy_outputs(self.model.outputs())

    def _copy_outputs(self, out) -> None:
        for name, value in out.flat().items():
            name = _FMU_NAME.get(name, name)
            setattr(self, name, bool(value) if name in _OUTPUTS_BOOL else value)

    def do_step(self, current_time, step_size):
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
        if self.rollover and self.stop_on_rollover:
            self.log(
                f"rollover at t = {current_time + step_size:.4f} s (LLT = {self.LLT:.3f})", Fmi2Status.warning
            )
            return False
        return True

    def terminate(self):
        if self.model is not None:
            self.model.close()

    def _get_fmu_state(self):
        return {"plant": self.model.save_state(), "rollover": self.rollover}

    def _set_fmu_state(self, state):
        self.model.restore_state(state["plant"])
        self._copy_outputs(self.model.outputs())
