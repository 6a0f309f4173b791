"""The stepping API of the quad-bike plant.

Order of use (preconditions are checked and raise :class:`PlantUsageError`):

1. ``model = build_quad_bike(params)``: assembles the Exudyn system at rest (t = 0).
2. ``model.initialize()``: initializes Exudyn's implicit solver once.
3. ``model.set_inputs(PlantInputs(...))``: inputs held over the next steps.
4. ``model.step(t, h)``: advances from t (must equal ``model.time``) to t + h [s].
5. ``model.outputs()``: the :class:`PlantOutputs` at ``model.time``.
6. ``state = model.save_state()`` / ``model.restore_state(state)`` at any time after 2.
7. ``model.close()`` when done.

Each ``step`` moves the end time in the solver's iteration record and calls
``SolveSteps``: no re-assembly and no re-initialisation. Python runs once per
communication step (inputs, steering, grip, drive loads; on terrain, the contact planes
of every internal step of it, from the wheels' positions and velocities) and once per
internal step (the knuckle ramp; on terrain, setting that step's contact planes).
"""

from __future__ import annotations

import functools
import math

import exudyn as exu
import numpy as np
from exudyn.rigidBodyUtilities import RotationMatrix2EulerParameters

from plant_exudyn.assembly import (
    Assembly,
    assemble,
    center_coupling_damping,
    gravity_vector,
)
from plant_exudyn.errors import PlantDivergedError, PlantEquilibriumError, PlantUsageError
from plant_exudyn.outputs import (
    PlantInputs,
    PlantOutputs,
    PlantPose,
    ackermann_angles,
    lateral_load_transfer,
    side_lifted,
    slip_angle,
    slip_ratio,
    tait_bryan_zyx,
    wheels_lifted,
)
from plant_exudyn.params import Drive, GripPatch, Integrator, QuadBikeParams
from plant_exudyn.state import PlantState
from plant_exudyn.terrain import TerrainModel

_OUT = exu.OutputVariableType
_BANK_STEP = 0.05  # rad: continuation step of the static equilibrium on a bank
_FIXED_POINT_ITERATIONS = 30  # static equilibrium: friction loads, lifted wheels, contact planes
#: on natural ground every holder holds along x (assembly.holder_axes), a self-stress whose
#: offset resets relax it by some 6 % an iteration: an ISM warped by a wheel on a crest
#: settled in 74, and stopped at 30 it lost 0.5 mrad of pitch once on its tires
_TERRAIN_FIXED_POINT_ITERATIONS = 200
_FORCE_TOLERANCE = 0.1  # N: a friction or holder force this close to the last (or to 0) is converged
_HOLDER_MOVE_TOLERANCE = 1e-6  # m: a holder's ends this close to where they were are converged
_LIFTED_STIFFNESS = 1.0  # N/m: a released holder, only to keep the static Jacobian regular
_SLIP_STATE = 1e-9  # m/s: the contacts' initial slip state (any non-zero slip in the zone)
_RETRY_DIVISION = 4  # a failed step is taken again at this many times finer internal steps
_PLANE_JUMP = 0.05  # m: a contact plane's point moved farther than this between two settings has jumped


def _vcross(a: list[float], b: list[float]) -> list[float]:
    """Cross product of two 3-vectors as lists (numpy costs ~1 us per op on 3-vectors)."""
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def _add(a: list[float], b: list[float]) -> list[float]:
    return [a[0] + b[0], a[1] + b[1], a[2] + b[2]]


def _clip(value: float, limit: float) -> float:
    """``value`` limited to [-limit, limit] (NaN passes through, so that it is detected)."""
    return math.copysign(limit, value) if abs(value) > limit else value


def _governor(spin: float, max_spin: float) -> float:
    """Drive-torque factor in [0, 1]: 1 up to 80 % of ``max_spin`` [rad/s], 0 at it."""
    return min(1.0, max(0.0, (max_spin - spin) / (0.2 * max_spin)))


def _rot_z(angle: float) -> list[list[float]]:
    c, s = math.cos(angle), math.sin(angle)
    return [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]


def _ground_points(points: np.ndarray) -> np.ndarray:
    """Per wheel, the higher of its two contact points (4, 2, 3) -> (4, 3): a wheel with one
    contact has its unused second plane far below the first."""
    higher = points[:, 1, 2] > points[:, 0, 2]
    return np.where(higher[:, None], points[:, 1], points[:, 0])


def solver_settings(p: QuadBikeParams) -> exu.SimulationSettings:
    """Exudyn settings: fixed step, modified Newton, one discontinuous iteration, no files."""
    sp = p.solver
    s = exu.SimulationSettings()
    ti = s.timeIntegration
    ti.numberOfSteps = 1000
    ti.endTime = 1000 * sp.step_size
    ti.adaptiveStep = False
    ti.automaticStepSize = False
    ti.verboseMode = 0
    ti.newton.useModifiedNewton = True
    ti.newton.relativeTolerance = sp.relative_tolerance
    ti.newton.absoluteTolerance = sp.absolute_tolerance
    ti.newton.maxIterations = sp.max_newton_iterations
    ti.discontinuous.maxIterations = 1
    ga = ti.generalizedAlpha
    if sp.integrator is Integrator.NEWMARK:
        ga.useNewmark = True
        ga.newmarkGamma = sp.newmark_gamma
        ga.newmarkBeta = 0.25 * (sp.newmark_gamma + 0.5) ** 2
    else:
        ga.spectralRadius = sp.spectral_radius
    s.solution.file.write = False
    s.solution.sensors.active = False
    s.show.computationTime = False
    s.show.statistics = False
    # sparse LU: the struts' slides and knuckles (8 joints) and the bars' sliders give the
    # paper's ISM 42 ODE2 and 60 algebraic unknowns, half of them trivial rows; on them
    # Eigen's sparse LU ran 1.3x faster than the dense one, with the same LLT to 1e-10
    s.linearSolver.solverType = exu.LinearSolverType.EigenSparse
    return s


def static_settings() -> exu.SimulationSettings:
    """Exudyn's static solver: full Newton, one load step at full load, no files."""
    s = exu.SimulationSettings()
    st = s.staticSolver
    st.numberOfLoadSteps = 1
    st.useLoadFactor = False
    st.verboseMode = 0
    st.newton.relativeTolerance = 1e-10
    st.newton.absoluteTolerance = 1e-8
    st.newton.maxIterations = 100  # linear convergence (0.75 per iteration) with the pilot on a bank
    st.discontinuous.maxIterations = 10
    # a mass-proportional term in the Jacobian only (the residual, so the solution, is
    # unchanged): without it Newton diverged with the pilot on a 0.35 rad bank once the
    # lateral holders were released
    st.stabilizerODE2term = 1.0
    s.solution.file.write = False
    s.solution.sensors.active = False
    s.linearSolver.solverType = exu.LinearSolverType.EXUdense
    return s


def build_quad_bike(params: QuadBikeParams) -> QuadBikeModel:
    """Step 1: assemble the quad bike described by ``params`` at rest; see the module docstring."""
    return QuadBikeModel(params, assemble(params))


