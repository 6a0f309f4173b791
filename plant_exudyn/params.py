"""Parameters of the quad-bike plant, as typed frozen records in SI units.

Every field can be changed with :func:`dataclasses.replace`, e.g.::

    p = default_params(Morphology.SISM)
    p = replace(p, tire=replace(p.tire, mu=0.3))

Sources are marked in each docstring: **[paper]** Tables 1 and 2 of the seed paper,
**[std]** standard vehicle mechanics or anthropometry (de Leva 1996), **[est]** an estimate
from ``physics-notes.md`` or this project, to calibrate, not a fact.

Axes are ISO vehicle axes: x forward, y left, z up. The world frame is the ground frame.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

from .terrain import Bump, GripPatch, HeightField, Roughness, SideSlope, Terrain


class Morphology(enum.Enum):
    """Suspension layout: four independent struts, or front struts plus a rear swing arm."""

    ISM = "ISM"
    SISM = "SISM"


class Drive(enum.Enum):
    """Driven axles; differentials are open (equal torque split between driven wheels)."""

    RWD = "2WD"
    AWD = "4WD"


class Integrator(enum.Enum):
    """Implicit integrator of Exudyn's ``MainSolverImplicitSecondOrder``.

    ``NEWMARK`` (dissipative Newmark, gamma > 1/2) keeps all of its state in the system
    coordinates, so save/restore reproduces a trajectory bit for bit. ``GENERALIZED_ALPHA``
    keeps algorithmic accelerations inside the solver that cannot be written back, so a
    restored run differs from the original by about 1e-11 (relative).
    """

    NEWMARK = "newmark"
    GENERALIZED_ALPHA = "generalized_alpha"


@dataclass(frozen=True)
class Geometry:
    """Vehicle geometry [m].

    Attributes:
        wheelbase: L, rear to front axle [m] **[paper]**.
        track: c, left to right wheel centre, same front and rear [m] **[paper]**.
        cg_height: height of the vehicle's centre of gravity (chassis and wheels, no
            pilot) above ground at rest [m] **[paper]**.
        cg_ahead_of_rear_axle: CG distance ahead of the rear axle [m]; 0.55 m puts 44 % of
            the weight on the front axle **[est]**.
        wheel_radius_front: front wheel (rigid disc) radius [m] **[paper]**.
        wheel_radius_rear: rear wheel radius [m] **[paper]**.
        wheel_width: tire width, for inertia only [m] **[est]**.
    """

    wheelbase: float = 1.25
    track: float = 0.95
    cg_height: float = 0.70
    cg_ahead_of_rear_axle: float = 0.55
    wheel_radius_front: float = 0.33
    wheel_radius_rear: float = 0.33
    wheel_width: float = 0.25


@dataclass(frozen=True)
class Masses:
    """Masses [kg] and chassis inertia [kg m^2].

    Attributes:
        vehicle_mass: m, whole vehicle without pilot: chassis, wheels, swing arm [kg]
            **[paper]**. The chassis gets what the other bodies leave.
        wheel_mass: one wheel with tire, hub and the unsprung part of the strut [kg] **[est]**.
        chassis_inertia: (I_x, I_y, I_z) of the chassis about its CG [kg m^2]; 70 % of a
            250 kg box of 1.6 x 0.9 x 0.6 m **[est]**.
        swing_arm_mass: SISM rear swing arm with rigid axle, without wheels [kg] **[est]**.
    """

    vehicle_mass: float = 250.0
    wheel_mass: float = 10.0
    chassis_inertia: tuple[float, float, float] = (17.0, 43.0, 49.0)
    swing_arm_mass: float = 15.0


@dataclass(frozen=True)
class StrutGeometry:
    """Front view of one side's McPherson strut at the static ride height **[est]**.

    The paper's ISM has McPherson struts at all four corners, and the SISM at the front:
    a lower control arm to a ball joint on the knuckle, and a telescopic strut rigid with
    the knuckle up to a top mount on the chassis. Points are (y, z) [m]: ``y`` outward from
    the vehicle's centre line, ``z`` up from the ground.

    The default is drawn to a quad bike's proportions: 0.95 m track, 0.33 m wheels,
    0.26 m ground clearance under the arm's inner pivot, the ball joint 0.13 m below the
    wheel centre inside the rim, the lower arm sloping down outward (long travel) and the
    strut inclined 12.5 deg inward at the top (kingpin inclinations are 8-15 deg). Its
    instant centre lies 1.27 m inboard of the contact point and 0.46 m up, which puts the
    roll centre at 0.17 m (cars' McPherson fronts: 0.03-0.15 m; a quad's long arms and
    ground clearance raise it). ``tests/test_kinematics.py`` reports it.

    Attributes:
        arm_inner, arm_outer: the lower arm's chassis pivot and its ball joint [m].
        strut_top, strut_bottom: the strut's top mount on the chassis and a point of its
            axis at the knuckle [m].
    """

    arm_inner: tuple[float, float] = (0.12, 0.26)
    arm_outer: tuple[float, float] = (0.40, 0.20)
    strut_top: tuple[float, float] = (0.30, 0.70)
    strut_bottom: tuple[float, float] = (0.40, 0.25)


#: A level arm and a vertical strut: the wheel travels vertically and the roll centre is on
#: the ground (the plant before the strut geometry).
VERTICAL_STRUTS = StrutGeometry(arm_inner=(0.12, 0.20), strut_top=(0.40, 0.70))


@dataclass(frozen=True)
class Suspension:
    """Struts, anti-roll bars and (SISM) the rear swing arm.

    Each independently suspended wheel travels along the direction its McPherson strut
    (:class:`StrutGeometry`) moves it at the ride height (:mod:`plant_exudyn.kinematics`), with a
    linear spring-damper along that line, preloaded so that t = 0 is near static
    equilibrium (the plant then solves for it exactly).

    Attributes:
        front_stiffness / rear_stiffness: wheel rate of one corner, vertical force per
            vertical travel at the wheel [N/m] **[std]**: ride frequencies of 2.1 Hz front
            and 1.95 Hz rear on the corners' sprung masses (45 and 60 kg), in the 1.5-2.5 Hz
            of off-road vehicles. The spring along the inclined travel gets
            ``rate * cos(angle)**2``.
        front_damping / rear_damping: damping at the wheel, vertical [N s/m] **[std]**:
            a ride damping ratio c / (2 sqrt(k m)) of 0.70 on those corners, the top of the
            usual 0.25-0.7 band of low-speed damping (comfort tunings near its bottom, body
            control near its top). It gives the roll mode a damping ratio of 0.47 without
            anti-roll bars (docs/plant.md, step steer).
        strut_length: distance from the wheel centre up to the strut top on the chassis,
            along the travel [m]; only the line of action matters **[est]**.
        front_struts / rear_struts: the strut geometry of the independently suspended
            wheels (the SISM's rear axle has none) **[est]**.
        front_arb_rate / rear_arb_rate: anti-roll bar rate [N/m]: each wheel of the axle gets
            ``-rate * (own travel - other travel)`` and the chassis the opposite pair; 0
            means no bar. The paper's ISM has both bars (:func:`default_params`): 8 kN/m is a
            14.6 mm solid steel bar, 0.6 m between 0.15 m levers, on links at a motion ratio
            of 0.55 to the wheel: rate = (G pi d^4 / (32 l)) / r^2 * MR^2 **[std]**.
        arm_pivot_ahead: SISM swing-arm pivot distance ahead of the rear axle [m] **[est]**.
        arm_pivot_height: SISM pivot height above the rear wheel centre [m] **[est]**.
        arm_stiffness / arm_damping: SISM rear spring-damper between arm (above the axle)
            and chassis [N/m], [N s/m]; about the two rear struts' sum **[est]**. It sits on
            the centre line (a sport quad's mono-shock), so it resists no roll.
        arm_roll_stiffness / arm_roll_damping: SISM roll compliance of the swing-arm and
            axle assembly relative to the chassis, about the longitudinal axis through the
            pivot [N m/rad], [N m s/rad] (pivot bushings, frame and arm torsion). ``inf``
            makes the pivot a pure revolute (the arm cannot roll relative to the chassis)
            **[est]**, see docs/plant.md.
    """

    front_stiffness: float = 8000.0
    rear_stiffness: float = 9000.0
    front_damping: float = 840.0
    rear_damping: float = 1030.0
    strut_length: float = 0.30
    front_struts: StrutGeometry = field(default_factory=StrutGeometry)
    rear_struts: StrutGeometry = field(default_factory=StrutGeometry)
    front_arb_rate: float = 0.0
    rear_arb_rate: float = 0.0
    arm_pivot_ahead: float = 0.50
    arm_pivot_height: float = 0.05
    arm_stiffness: float = 18000.0
    arm_damping: float = 1400.0
    arm_roll_stiffness: float = math.inf
    arm_roll_damping: float = 300.0


@dataclass(frozen=True)
class Tire:
    """Tire/ground contact: Exudyn ``ObjectConnectorRollingDiscPenalty`` (rigid disc).

    Attributes:
        contact_stiffness: penalty normal stiffness [N/m] **[est]** (prototype: 1e5).
        contact_damping: penalty normal damping [N s/m] **[est]**.
        mu: Coulomb friction coefficient of the ground outside patches [1]; 1.0 is
            high grip **[est]**.
        regularisation_velocity: slip speed below which friction grows linearly with
            slip speed (Exudyn's ``dryFrictionProportionalZone``, linear zone) [m/s].
            Smaller is closer to Coulomb but stiffer for Newton **[est]**.
    """

    contact_stiffness: float = 1.0e5
    contact_damping: float = 1.0e3
    mu: float = 1.0
    regularisation_velocity: float = 0.05


@dataclass(frozen=True)
class Ground:
    """The ground: a uniform bank, and the terrain on it (``plant_exudyn.terrain``).

    Attributes:
        bank_angle: bank (cross slope) angle [rad] of the whole ground; modelled by tilting
            gravity about the world x axis. Positive: the right side (-y) is lower, so the
            right wheels carry more and the LLT at rest is positive. Every height below is
            measured in the banked ground's frame.
        patches: regions with their own mu, each limited along and across the path
            (overlapping patches must have one grip). Friction is updated once per
            communication step, at each tire's contact.
        bumps: bumps and hollows: cosine profiles across x, each limited across the path.
        slope: a side slope entered from flat ground (:class:`SideSlope`), or None.
        roughness: ISO 8608 random roughness (:class:`Roughness`), or None.
        height_field: a measured or designed height field (:class:`HeightField`, e.g. from
            :func:`~plant_exudyn.terrain.read_height_field`), or None.

    With no bumps, slope, roughness or field the ground is the plane z = 0 and the plant
    runs as it did before terrain existed. Otherwise each tire meets the terrain at its
    true contact point, through the enveloping model of ``plant_exudyn.terrain``.
    """

    bank_angle: float = 0.0
    patches: tuple[GripPatch, ...] = ()
    bumps: tuple[Bump, ...] = ()
    slope: SideSlope | None = None
    roughness: Roughness | None = None
    height_field: HeightField | None = field(default=None, compare=False)

    @property
    def terrain(self) -> Terrain:
        """The terrain's parts, as ``plant_exudyn.terrain`` evaluates them."""
        return Terrain(self.slope, self.bumps, self.roughness, self.height_field)

    @property
    def flat(self) -> bool:
        """Whether the terrain is the plane z = 0 (a bank and grip patches aside)."""
        return self.terrain.flat


@dataclass(frozen=True)
class Drivetrain:
    """Drive, brakes and the PI speed driver.

    Attributes:
        drive: 2WD (rear) or 4WD; open differentials, equal torque per driven wheel.
        max_drive_torque: limit of the total drive torque at the wheels [N m] **[est]**.
        speed_kp: PI proportional gain, total wheel torque per speed error [N m s/m] **[est]**.
        speed_ki: PI integral gain [N m/m] **[est]**.
        max_brake_torque: brake torque of one wheel at brake = 1 [N m] **[est]**.
        brake_regularisation: wheel spin rate below which the brake torque is
            proportional to spin rate [rad/s], so that a stopped wheel does not chatter.
        max_wheel_spin: governor: a wheel's drive torque fades linearly to zero over the
            last 20 % below this spin rate [rad/s], as an engine at its rev limit; it
            bounds the spin of a lifted wheel behind an open differential **[est]**
            (75 rad/s is 25 m/s at R = 0.33 m).
        center_coupling: 4WD only: viscous coupling between the front and rear axles [N s/m],
            on the difference of their mean wheel surface speeds,
            u = (R_f (w_FL + w_FR) - R_r (w_RL + w_RR)) / 2; each wheel gets the torque
            -c u du/dw_i about its spin axis and the chassis the reaction. 0 (default) is an
            open centre differential (equal torque to all four wheels, nothing more); a
            large value (1e5) is a locked centre shaft, as on most 4WD ATVs, which have no
            centre differential **[est]**. Implicit (an Exudyn ``ObjectGenericODE2``
            damping matrix), so any value is stable.
    """

    drive: Drive = Drive.RWD
    max_drive_torque: float = 400.0
    speed_kp: float = 400.0
    speed_ki: float = 150.0
    max_brake_torque: float = 300.0
    brake_regularisation: float = 10.0
    max_wheel_spin: float = 75.0
    center_coupling: float = 0.0


@dataclass(frozen=True)
class Pilot:
    """Optional pilot: 78 kg, 1.78 m, de Leva (1996) segments **[std]**.

    The pelvis, thighs, shanks and feet are fixed to the seat (merged into the chassis
    body). The torso (trunk above the pelvis, head, arms) is one rigid body on a
    universal hip joint (lateral and fore-aft lean free, yaw fixed), held by a PD
    (Exudyn ``ObjectConnectorRigidBodySpringDamper``) to the commanded lean.

    Attributes:
        enabled: with or without pilot.
        fixed_mass: pelvis 8.71, thighs 2 x 11.04, shanks 2 x 3.38, feet 2 x 1.07 [kg].
        torso_mass: upper+middle trunk 25.19, head 5.41, arms 2 x 3.85 [kg].
        hip_ahead_of_rear_axle: hip point ahead of the rear axle [m] **[est]**.
        hip_height: hip point above ground [m] **[est]**.
        fixed_cg_offset: CG of the fixed segments relative to the hip, (x, z) [m] **[est]**.
        torso_cg_above_hip: torso CG above the hip point [m] **[std]**.
        torso_inertia: (I_x, I_y, I_z) of the torso about its CG [kg m^2] **[est]**.
        lean_stiffness: PD stiffness about lateral and fore-aft lean [N m/rad] **[est]**.
        lean_damping: PD damping [N m s/rad] **[est]**.
    """

    enabled: bool = False
    fixed_mass: float = 39.69
    torso_mass: float = 38.30
    hip_ahead_of_rear_axle: float = 0.45
    hip_height: float = 0.95
    fixed_cg_offset: tuple[float, float] = (0.20, -0.15)
    torso_cg_above_hip: float = 0.30
    torso_inertia: tuple[float, float, float] = (2.0, 1.8, 0.5)
    lean_stiffness: float = 6000.0
    lean_damping: float = 300.0


@dataclass(frozen=True)
class ImuMount:
    """Where the IMU sits on the chassis **[est]**: its axes are the chassis' (x forward,
    y left, z up), and it reads the chassis' angular velocity and the specific force at
    this point (``PlantOutputs.angular_velocity``, ``specific_force``).

    Attributes:
        x, y, z: the mounting point relative to the rear-axle centre, in the chassis frame
            [m]. The default is under the seat: as far ahead of the rear axle as the
            pilot's hip point (``Pilot.hip_ahead_of_rear_axle``), on the centre line,
            0.30 m above the axle (0.63 m above the ground at rest).
    """

    x: float = 0.45
    y: float = 0.0
    z: float = 0.30


@dataclass(frozen=True)
class Solver:
    """Exudyn implicit solver settings.

    Attributes:
        step_size: internal fixed step [s]; 2 ms kept the LLT within 0.01 of a 0.25 ms
            reference in the prototype.
        integrator: see :class:`Integrator`.
        newmark_gamma: Newmark gamma (> 0.5 adds numerical damping); beta follows as
            (gamma + 1/2)^2 / 4. At 0.6 and the 2 ms step the ISM with bars kept a 25 Hz
            limit cycle in steady turns (yaw rate +-2 %, its mean 3.5 % low), gone at 0.65
            and above, and at 0.5 ms; at 0.7 the steady turn equals the 0.5 ms one to 1e-4.
            The numerical damping it adds to the roll mode is about (gamma - 1/2) omega h / 2
            = 0.003.
        spectral_radius: generalized-alpha spectral radius at infinity.
        relative_tolerance: Newton relative tolerance.
        absolute_tolerance: Newton absolute tolerance on Exudyn's residual norm. Exudyn's
            default (1e-10) lies below the residual's round-off floor once the coordinates
            grow: driving straight, modified Newton stalled at a residual of 1.7e-10 at
            x = 255 m (8 m/s) and 127 m (4 m/s) and the step failed. 1e-7 ends only such
            stalled iterations: the Fig. 6-8 run is bit-identical with 1e-10 and 1e-7.
        max_newton_iterations: Newton iterations before the step is declared failed.
        lift_force: a wheel is lifted when its clamped normal force is below this [N].
        tipping_roll: roll angle (against the ground) beyond which rollover is declared
            [rad]; atan((c/2)/h) = 0.60 rad for the bare vehicle.
        lift_duration: on natural ground (``Ground.flat`` false) both wheels of one side
            must stay lifted this long [s] for a rollover (or the roll pass
            ``tipping_roll``): an impact on a bump lifts them for a moment without rolling
            the vehicle over. On flat ground a side's lift is the rollover at once (the
            paper's criterion, |LLT| = 1).
    """

    step_size: float = 0.002
    integrator: Integrator = Integrator.NEWMARK
    newmark_gamma: float = 0.7
    spectral_radius: float = 0.6
    relative_tolerance: float = 1e-6
    absolute_tolerance: float = 1e-5
    max_newton_iterations: int = 12
    lift_force: float = 1.0
    lift_duration: float = 0.25
    tipping_roll: float = math.atan2(0.475, 0.70)


@dataclass(frozen=True)
class QuadBikeParams:
    """All parameters of one quad-bike plant.

    Attributes:
        start_speed: the speed [m/s] at which the vehicle is in steady straight motion at
            t = 0, along its heading (+x): every body moves at it, each wheel spins at
            start_speed / R (rolling without slip), the PI driver's integral holds it, and
            the suspension stands in its static equilibrium. 0 (default): at rest.
    """

    morphology: Morphology = Morphology.ISM
    geometry: Geometry = field(default_factory=Geometry)
    masses: Masses = field(default_factory=Masses)
    suspension: Suspension = field(default_factory=Suspension)
    tire: Tire = field(default_factory=Tire)
    ground: Ground = field(default_factory=Ground)
    drivetrain: Drivetrain = field(default_factory=Drivetrain)
    pilot: Pilot = field(default_factory=Pilot)
    solver: Solver = field(default_factory=Solver)
    imu: ImuMount = field(default_factory=ImuMount)
    start_speed: float = 0.0


#: Rate of each of the paper's ISM anti-roll bars [N/m] (see :class:`Suspension`).
PAPER_ARB_RATE = 8000.0


def default_params(morphology: Morphology = Morphology.ISM) -> QuadBikeParams:
    """Default parameters of the ISM (Table 2) or SISM (Table 1) [paper].

    The ISM is the paper's: McPherson struts at the four corners and front and rear
    anti-roll bars (``PAPER_ARB_RATE`` each). The SISM has McPherson struts at the front
    and the swing arm at the rear, and no bar.

    The SISM gets its Table 1 wheel radii (0.254 m front, 0.230 m rear). For a comparison at
    equal design parameters, as in the paper's Fig. 16, replace ``geometry`` by the ISM's.

    Both run at the 2 ms internal step. The SISM ran at 0.5 ms while the Newmark gamma was
    0.6: its Newton iteration was erratic at 2 ms (10 of 26 closed-loop hazardous turns
    failed). At gamma 0.7 the 52 hazardous turns of ``scenarios/campaigns/hazard.toml``
    (SISM, with and without pilot, open and closed loop) all complete at 2 ms, with the same
    rollovers as at 0.5 ms and LLT peaks within 0.005; a steady circle (6 m/s, 8 deg) has
    the same LLT at 2, 1 and 0.5 ms to 3e-4.
    """
    if morphology is Morphology.ISM:
        bars = Suspension(front_arb_rate=PAPER_ARB_RATE, rear_arb_rate=PAPER_ARB_RATE)
        return QuadBikeParams(morphology=morphology, suspension=bars)
    geometry = Geometry(wheel_radius_front=0.254, wheel_radius_rear=0.230)
    return QuadBikeParams(morphology=morphology, geometry=geometry)