class QuadBikeModel:
    """One quad-bike plant instance; independent of any other instance in the process."""

    def __init__(self, params: QuadBikeParams, assembly: Assembly) -> None:
        self.params = params
        self._a = assembly
        self._mbs = assembly.mbs
        self._settings = solver_settings(params)
        self._solver: exu.MainSolverImplicitSecondOrder | None = None
        self._inputs = PlantInputs()
        self._pi_integral = 0.0
        self._rollover = False
        self._knuckles = (0.0, 0.0)
        self._knuckle_from = self._knuckle_to = (0.0, 0.0)
        self._step_start, self._step_length = 0.0, 1.0
        self._internal_step = params.solver.step_size
        self._current_internal_step = self._internal_step  # finer on a retried step (step)
        self._mu = (params.tire.mu,) * 4
        self._drive_torque = 0.0
        self._outputs: PlantOutputs | None = None
        self._pose: PlantPose | None = None
        self._rest_rise: list[float] = [0.0] * 4
        self._driven = (0, 1, 2, 3) if params.drivetrain.drive is Drive.AWD else (2, 3)
        ground = params.ground
        #: the terrain (None on flat ground, where no contact plane moves)
        self._terrain = None if ground.flat else TerrainModel(ground.terrain, ground.patches, params.tire.mu)
        #: the contact planes (points, normals; (4, 3) each) of each internal step of the
        #: communication step under way (:meth:`_plan_contact_planes`)
        self._planes: list[tuple[np.ndarray, np.ndarray]] = []
        self._radii = np.array([w.radius for w in assembly.layout])
        self._lifted_since: float | None = None  # since when one side's wheels are lifted [s]
        #: a wheel near a bump or a height field in the step under way: the pre-step function
        #: then finds its contacts from where it is, each internal step (_pre_step)
        self._near_sharp = False
        self._set_points: dict[int, list[float]] = {}  # contact -> the point its plane was last set through
        self._bank = params.ground.bank_angle  # the ground's bank now [rad]
        self._omega_prev: tuple[float, np.ndarray] = (0.0, np.zeros(3))
        self._kin: list[tuple[float, float, float, float, float]] = []
        self._lifted: set[int] = set()  # wheels lifted in the static equilibrium
        self._rotation_indices: list[int] = []  # first ODE2 index of each rigid node's rotation vector
        self._data_index: dict[int, int] = {}  # data node -> its first data coordinate
        data_size = 0
        for n in range(self._mbs.systemData.NumberOfNodes()):
            node = self._mbs.GetNode(n)
            if node["nodeType"] == "GenericData":
                self._data_index[n] = data_size
                data_size += node["numberOfDataCoordinates"]
            elif "RigidBody" in str(node["nodeType"]):
                self._rotation_indices.append(self._mbs.GetNodeODE2Index(n) + 3)
        self._knuckle_markers = []  # (chassis-side marker of a front strut joint, its local position)
        for joint in assembly.wheel_joints[:2]:
            marker = self._mbs.GetObject(joint)["markerNumbers"][0]
            self._knuckle_markers.append((marker, np.array(self._mbs.GetMarker(marker)["localPosition"])))

    # ----------------------------------------------------------------- API
    @property
    def time(self) -> float:
        """Current simulation time [s]."""
        return float(self._mbs.systemData.GetTime())

    @property
    def total_mass(self) -> float:
        """Vehicle plus pilot mass [kg]."""
        return self._a.total_mass

    @property
    def cg_height(self) -> float:
        """Height of the mass-weighted CG of every body (vehicle and pilot) at rest on flat
        ground, as assembled [m]."""
        moment = 0.0
        for i in range(self._mbs.systemData.NumberOfObjects()):
            item = self._mbs.GetObject(i)
            if item["objectType"] == "RigidBody":
                node = self._mbs.GetNode(item["nodeNumber"])
                moment += item["mass"] * node["referenceCoordinates"][2]
        return moment / self.total_mass

    @property
    def static_stability_factor(self) -> float:
        """Kst = c / (2 h) of the track and :attr:`cg_height` [1]."""
        return self.params.geometry.track / (2.0 * self.cg_height)

    @property
    def chassis_mass_and_height(self) -> tuple[float, float]:
        """Chassis body mass [kg] (with the pilot's fixed segments) and its CG height at rest [m]."""
        return self._a.chassis_mass, self._a.chassis_cg[2]

    def initialize(self) -> None:
        """Step 2: initialize the solver once (computes initial accelerations)."""
        if self._solver is not None:
            raise PlantUsageError("initialize() called twice")
        self._static_equilibrium()
        self._rest_rise = self._wheel_rises()  # the suspension travel's zero
        self._mbs.SetPreStepUserFunction(self._pre_step)
        self._solver = exu.MainSolverImplicitSecondOrder()
        self._solver.InitializeSolver(self._mbs, self._settings)
        self._outputs = self._compute_outputs()

    def set_inputs(self, inputs: PlantInputs) -> None:
        """Step 3: set the inputs used by the following steps."""
        self._inputs = inputs

    def step(self, t: float, h: float) -> PlantOutputs:
        """Step 4: advance from ``t`` [s] (must equal :attr:`time`) by ``h`` > 0 [s].

        A step whose Newton iteration fails is taken again from its start, with internal
        steps of a quarter of the usual and full Newton (``_RETRY_DIVISION``): an impact on
        a bump at speed can outrun the modified Newton of the usual step. Only a step that
        fails both ways raises :class:`PlantDivergedError` (with the state at ``t``); the
        model is then restored to that state. A step that succeeds the usual way is never
        retried, so a run that never fails is the same as without the retry.
        """
        solver = self._require_solver()
        if h <= 0.0 or abs(t - self.time) > 1e-9 * max(1.0, abs(t)):
            raise PlantUsageError(f"step(t={t!r}, h={h!r}) but the plant is at t = {self.time!r}")
        start = self.save_state()
        detail = ""
        for fine in (False, True):
            self._wrap_rotation_vectors()
            self._apply_inputs(h)
            try:
                ok = self._solve(solver, t, h, fine)
            except (RuntimeError, ValueError) as err:
                self.restore_state(start)
                detail = f"Exudyn raised: {err}"
                continue
            if ok and np.all(np.isfinite(self._mbs.systemData.GetODE2Coordinates())):
                break
            self.restore_state(start)
            detail = "Newton iteration did not converge (SolveSteps returned False)"
        else:
            raise PlantDivergedError(
                t, h, start, f"{detail}, also with {_RETRY_DIVISION}x finer internal steps and full Newton"
            )
        self._outputs = self._compute_outputs()
        return self._outputs

    def _internal_steps(self, h: float) -> tuple[int, float]:
        """(n, dt): the internal steps a communication step of ``h`` [s] takes, n equal steps
        of dt = h / n <= the internal step (dt is the internal step itself when h is a
        multiple of it)."""
        n = max(1, math.ceil(h / self._internal_step - 1e-9))
        dt = h / n
        return n, self._internal_step if abs(dt - self._internal_step) <= 1e-12 * self._internal_step else dt

    def _solve(self, solver: exu.MainSolverImplicitSecondOrder, t: float, h: float, fine: bool) -> bool:
        """``SolveSteps`` from ``t`` to ``t + h`` [s]; ``fine``: with internal steps of
        1 / ``_RETRY_DIVISION`` of the usual and full Newton, the usual ones restored after."""
        it = solver.it  # pybind returns a copy: modify it and write it back
        it.startTime = t  # without this SolveSteps re-integrates from the initial start time
        it.endTime = t + h
        if not fine:
            dt = self._internal_steps(h)[1]
            if dt == self._internal_step:  # h a multiple of the internal step: as always
                solver.it = it
                return bool(solver.SolveSteps(self._mbs, self._settings))
            # any other h: n equal internal steps of at most the usual one, ending at t + h
            # (fixed steps of the usual size would pass it: 3 x 2 ms for a 5 ms step)
            usual = (it.maxStepSize, it.currentStepSize, it.minStepSize)
            it.maxStepSize = it.currentStepSize = dt
            it.minStepSize = min(it.minStepSize, dt)
            solver.it = it
            self._current_internal_step = dt
            try:
                return bool(solver.SolveSteps(self._mbs, self._settings))
            finally:
                self._current_internal_step = self._internal_step
                it = solver.it
                it.maxStepSize, it.currentStepSize, it.minStepSize = usual
                solver.it = it
        usual = (it.maxStepSize, it.currentStepSize, it.minStepSize)
        it.maxStepSize = it.currentStepSize = self._internal_step / _RETRY_DIVISION
        it.minStepSize = min(it.minStepSize, it.maxStepSize)
        solver.it = it
        newton = self._settings.timeIntegration.newton
        newton.useModifiedNewton = False
        self._current_internal_step = self._internal_step / _RETRY_DIVISION
        try:
            return bool(solver.SolveSteps(self._mbs, self._settings))
        finally:
            newton.useModifiedNewton = True
            self._current_internal_step = self._internal_step
            it = solver.it
            it.maxStepSize, it.currentStepSize, it.minStepSize = usual
            solver.it = it

    @property
    def mbs(self) -> exu.MainSystem:
        """The Exudyn system (for Exudyn's own tools: viewers, solution files)."""
        return self._mbs

    def coordinates(self) -> tuple[np.ndarray, np.ndarray]:
        """The system's ODE2 coordinates and velocities now: what an Exudyn solution file holds."""
        sd = self._mbs.systemData
        return np.array(sd.GetODE2Coordinates()), np.array(sd.GetODE2Coordinates_t())

    def pose(self) -> PlantPose:
        """The bodies' poses at :attr:`time`, for a replay (computed on demand, cached)."""
        self._require_solver()
        if self._pose is not None and self._pose.time == self.time:
            return self._pose
        a, mbs = self._a, self._mbs

        def frame(node: int) -> tuple[np.ndarray, np.ndarray]:
            rot = np.asarray(mbs.GetNodeOutput(node, _OUT.RotationMatrix)).reshape(3, 3)
            return np.asarray(mbs.GetNodeOutput(node, _OUT.Position)), rot

        def quat(rot: np.ndarray) -> tuple[float, float, float, float]:
            return tuple(float(q) for q in RotationMatrix2EulerParameters(rot))  # type: ignore[return-value]

        chassis, chassis_rot = frame(a.chassis_node)
        centres, rotations, travel, contacts = [], [], [], []
        for i, (node, contact, wheel) in enumerate(zip(a.wheel_nodes, a.contacts, a.layout, strict=True)):
            centre, rot = frame(node)
            axis = rot[:, 1]  # the wheel's spin axis: its second column
            if a.second_contacts:  # the contact that carries the wheel (on sharp terrain: the more loaded)
                second = a.second_contacts[i]
                loads = [float(mbs.GetObjectOutput(c, _OUT.ForceLocal)[2]) for c in (contact, second)]
                contact = second if loads[1] > loads[0] else contact
            normal = np.asarray(mbs.GetObjectParameter(contact, "planeNormal"), dtype=float)
            down = normal - float(normal @ axis) * axis  # in the disc's plane, towards the ground normal
            contacts.append(tuple(centre - wheel.radius * down / max(float(np.linalg.norm(down)), 1e-12)))
            rise = float((chassis_rot.T @ (centre - chassis))[2])
            travel.append(rise - self._rest_rise[i])
            centres.append(tuple(float(c) for c in centre))
            rotations.append(quat(rot))
        torso, torso_q = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0)
        if int(a.torso_node) >= 0:
            position, rot = frame(a.torso_node)
            torso, torso_q = tuple(float(c) for c in position), quat(rot)
        self._pose = PlantPose(
            time=self.time,
            chassis_position=tuple(float(c) for c in chassis),  # type: ignore[arg-type]
            chassis_rotation=quat(chassis_rot),
            wheel_centres=tuple(centres),  # type: ignore[arg-type]
            wheel_rotations=tuple(rotations),  # type: ignore[arg-type]
            suspension_travel=tuple(travel),  # type: ignore[arg-type]
            contact_points=tuple(tuple(float(c) for c in p) for p in contacts),  # type: ignore[arg-type]
            torso_position=torso,  # type: ignore[arg-type]
            torso_rotation=torso_q,  # type: ignore[arg-type]
        )
        return self._pose

    def _wheel_rises(self) -> list[float]:
        """Each wheel centre's height along the chassis z axis above the chassis node [m]."""
        a, mbs = self._a, self._mbs
        chassis = np.asarray(mbs.GetNodeOutput(a.chassis_node, _OUT.Position))
        rot = np.asarray(mbs.GetNodeOutput(a.chassis_node, _OUT.RotationMatrix)).reshape(3, 3)
        return [
            float((rot.T @ (np.asarray(mbs.GetNodeOutput(n, _OUT.Position)) - chassis))[2])
            for n in a.wheel_nodes
        ]

    def outputs(self) -> PlantOutputs:
        """Step 5: the outputs at :attr:`time`."""
        self._require_solver()
        assert self._outputs is not None
        return self._outputs

    def save_state(self) -> PlantState:
        """Step 6: a snapshot of the full state (Exudyn coordinates, driver, inputs)."""
        self._require_solver()
        sd = self._mbs.systemData
        return PlantState(
            time=self.time,
            system_state=tuple(np.array(v, dtype=float) for v in sd.GetSystemState()),
            accelerations=np.array(sd.GetODE2Coordinates_tt()),
            pi_integral=self._pi_integral,
            rollover=self._rollover,
            inputs=self._inputs,
            knuckle_angles=self._knuckles,
            wheel_mu=self._mu,
            outputs=self._outputs,
            omega_prev=(self._omega_prev[0], self._omega_prev[1].copy()),
            lifted_since=self._lifted_since,
        )

    def restore_state(self, state: PlantState) -> None:
        """Step 6: return to a state saved from this model (or an identically built one)."""
        solver = self._require_solver()
        sd = self._mbs.systemData
        sd.SetSystemState([v.copy() for v in state.system_state])
        sd.SetODE2Coordinates_tt(state.accelerations.copy())
        sd.SetTime(state.time)
        it = solver.it
        it.currentTime = state.time
        it.startTime = state.time
        it.endTime = state.time
        solver.it = it
        self._pi_integral = state.pi_integral
        self._rollover = state.rollover
        self._lifted_since = state.lifted_since
        self._inputs = state.inputs
        self._set_gravity(self.params.ground.bank_angle + state.inputs.ground_tilt)
        self._set_knuckles(state.knuckle_angles, force=True)
        self._knuckle_from = self._knuckle_to = state.knuckle_angles
        self._set_mu(state.wheel_mu, force=True)
        self._outputs = state.outputs
        self._kin = self._wheel_kinematics()
        self._omega_prev = (state.omega_prev[0], state.omega_prev[1].copy())

    def close(self) -> None:
        """Finalize the solver; the model cannot be stepped afterwards."""
        if self._solver is not None:
            self._solver.FinalizeSolver(self._mbs, self._settings)
            self._solver = None

    # ------------------------------------------------------------ internals
    def _static_equilibrium(self) -> None:
        """Put the model in static equilibrium on its ground; it becomes the initial state.

        Exudyn's static solver, started from the flat-ground layout of the assembly, with
        the holders standing in for the tires (see :class:`~plant_exudyn.assembly.Assembly`).
        The bank is reached by continuation in steps of at most ``_BANK_STEP``; the friction
        loads (:meth:`_share_friction`), the lifted wheels and the holders' places
        (:meth:`_place_holders`) are updated by fixed-point iteration (:meth:`_settle`).
        Then the tires take over (:meth:`_hand_over_to_tires`).

        Raises :class:`PlantEquilibriumError` when no equilibrium is found (the vehicle
        cannot stand on this ground, e.g. a bank past its tipping angle).
        """
        mbs, a, bank, settings = self._mbs, self._a, self.params.ground.bank_angle, static_settings()
        for contact in (*a.contacts, *a.second_contacts):
            mbs.SetObjectParameter(contact, "activeConnector", False)
        steps = max(1, math.ceil(abs(bank) / _BANK_STEP))
        for k in range(1, steps + 1):
            self._set_gravity(bank * k / steps)
            if k > 1:  # the friction loads follow the in-plane weight
                scale = math.sin(bank * k / steps) / math.sin(bank * (k - 1) / steps)
                for load in a.friction_loads:
                    old = mbs.GetLoadParameter(load, "loadVector")
                    mbs.SetLoadParameter(load, "loadVector", [old[0] * scale, old[1] * scale, 0.0])
            self._settle(settings, bank * k / steps, bank)
        if side_lifted(tuple(i in self._lifted for i in range(4))):
            raise PlantEquilibriumError(bank, "both wheels of one side lift: the vehicle tips over")
        self._hand_over_to_tires()

    def _settle(self, settings: exu.SimulationSettings, bank: float, target: float) -> None:
        """Static solves (with ``settings``) and fixed-point updates at one bank [rad] of the
        continuation towards ``target`` [rad], until the friction and holder forces and the
        holders' places have settled (or the iterations end)."""
        mbs = self._mbs
        towards = "" if bank == target else f" (on the way to the ground's bank of {target:.4g} rad)"
        for _ in range(_FIXED_POINT_ITERATIONS if self._terrain is None else _TERRAIN_FIXED_POINT_ITERATIONS):
            moved = self._place_holders()
            try:
                ok = exu.SolveStatic(mbs, settings, updateInitialValues=True)
            except (RuntimeError, ValueError) as err:
                raise PlantEquilibriumError(bank, f"Exudyn raised: {err}{towards}") from err
            if not ok:
                raise PlantEquilibriumError(bank, f"the static solver did not converge{towards}")
            forces = self._holder_forces()
            lifted = self._lift_holders(forces)
            held = max(math.hypot(f[0], f[1]) for f in forces)  # 0 at the fixed point
            shared = self._share_friction(forces)
            if max(shared, held) < _FORCE_TOLERANCE and moved < _HOLDER_MOVE_TOLERANCE and not lifted:
                return

    def _lift_holders(self, forces: list[list[float]]) -> bool:
        """Release the holders that pull their wheel down (a lifted wheel), given their
        :meth:`_holder_forces`; True if any."""
        released = False
        for i, (holder, force) in enumerate(zip(self._a.holders, forces, strict=True)):
            if i not in self._lifted and force[2] > 0.0:
                self._lifted.add(i)
                self._mbs.SetObjectParameter(holder, "stiffness", [_LIFTED_STIFFNESS] * 3)
                released = True
        return released

    def _holder_ends(self, holder: int) -> tuple[np.ndarray, np.ndarray]:
        """World positions of a holder's ground point and of its disc's lowest point [m]."""
        ground, lowest = self._mbs.GetObject(holder)["markerNumbers"]
        position = self._mbs.GetMarkerOutput
        return position(ground, _OUT.Position), position(lowest, _OUT.Position)

    def _holder_forces(self) -> list[list[float]]:
        """Per wheel, the force of its holder on the ground (x, y, z) [N]."""
        return [self._mbs.GetObjectOutput(h, _OUT.Force).tolist() for h in self._a.holders]

    def _share_friction(self, forces: list[list[float]]) -> float:
        """Give every tire the static friction of a creeping vehicle, given the holders'
        :meth:`_holder_forces`; returns the largest change of a friction load [N].

        Regularised Coulomb friction gives every wheel of a vehicle creeping at rest the
        same slip, so each tire carries in-plane force in proportion to its normal force.
        The friction loads take the whole in-plane weight that way; each holder's offset is
        reset to its deflection, so that the holders carry nothing but keep the vehicle in
        place (stiff holders alone shared the force by the suspension's kinematics, and
        the run then left that state within 0.03 s).
        """
        mbs, a = self._mbs, self._a
        g = gravity_vector(self._bank)
        weight_in_plane = [self.total_mass * g[0], self.total_mass * g[1]]
        normal = [max(-f[2], 0.0) for f in forces]
        total = sum(normal)
        change = 0.0
        for holder, load, n in zip(a.holders, a.friction_loads, normal, strict=True):
            friction = [-w * n / total for w in weight_in_plane]
            old = mbs.GetLoadParameter(load, "loadVector")
            change = max(change, abs(friction[0] - old[0]), abs(friction[1] - old[1]))
            mbs.SetLoadParameter(load, "loadVector", [*friction, 0.0])
            ground, lowest = self._holder_ends(holder)
            offset = mbs.GetObjectParameter(holder, "offset")
            deflection = [lowest[0] - ground[0], lowest[1] - ground[1], offset[2]]
            mbs.SetObjectParameter(holder, "offset", deflection)
        return change

    def _hand_over_to_tires(self) -> None:
        """Holders off, contacts on, at the creep of the regularised friction.

        At rest on a slope, Coulomb friction regularised by a proportional zone of
        ``v_reg`` carries the in-plane force F only while the tires slip at
        v = v_reg F / (mu Fn). The whole vehicle is given that common creep velocity
        (downhill, in the ground plane), and each contact's slip state the same slip, so
        the first step continues the equilibrium instead of releasing it (a zero slip state
        turns Exudyn's friction off for a step). Each contact's gap state is its
        penetration. Where mu cannot hold the slope the creep is capped at v_reg: the
        vehicle then slides from the start.

        On terrain the holders hold vertically, so the part of each holder's force along
        its tire's contact plane is friction the tire must carry too: the creep follows
        the sum, in three dimensions, and each contact's slip state is the creep in its
        own plane's axes.
        """
        mbs, a, sd = self._mbs, self._a, self._mbs.systemData
        loads = [mbs.GetLoadParameter(load, "loadVector") for load in a.friction_loads]
        holders = self._holder_forces()
        planes = self._contact_planes_now() if self._terrain is not None else None
        if planes is None:
            in_plane = [-sum(f[0] for f in loads), -sum(f[1] for f in loads)]  # friction on the ground
            normal = sum(abs(f[2]) for f in holders)
        else:  # the friction loads', and the holders' vertical forces along the contact planes
            # (their in-plane parts only hold the vehicle in place: a self-stress, not a load)
            forces, normals = np.array(holders) * [0.0, 0.0, 1.0], planes[1][:, 0]
            along = np.einsum("ij,ij->i", forces, normals)
            tangential = forces - along[:, None] * normals
            in_plane = (-np.array(loads).sum(axis=0) + tangential.sum(axis=0)).tolist()
            normal = float(np.abs(along).sum())
        total = math.hypot(*in_plane)
        mu = [self._ground_mu(*mbs.GetNodeOutput(n, _OUT.Position).tolist()[:2]) for n in a.wheel_nodes]
        fraction = min(1.0, total / (sum(mu) / len(mu) * normal)) if normal > 0.0 else 0.0
        v_reg = self.params.tire.regularisation_velocity
        creep = [0.0] * len(in_plane) if total == 0.0 else [fraction * v_reg * c / total for c in in_plane]
        velocities = sd.GetODE2Coordinates_t()
        for i in self._rotation_indices:  # rigid nodes: translation velocities just before
            velocities[i - 3 : i - 3 + len(creep)] = creep
        if self.params.start_speed != 0.0:
            self._start_in_motion(velocities, -in_plane[0])
        sd.SetODE2Coordinates_t(velocities, configuration=exu.ConfigurationType.Initial)
        sd.SetODE2Coordinates_t(velocities)
        data = sd.GetDataCoordinates()
        for i, (holder, contact, load, lock) in enumerate(
            zip(a.holders, a.contacts, a.friction_loads, a.spin_locks, strict=True)
        ):
            mbs.SetObjectParameter(holder, "activeConnector", False)
            mbs.SetObjectParameter(lock, "activeConnector", False)
            mbs.SetLoadParameter(load, "loadVector", [0.0, 0.0, 0.0])
            mbs.SetObjectParameter(contact, "activeConnector", True)
            ground, lowest = self._holder_ends(holder)
            first = self._data_index[int(mbs.GetObject(contact)["nodeNumber"])]
            gap = lowest[2] - ground[2] - mbs.GetObjectParameter(holder, "offset")[2]
            if planes is None:
                lateral, longitudinal = creep[1], creep[0]  # contact frame: y lateral, x along
            else:  # the creep in the plane's axes: along (axis x normal) and lateral
                lateral, longitudinal, gap = (
                    *self._in_contact_axes(i, np.array(creep), planes[1][i, 0]),
                    gap * planes[1][i, 0, 2],
                )
            lateral = lateral if abs(lateral) > 0.0 else _SLIP_STATE
            data[first : first + 3] = [lateral, longitudinal, gap if gap > 0.0 else min(gap, -1e-6)]
        if planes is not None:  # the second contacts: their own gap, the same creep
            for i, contact in enumerate(a.second_contacts):
                mbs.SetObjectParameter(contact, "activeConnector", True)
                first = self._data_index[int(mbs.GetObject(contact)["nodeNumber"])]
                lateral, longitudinal = self._in_contact_axes(i, np.array(creep), planes[1][i, 1])
                gap = self._disc_gap(i, planes[0][i, 1], planes[1][i, 1])
                lateral = lateral if abs(lateral) > 0.0 else _SLIP_STATE
                data[first : first + 3] = [lateral, longitudinal, gap if gap > 0.0 else min(gap, -1e-6)]
        sd.SetDataCoordinates(data, configuration=exu.ConfigurationType.Initial)
        sd.SetDataCoordinates(data)
        if planes is not None:
            self._set_contact_planes(*planes)
            self._planes = [planes]

    def _start_in_motion(self, velocities: np.ndarray, along: float) -> None:
        """Add the steady straight motion at ``QuadBikeParams.start_speed`` v [m/s] to the
        ODE2 ``velocities`` of the equilibrium (in place): every body moves at v along +x,
        the heading, and each wheel spins at v / R about its axle (a Lie-group node's
        angular velocity coordinates are in its body frame, whose y is the axle), so that
        each tire rolls without slip on top of the creep of the static equilibrium: the
        rolling disc's contact point is on its rim, R from the centre. The PI driver's
        integral starts at the drive torque that holds v, the force ``along`` [N] the tires
        carry along x in the equilibrium (the weight's part along the heading, 0 on flat
        ground, a bank or a side slope, which do not tilt x) times the driven wheels'
        radius: the plant has no rolling resistance and no drag."""
        v, mbs = self.params.start_speed, self._mbs
        for i in self._rotation_indices:
            velocities[i - 3] += v
        for node, wheel in zip(self._a.wheel_nodes, self._a.layout, strict=True):
            velocities[mbs.GetNodeODE2Index(node) + 4] = v / wheel.radius
        dt = self.params.drivetrain
        if dt.speed_ki > 0.0:
            radius = sum(self._radii[i] for i in self._driven) / len(self._driven)
            self._pi_integral = _clip(along * float(radius), dt.max_drive_torque) / dt.speed_ki

    def _disc_gap(self, wheel: int, point: np.ndarray, normal: np.ndarray) -> float:
        """The gap [m] of ``wheel``'s disc above the plane through ``point`` of ``normal``
        (< 0: it penetrates), measured at the disc's point nearest the plane."""
        mbs, node = self._mbs, self._a.wheel_nodes[wheel]
        axis = np.asarray(mbs.GetNodeOutput(node, _OUT.RotationMatrix)).reshape(3, 3)[:, 1]
        down = normal - float(normal @ axis) * axis
        lowest = np.asarray(mbs.GetNodeOutput(node, _OUT.Position)) - self._radii[
            wheel
        ] * down / np.linalg.norm(down)
        return float((lowest - point) @ normal)

    def _in_contact_axes(self, wheel: int, vector: np.ndarray, normal: np.ndarray) -> tuple[float, float]:
        """(lateral, longitudinal) components of ``vector`` in the contact plane of normal
        ``normal`` of ``wheel``: along the wheel's axis projected into it, and along
        axis x normal (the rolling direction)."""
        axis = np.asarray(self._mbs.GetNodeOutput(self._a.wheel_nodes[wheel], _OUT.RotationMatrix)).reshape(
            3, 3
        )[:, 1]
        rolling = np.cross(axis, normal)
        rolling /= np.linalg.norm(rolling)
        return float(vector @ np.cross(normal, rolling)), float(vector @ rolling)

    def _place_holders(self) -> float:
        """Put each holder at its disc's contact: the ground end at the height of the
        ground's plane under the disc's point nearest it (on terrain: the tire's contact
        plane, ``TerrainModel.contact_planes``), the wheel end at that rim point (the
        disc's bottom point only while the wheel has no camber; its spin is locked, so it
        cannot roll there). Returns the largest move of either end [m]."""
        mbs, moved = self._mbs, 0.0
        planes = self._contact_planes_now() if self._terrain is not None else None
        for i, (holder, node, wheel) in enumerate(
            zip(self._a.holders, self._a.wheel_nodes, self._a.layout, strict=True)
        ):
            rot = np.array(mbs.GetNodeOutput(node, _OUT.RotationMatrix)).reshape(3, 3)
            slope = 0.0
            normal = (
                planes[1][i, 0]
                if planes is not None
                else np.array([-slope, 0.0, 1.0]) / math.hypot(slope, 1.0)
            )
            down = normal - float(normal @ rot[:, 1]) * rot[:, 1]
            local = rot.T @ (-wheel.radius * down / np.linalg.norm(down))
            if planes is not None:  # the plane's height under that rim point
                rim = np.asarray(mbs.GetNodeOutput(node, _OUT.Position)) + rot @ local
                q = planes[0][i, 0]
                height = q[2] - (normal[0] * (rim[0] - q[0]) + normal[1] * (rim[1] - q[1])) / normal[2]
                offset = mbs.GetObjectParameter(holder, "offset")
                moved = max(moved, abs(height - offset[2]))
                mbs.SetObjectParameter(holder, "offset", [offset[0], offset[1], float(height)])
            marker = mbs.GetObject(holder)["markerNumbers"][1]
            moved = max(moved, float(np.max(np.abs(local - mbs.GetMarkerParameter(marker, "localPosition")))))
            mbs.SetMarkerParameter(marker, "localPosition", local.tolist())
        return moved

    def _set_gravity(self, bank: float) -> None:
        """Turn gravity for a ground banked by ``bank`` [rad] (about the world x axis)."""
        gravity = gravity_vector(bank)
        for load in self._a.gravity_loads:
            self._mbs.SetLoadParameter(load, "loadVector", gravity)
        self._bank = bank

    def _require_solver(self) -> exu.MainSolverImplicitSecondOrder:
        if self._solver is None:
            raise PlantUsageError("call initialize() first (build -> initialize -> set_inputs -> step)")
        return self._solver

    def _wrap_rotation_vectors(self) -> None:
        """Replace each rotation vector longer than pi [rad] by its equivalent, shorter one.

        A rotation by |theta| about u is the rotation by |theta| - 2 pi about u. Exudyn's
        Lie-group nodes let a spinning wheel's vector grow to about 2 pi, where the
        rotation-vector parametrisation is singular: a straight drive diverged after about
        390 rad of wheel rotation (x = 127 m at 2 and 4 m/s). The velocity coordinates of
        Lie-group nodes are angular velocities, independent of the parametrisation, so only
        the positions change; the rotation, and so the trajectory, is the same.
        """
        sd = self._mbs.systemData
        q = sd.GetODE2Coordinates()
        changed = False
        for i in self._rotation_indices:
            x, y, z = q[i], q[i + 1], q[i + 2]
            norm = math.sqrt(x * x + y * y + z * z)
            if norm > math.pi:
                scale = 1.0 - 2.0 * math.pi / norm
                q[i], q[i + 1], q[i + 2] = x * scale, y * scale, z * scale
                changed = True
        if changed:
            sd.SetODE2Coordinates(q)

    def _set_knuckles(self, angles: tuple[float, float], force: bool = False) -> None:
        """Rotate the chassis-side frames of the front strut joints about z (steering)."""
        for i in (0, 1):
            if force or angles[i] != self._knuckles[i]:
                marker, position = self._knuckle_markers[i]
                frame = np.eye(4)
                frame[:3, :3] = _rot_z(angles[i])
                frame[:3, 3] = position
                self._mbs.SetMarkerParameter(marker, "localHT", frame)
        if int(self._a.center_coupling) >= 0 and (force or angles != self._knuckles):
            damping = center_coupling_damping(self.params, angles)
            self._mbs.SetObjectParameter(self._a.center_coupling, "dampingMatrix", damping)
        self._knuckles = angles

    def _set_mu(self, mu: tuple[float, ...], force: bool = False) -> None:
        for i in range(4):
            if force or mu[i] != self._mu[i]:
                self._mbs.SetObjectParameter(self._a.contacts[i], "dryFriction", [mu[i], mu[i]])
                if self._a.second_contacts:
                    self._mbs.SetObjectParameter(self._a.second_contacts[i], "dryFriction", [mu[i], mu[i]])
        self._mu = tuple(mu)  # type: ignore[assignment]

    def _ground_mu(self, x: float, y: float) -> float:
        """The ground's friction coefficient at (x, y) [m]: the height field's grip where it
        has one, else the patch holding the point, else the tire's mu."""
        if self._terrain is not None and self._terrain.terrain.field is not None:
            return float(self._terrain.grip(np.array([x]), np.array([y]))[0])
        patch: GripPatch
        for patch in self.params.ground.patches:
            if patch.x_min <= x <= patch.x_max and patch.y_min <= y <= patch.y_max:
                return patch.mu
        return self.params.tire.mu

    def _drive_command(self, forward_speed: float, h: float) -> float:
        """Total wheel torque [N m]: PI on the rear-axle speed, or the direct input."""
        dt = self.params.drivetrain
        u = self._inputs
        if not u.speed_control:
            return _clip(u.drive_torque, dt.max_drive_torque)
        error = u.speed_ref - forward_speed
        raw = dt.speed_kp * error + dt.speed_ki * (self._pi_integral + error * h)
        torque = _clip(raw, dt.max_drive_torque)
        if torque == raw:  # anti-windup: integrate only when not saturated
            self._pi_integral += error * h
        return torque

    def _apply_inputs(self, h: float) -> None:
        a, u, dt = self._a, self._inputs, self.params.drivetrain
        geo = self.params.geometry
        bank = self.params.ground.bank_angle + u.ground_tilt
        if bank != self._bank:
            self._set_gravity(bank)
        self._knuckle_from = self._knuckles
        self._knuckle_to = ackermann_angles(u.steering, geo.wheelbase, geo.track)
        self._step_start, self._step_length = self.time, h
        if self._terrain is not None:
            self._plan_contact_planes(h)
            mu = [self._ground_mu(float(q[0]), float(q[1])) for q in _ground_points(self._planes[0][0])]
        else:
            mu = [self._ground_mu(k[0], k[1]) for k in self._kin]
        self._set_mu(tuple(mu))
        assert self._outputs is not None
        self._drive_torque = self._drive_command(self._outputs.forward_speed, h)
        share = self._drive_torque / len(self._driven)
        brake = min(1.0, max(0.0, u.brake)) * dt.max_brake_torque
        for i in range(4):
            omega = self._kin[i][4]
            drive = share * _governor(omega * math.copysign(1.0, share), dt.max_wheel_spin)
            torque = (drive if i in self._driven else 0.0) - brake * _clip(
                omega / dt.brake_regularisation, 1.0
            )
            self._mbs.SetLoadParameter(a.wheel_loads[i], "loadVector", [0.0, torque, 0.0])
            knuckle = self._knuckles[i] if i < 2 else 0.0
            reaction = [torque * math.sin(knuckle), -torque * math.cos(knuckle), 0.0]
            self._mbs.SetLoadParameter(a.reaction_loads[i], "loadVector", reaction)
        if int(a.torso_connector) >= 0:
            offset = [0.0, 0.0, 0.0, -u.lean_lateral, u.lean_fore_aft, 0.0]
            self._mbs.SetObjectParameter(a.torso_connector, "offset", offset)

    def _pre_step(self, mbs: exu.MainSystem, t: float) -> bool:
        """Before each internal step: ramp the knuckle angles; on terrain, put each tire's
        contact plane where the terrain meets it at the end of this internal step.

        The knuckles move linearly from the previous command to the new one over the
        communication step (a jump would kick the wheels and the accelerations).
        """
        dt = self._current_internal_step
        frac = min(1.0, max(0.0, (t + dt - self._step_start) / self._step_length))
        f, g = self._knuckle_from, self._knuckle_to
        self._set_knuckles((f[0] + frac * (g[0] - f[0]), f[1] + frac * (g[1] - f[1])))
        if self._near_sharp:  # an obstacle's impact can stop a wheel within the step: from where it is
            points, normals = self._contact_planes_now(ahead=dt)
            self._associate(points[None], normals[None])
            self._planes[-1] = (points, normals)
            self._set_contact_planes(points, normals)
        elif self._planes:
            self._set_contact_planes(*self._planes_at(frac))
        return True

    def _planes_at(self, frac: float) -> tuple[np.ndarray, np.ndarray]:
        """The planned contact planes at the fraction ``frac`` of the communication step:
        a planned one at the end of a usual internal step, else (on a retry's finer steps)
        interpolated between the two planned around it."""
        position = frac * (len(self._planes) - 1)
        k = round(position)
        if abs(position - k) < 1e-9:
            return self._planes[k]
        k0 = min(int(position), len(self._planes) - 2)
        w = position - k0
        (p0, n0), (p1, n1) = self._planes[k0], self._planes[k0 + 1]
        n = n0 + w * (n1 - n0)
        return p0 + w * (p1 - p0), n / np.linalg.norm(n, axis=2, keepdims=True)

    def _plan_contact_planes(self, h: float) -> None:
        """The contact planes at the start of the communication step of length ``h`` [s]
        and at the end of each of its internal steps (:meth:`_pre_step` sets them), from
        each wheel's position now moved by its velocity: one terrain call per
        communication step (``TerrainModel.contact_planes``), as the terrain's cost is
        its number of calls rather than of points. On smooth terrain (no bump, no height
        field) the planes at the start and at the end are interpolated between: their
        curvature is small against a tire's."""
        mbs, n = self._mbs, self._internal_steps(h)[0]
        centres, velocities, axes = [], [], []
        for node in self._a.wheel_nodes:
            centres.append(mbs.GetNodeOutput(node, _OUT.Position))
            velocities.append(mbs.GetNodeOutput(node, _OUT.Velocity))
            axes.append(mbs.GetNodeOutput(node, _OUT.RotationMatrix)[1::3])
        sharp = self._terrain.terrain.sharp  # type: ignore[union-attr]
        times = n + 1 if sharp else 2
        fractions = self._fractions(times)
        # moved on in the ground plane only: the height tells which parts of the rim are near
        # the ground (TerrainModel.contact_planes), and a wheel thrown up by an impact
        # must not lose the ground it will come down on
        moving = np.asarray(velocities) * [1.0, 1.0, 0.0]
        at = np.asarray(centres)[None] + (h * fractions)[:, None, None] * moving[None]
        points, normals = self._terrain.contact_planes(  # type: ignore[union-attr]
            at.reshape(-1, 3), np.asarray(axes * times), np.asarray(self._radii.tolist() * times)
        )
        points, normals = points.reshape(times, 4, 2, 3), normals.reshape(times, 4, 2, 3)
        ends = at[[0, -1]].reshape(-1, 3)
        self._near_sharp = bool(
            np.any(self._terrain._near_sharp(ends[:, 0], ends[:, 1], np.tile(self._radii, 2)) < math.inf)
        )  # type: ignore[union-attr]
        if not sharp:  # the planes between, by linear interpolation
            w = self._fractions(n + 1)[:, None, None, None]
            points = points[0] + w * (points[1] - points[0])
            normals = normals[0] + w * (normals[1] - normals[0])
            normals /= np.sqrt((normals * normals).sum(axis=3, keepdims=True))
        else:
            self._associate(points, normals)
        self._planes = list(zip(points, normals, strict=True))

    @staticmethod
    @functools.cache
    def _fractions(count: int) -> np.ndarray:
        """``count`` evenly spaced fractions from 0 to 1 (cached: linspace costs 40 us)."""
        return np.linspace(0.0, 1.0, count)

    def _associate(self, points: np.ndarray, normals: np.ndarray) -> None:
        """Reorder, in place, each wheel's two contacts over the planned times so that each
        contact follows its own point (the nearer of the two to where it was): a contact's
        slip and gap states belong to it."""
        previous = self._planes[-1][0] if self._planes else points[0]
        for k in range(len(points)):
            kept = np.linalg.norm(points[k] - previous, axis=2).sum(axis=1)
            swapped = np.linalg.norm(points[k, :, ::-1] - previous, axis=2).sum(axis=1)
            turn = swapped < kept
            points[k, turn], normals[k, turn] = points[k, turn, ::-1], normals[k, turn, ::-1]
            previous = points[k]

    def _contact_planes_now(self, ahead: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """The contact planes (points, normals) of the wheels where they are now, or where
        their horizontal velocities take them in ``ahead`` [s]."""
        mbs = self._mbs
        centres = np.array([mbs.GetNodeOutput(node, _OUT.Position) for node in self._a.wheel_nodes])
        if ahead:
            velocities = np.array([mbs.GetNodeOutput(node, _OUT.Velocity) for node in self._a.wheel_nodes])
            centres = centres + ahead * velocities * [1.0, 1.0, 0.0]
        axes = np.array([mbs.GetNodeOutput(node, _OUT.RotationMatrix)[1::3] for node in self._a.wheel_nodes])
        return self._terrain.contact_planes(centres, axes, self._radii)  # type: ignore[union-attr]

    def _set_contact_planes(self, points: np.ndarray, normals: np.ndarray) -> None:
        """Each tire's contact planes: contact j of wheel i through ``points[i, j]`` [m], of
        normal ``normals[i, j]`` (``TerrainModel.contact_planes``); the second ones only
        where the terrain has parts a tire envelops (it has second contacts).

        A plane that jumps (a contact that starts, ends, or moves to another point by more
        than ``_PLANE_JUMP``) also gets its gap state set to its disc's gap above the new
        plane: the contact's force takes its activity from that state, and a stale one
        made a contact moved 10 m away pull its wheel down with a meganewton for a step."""
        mbs, a = self._mbs, self._a
        sets = [(a.plane_markers, a.contacts, 0)]
        if a.second_contacts:
            sets.append((a.second_plane_markers, a.second_contacts, 1))
        jumped = []
        for markers, contacts, j in sets:
            for i, (marker, contact, q, n) in enumerate(
                zip(markers, contacts, points[:, j].tolist(), normals[:, j].tolist(), strict=True)
            ):
                before = self._set_points.get(contact)
                if (
                    before is not None
                    and sum((x - y) ** 2 for x, y in zip(q, before, strict=True)) > _PLANE_JUMP**2
                ):
                    jumped.append((i, contact, q, n))
                self._set_points[contact] = q
                mbs.SetMarkerParameter(marker, "localPosition", q)
                mbs.SetObjectParameter(contact, "planeNormal", n)
        if jumped:
            self._reset_gaps(jumped)

    def _reset_gaps(self, jumped: list[tuple[int, int, list[float], list[float]]]) -> None:
        """Set the gap state of each (wheel, contact, point, normal) to its disc's gap
        above that plane, in the current and the step's start configuration."""
        sd = self._mbs.systemData
        for config in (exu.ConfigurationType.Current, exu.ConfigurationType.StartOfStep):
            data = sd.GetDataCoordinates(configuration=config)
            for wheel, contact, q, n in jumped:
                first = self._data_index[int(self._mbs.GetObject(contact)["nodeNumber"])]
                data[first + 2] = self._disc_gap(wheel, np.asarray(q), np.asarray(n))
            sd.SetDataCoordinates(data, configuration=config)

    def _compute_outputs(self) -> PlantOutputs:
        a, sp, mbs = self._a, self.params.solver, self._mbs
        n = a.chassis_node
        rot = mbs.GetNodeOutput(n, _OUT.RotationMatrix).tolist()  # row-major 3x3
        omega = mbs.GetNodeOutput(n, _OUT.AngularVelocity).tolist()
        lx, ly, lz = a.rear_axle_local
        r = [rot[3 * i] * lx + rot[3 * i + 1] * ly + rot[3 * i + 2] * lz for i in range(3)]
        v_p = _add(mbs.GetNodeOutput(n, _OUT.Velocity).tolist(), _vcross(omega, r))
        acc_cg = mbs.GetNodeOutput(n, _OUT.Acceleration).tolist()
        # angular acceleration: backward difference over the communication step (the Lie-group
        # node's rotation accelerations in ODE2_tt are not the angular acceleration)
        t_prev, omega_prev = self._omega_prev
        dt = self.time - t_prev
        alpha = [(w - w0) / dt for w, w0 in zip(omega, omega_prev, strict=True)] if dt > 0.0 else [0.0] * 3
        self._omega_prev = (self.time, np.array(omega))
        acc_p = _add(_add(acc_cg, _vcross(alpha, r)), _vcross(omega, _vcross(omega, r)))
        sx, sy, sz = a.seat_local
        r_seat = [rot[3 * i] * sx + rot[3 * i + 1] * sy + rot[3 * i + 2] * sz for i in range(3)]
        acc_seat = _add(_add(acc_cg, _vcross(alpha, r_seat)), _vcross(omega, _vcross(omega, r_seat)))
        seat_acc_z = acc_seat[1] * math.sin(self._bank) + acc_seat[2] * math.cos(self._bank)
        hn = max(math.hypot(rot[0], rot[3]), 1e-12)
        fwd, left = (rot[0] / hn, rot[3] / hn), (-rot[3] / hn, rot[0] / hn)
        if self._terrain is None:
            roll, pitch, yaw = tait_bryan_zyx(np.array(rot).reshape(3, 3))
            cross_slope = math.asin(math.sin(self._bank) * left[1])
        else:
            roll, pitch, yaw, cross_slope = self._against_the_terrain(rot)
        fn = tuple(float(mbs.GetObjectOutput(c, _OUT.ForceLocal)[2]) for c in a.contacts)
        if a.second_contacts:  # a wheel's load: both its contacts' normal forces
            fn = tuple(
                f + float(mbs.GetObjectOutput(c, _OUT.ForceLocal)[2])
                for f, c in zip(fn, a.second_contacts, strict=True)
            )
        alphas, slips = self._wheel_slips()
        omega_local, specific_force = self._imu_truth(rot, omega, alpha, acc_cg)
        lifted = wheels_lifted(fn, sp.lift_force)
        self._rollover = self._rollover or self._rolled_over(side_lifted(lifted), roll)
        position = _add(mbs.GetNodeOutput(n, _OUT.Position).tolist(), r)
        return PlantOutputs(
            time=self.time,
            normal_forces=fn,  # type: ignore[arg-type]
            llt=lateral_load_transfer(fn),
            yaw_rate=omega_local[2],
            roll=roll,
            pitch=pitch,
            yaw=yaw,
            speed=math.hypot(v_p[0], v_p[1]),
            forward_speed=v_p[0] * fwd[0] + v_p[1] * fwd[1],
            lateral_acceleration=acc_p[0] * left[0] + acc_p[1] * left[1],
            lateral_acceleration_cg=acc_cg[0] * left[0] + acc_cg[1] * left[1],
            position=tuple(position),  # type: ignore[arg-type]
            slip_angles=alphas,
            slip_ratios=slips,
            wheel_lifted=lifted,  # type: ignore[arg-type]
            rollover=self._rollover,
            drive_torque=self._drive_torque,
            cross_slope=cross_slope,
            seat_acc_z=seat_acc_z,
            angular_velocity=omega_local,
            specific_force=specific_force,
            wheel_spins=tuple(k[4] for k in self._kin),  # type: ignore[arg-type]
        )

    def _imu_truth(
        self, rot: list[float], omega: list[float], alpha: list[float], acc_cg: list[float]
    ) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """What an ideal IMU at the mount (``QuadBikeParams.imu``) reads, in the chassis
        frame: the chassis' angular velocity [rad/s], and the specific force (acceleration
        minus gravity) of the mounting point [m/s^2], for the chassis rotation ``rot``
        (row-major, 9 floats), the angular velocity ``omega`` and acceleration ``alpha``
        and the CG's acceleration ``acc_cg`` (world frame)."""
        m = self.params.imu
        lx, ly, lz = (a + b for a, b in zip(self._a.rear_axle_local, (m.x, m.y, m.z), strict=True))
        r = [rot[3 * i] * lx + rot[3 * i + 1] * ly + rot[3 * i + 2] * lz for i in range(3)]
        acc = _add(_add(acc_cg, _vcross(alpha, r)), _vcross(omega, _vcross(omega, r)))
        f = [a - g for a, g in zip(acc, gravity_vector(self._bank), strict=True)]
        local = tuple(float(sum(rot[3 * i + j] * f[i] for i in range(3))) for j in range(3))  # R^T f
        w = self._mbs.GetNodeOutput(self._a.chassis_node, _OUT.AngularVelocityLocal).tolist()
        return (w[0], w[1], w[2]), local  # type: ignore[return-value]

    def _rolled_over(self, side_lifted: bool, roll: float) -> bool:
        """Whether the vehicle has rolled over now (``Solver.lift_duration``): the roll
        past the tipping angle, or one side's wheels lifted (on natural ground, for
        ``lift_duration``)."""
        sp = self.params.solver
        if abs(roll) > sp.tipping_roll:
            return True
        if self._terrain is None:
            return side_lifted
        if not side_lifted:
            self._lifted_since = None
            return False
        if self._lifted_since is None:
            self._lifted_since = self.time
        return self.time - self._lifted_since >= sp.lift_duration - 1e-9

    def _ground_frame(self) -> list[list[float]]:
        """The ground's frame under the vehicle on terrain, as a row-major 3x3 list (columns:
        x, y, z in the world): z normal to the least-squares plane z = c0 + cx x + cy y
        through the four tires' (first) contact points, x the world's x in that plane.
        Plain floats: it runs once per communication step."""
        pts = _ground_points(self._planes[-1][0] if self._planes else self._contact_planes_now()[0]).tolist()
        n = len(pts)
        mx, my, mz = (sum(p[i] for p in pts) / n for i in range(3))
        sxx = sum((p[0] - mx) ** 2 for p in pts)
        syy = sum((p[1] - my) ** 2 for p in pts)
        sxy = sum((p[0] - mx) * (p[1] - my) for p in pts)
        sxz = sum((p[0] - mx) * (p[2] - mz) for p in pts)
        syz = sum((p[1] - my) * (p[2] - mz) for p in pts)
        det = sxx * syy - sxy * sxy
        cx, cy = (sxz * syy - syz * sxy) / det, (syz * sxx - sxz * sxy) / det
        scale = 1.0 / math.sqrt(1.0 + cx * cx + cy * cy)
        z = [-cx * scale, -cy * scale, scale]
        x = [1.0 - z[0] * z[0], -z[0] * z[1], -z[0] * z[2]]  # e_x minus its normal part
        norm = math.sqrt(sum(c * c for c in x))
        x = [c / norm for c in x]
        y = _vcross(z, x)
        return [[x[i], y[i], z[i]] for i in range(3)]

    def _against_the_terrain(self, rot: list[float]) -> tuple[float, float, float, float]:
        """(roll, pitch, yaw) of the chassis of rotation ``rot`` (row-major, 9 floats)
        against the ground's frame under it (:meth:`_ground_frame`), and the cross slope:
        the angle by which that ground, across the chassis' heading, is tilted against
        the level (normal to gravity, which the bank turns) [rad]."""
        g = self._ground_frame()
        r = [rot[0:3], rot[3:6], rot[6:9]]
        rel = [[sum(g[k][i] * r[k][j] for k in range(3)) for j in range(3)] for i in range(3)]  # G^T R
        roll, pitch, yaw = tait_bryan_zyx(np.array(rel))
        normal = [g[0][2], g[1][2], g[2][2]]
        ahead = [r[0][0], r[1][0], r[2][0]]
        along = sum(a * b for a, b in zip(ahead, normal, strict=True))
        heading = [a - along * b for a, b in zip(ahead, normal, strict=True)]
        norm = math.sqrt(sum(c * c for c in heading))
        across = _vcross(normal, [c / norm for c in heading])
        up = (0.0, math.sin(self._bank), math.cos(self._bank))
        return (
            roll,
            pitch,
            yaw,
            math.asin(max(-1.0, min(1.0, sum(a * b for a, b in zip(across, up, strict=True))))),
        )

    def _wheel_kinematics(self) -> list[tuple[float, float, float, float, float]]:
        """Per wheel (x, y [m], V_x, V_y [m/s] in its heading frame, spin [rad/s]).

        Plain floats: numpy costs about 1 us per operation on 3-vectors, which added up to
        a third of the step time.
        """
        kin = []
        for node in self._a.wheel_nodes:
            r = self._mbs.GetNodeOutput(node, _OUT.RotationMatrix).tolist()
            ax, ay, az = r[1], r[4], r[7]  # wheel axis: second column
            n = max(math.hypot(ax, ay), 1e-12)
            vx, vy, _ = self._mbs.GetNodeOutput(node, _OUT.Velocity).tolist()
            wx, wy, wz = self._mbs.GetNodeOutput(node, _OUT.AngularVelocity).tolist()
            x, y, _ = self._mbs.GetNodeOutput(node, _OUT.Position).tolist()
            kin.append((x, y, (vx * ay - vy * ax) / n, (vx * ax + vy * ay) / n, wx * ax + wy * ay + wz * az))
        return kin

    def _wheel_slips(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        self._kin = self._wheel_kinematics()
        alphas = tuple(slip_angle(k[2], k[3]) for k in self._kin)
        slips = tuple(
            slip_ratio(k[2], k[4], w.radius) for k, w in zip(self._kin, self._a.layout, strict=True)
        )
        return alphas, slips
