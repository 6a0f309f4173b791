"""Standard vehicle tests run on the plant through its stepping API.

- :func:`tilt_table`: SAE J2180 / ISO 16231-2. The platform (the ground) tilts slowly
  until the uphill wheels lift; the tilt ratio Ktt = tan(angle at lift-off) is compared
  with the static stability factor Kst = c / (2 h) of the model's own CG and track.
- :func:`steady_state_circle`: ISO 4138, constant-radius method. A driver holds the
  vehicle on a circle while the speed rises slowly until a wheel lifts: roll, understeer
  and LLT gradients against the lateral acceleration, and a_y at the first lift, to compare
  with the tilt table's Ktt.
- :func:`step_steer`: ISO 7401. At constant speed, a fast steering ramp to the angle of a
  target steady lateral acceleration: overshoots of LLT and roll, response times, and the
  roll mode's damping ratio.

The driving tests turn left and take a_y = v ψ̇ (:func:`path_lateral_acceleration`).

The same tests are scenario files in ``scenarios/vehicle_tests/`` (``atvsim check``);
results and plots are in ``docs/plant.md``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np
from scipy.signal import find_peaks

from plant_exudyn.assembly import GRAVITY
from plant_exudyn.model import QuadBikeModel, build_quad_bike
from plant_exudyn.outputs import WHEEL_NAMES, PlantInputs, PlantOutputs
from plant_exudyn.params import QuadBikeParams

H = 0.01  # communication step [s]


@dataclass(frozen=True)
class TiltTableResult:
    """Result of one tilt-table test.

    Attributes:
        ktt: tilt table ratio, tan of the platform angle at which both uphill wheels have
            lifted [1].
        kst: static stability factor c / (2 h) of the model's mass-weighted CG [1].
        first_lift: tan of the platform angle at which the first uphill wheel lifted [1].
        tan_angle, llt: the platform's tan(angle) [1] and the LLT [1] over the test.
    """

    ktt: float
    kst: float
    first_lift: float
    tan_angle: tuple[float, ...]
    llt: tuple[float, ...]

    @property
    def ratio(self) -> float:
        """Ktt / Kst [1]."""
        return self.ktt / self.kst


def tilt_table(
    params: QuadBikeParams, start: float = 0.30, rate: float = math.radians(0.25), mu: float = 1.5
) -> TiltTableResult:
    """Tilt the ground from ``start`` [rad] (where the plant starts in equilibrium) at
    ``rate`` [rad/s] until two wheels of one side have lifted; the vehicle is parked (no
    drive, no brake) on ground of friction ``mu`` [1] (a tilt table's high-grip deck).

    Raises ``ValueError`` if the vehicle has not lifted by 60 degrees.
    """
    model = _start(replace(params, ground=replace(params.ground, bank_angle=start)), mu)
    kst = model.static_stability_factor
    log: list[PlantOutputs] = []
    _drive(
        model, 0, (math.radians(60.0) - start) / rate, lambda t, o: PlantInputs(ground_tilt=rate * t), log=log
    )
    model.close()
    tans = tuple(math.tan(start + rate * o.time) for o in log)
    llts = tuple(o.llt for o in log)
    first = next((tan for tan, o in zip(tans, log, strict=True) if any(o.wheel_lifted)), math.nan)
    if log[-1].rollover:
        return TiltTableResult(tans[-1], kst, first, tans, llts)
    raise ValueError(f"no lift-off up to 60 degrees (LLT {llts[-1]:.3f})")


# ------------------------------------------------------------ common to the driving tests
Command = Callable[[float, PlantOutputs], PlantInputs]
"""The inputs of the step that starts at t [s], given the outputs at t."""

_ACCELERATION = 1.0  # m/s^2: the open-loop start from rest of the driving tests


def yaw_rate_vertical(o: PlantOutputs) -> float:
    """Yaw rate about the vertical, ψ̇ = r / (cos φ cos θ) [rad/s], from the gyro rate r
    about the chassis z axis [rad/s], the roll φ and the pitch θ [rad]; exact when the
    pitch is steady."""
    return o.yaw_rate / (math.cos(o.roll) * math.cos(o.pitch))


def path_lateral_acceleration(o: PlantOutputs) -> float:
    """a_y = v ψ̇ [m/s^2]: forward speed of the rear-axle centre [m/s] times
    :func:`yaw_rate_vertical` [rad/s], the centripetal acceleration of the vehicle's path
    (one of ISO 4138's measures; the sideslip rate's share v β̇ is left out).

    In a steady turn it equals the chassis CG's ``lateral_acceleration_cg`` to within the
    CG's outward shift by roll (< 1 %). In a transient it is the better signal: the sprung
    mass's CG sits high above its roll axis, so its acceleration carries the roll oscillation.
    """
    return o.forward_speed * yaw_rate_vertical(o)


def _start(params: QuadBikeParams, mu: float) -> QuadBikeModel:
    model = build_quad_bike(replace(params, tire=replace(params.tire, mu=mu)))
    model.initialize()
    return model


def _drive(
    model: QuadBikeModel,
    k: int,
    end: float,
    command: Command,
    stop: Callable[[PlantOutputs], bool] = lambda o: False,
    log: list[PlantOutputs] | None = None,
) -> int:
    """Step the model from t = k H to ``end`` [s], with the inputs of ``command``, until the
    plant reports rollover or ``stop`` holds for a step's outputs (that step is kept).
    Appends every step's outputs to ``log``; returns the step counter reached."""
    o = model.outputs()
    while k * H < end - 1e-9:
        t = k * H
        model.set_inputs(command(t, o))
        o = model.step(t, H)
        k += 1
        if log is not None:
            log.append(o)
        if o.rollover or stop(o):
            break
    return k


def _accelerate(model: QuadBikeModel, speed: float, steering: Callable[[PlantOutputs], float]) -> int:
    """From rest to ``speed`` [m/s] at about 1 m/s^2 with an open-loop drive torque (the PI
    speed driver would overshoot by 1-2 % and take seconds to settle); returns the step
    counter reached."""
    torque = model.total_mass * _ACCELERATION * model.params.geometry.wheel_radius_rear

    def command(t: float, o: PlantOutputs) -> PlantInputs:
        return PlantInputs(steering=steering(o), speed_control=False, drive_torque=torque)

    k = _drive(model, 0, 3.0 * speed / _ACCELERATION, command, lambda o: o.forward_speed >= speed)
    if model.outputs().forward_speed < speed:
        raise ValueError(f"the vehicle did not reach {speed} m/s from rest")
    return k


def _fit(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """(slope, intercept) of the least-squares line through (x, y); nan with < 10 points."""
    if len(x) < 10:
        return math.nan, math.nan
    slope, intercept = np.polyfit(x, y, 1)
    return float(slope), float(intercept)


# ------------------------------------------------------------ ISO 4138: steady-state circle
SteadyStop = Literal["lift", "rollover", "limit"]

_RUNAWAY_STEER = 0.3  # rad past the Ackermann steer: the tires slide, no circle exists


@dataclass(frozen=True)
class SteadyStateResult:
    """Result of one steady-state circular test (ISO 4138, constant radius, left turn).

    The arrays hold one sample per communication step over the slow speed ramp; a_y is
    :func:`path_lateral_acceleration`. The gradients are slopes of least-squares lines
    against a_y / g over the linear range: a_y <= ``linear_ay`` g, or up to the first lift.

    Attributes:
        radius: radius of the rear-axle centre's circle [m].
        lateral_acceleration: a_y [m/s^2].
        llt: lateral load transfer [1] (> 0 in a left turn).
        roll: chassis roll [rad] (> 0 to the right: outward in a left turn).
        steering: centre-wheel steering angle commanded by the driver [rad].
        speed: forward speed of the rear-axle centre [m/s].
        ackermann_steer: the kinematic steer atan(L / R) [rad].
        steer_intercept: the steering fit's value at a_y = 0 [rad] (≈ ``ackermann_steer``).
        roll_gradient: d roll / d(a_y / g) [deg/g].
        understeer_gradient: d(steering - ackermann_steer) / d(a_y / g) [deg/g]; > 0 understeer.
        llt_gradient: d LLT / d(a_y / g) [1/g].
        lift_ay: a_y / g at the first step with a lifted wheel (clamped normal force below
            the plant's lift threshold: ``PlantOutputs.wheel_lifted``) [1], read off a
            least-squares line through the last second of a_y against time (a_y ramps
            linearly; the line ignores any oscillation of the yaw rate); nan if none.
        lifted_wheel: the first lifted wheel ("FL", "FR", "RL", "RR"), "" if none.
        stopped_by: "lift" (a wheel lifted), "rollover" (the plant's flag without a lift),
            "limit" (the ramp reached ``max_ay``, or the steering ran 0.3 rad past the
            Ackermann steer: the tires slide, and no circle of that radius exists).
        kst: static stability factor c / (2 h) of the model [1].
    """

    radius: float
    lateral_acceleration: tuple[float, ...]
    llt: tuple[float, ...]
    roll: tuple[float, ...]
    steering: tuple[float, ...]
    speed: tuple[float, ...]
    ackermann_steer: float
    steer_intercept: float
    roll_gradient: float
    understeer_gradient: float
    llt_gradient: float
    lift_ay: float
    lifted_wheel: str
    stopped_by: SteadyStop
    kst: float

    def lift_ratio(self, ktt: float) -> float:
        """``lift_ay`` / ``ktt`` [1], with the tilt table's Ktt (:func:`tilt_table`) of the
        same vehicle; the goal on high grip is >= 0.9 (:meth:`meets_lift_goal`)."""
        return self.lift_ay / ktt

    def meets_lift_goal(self, ktt: float, fraction: float = 0.9) -> bool:
        """No wheel lifted below ``fraction`` x ``ktt`` x g of lateral acceleration (a run
        that ended at a limit without a lift meets it)."""
        return self.stopped_by == "limit" or self.lift_ratio(ktt) >= fraction


@dataclass
class _CurvatureDriver:
    """The steady-state test's driver: the Ackermann steer plus an integral of the path-
    curvature error e = 1 / R - ψ̇ / v [1/m]: steering = atan(L / R) + L ki ∫e dt.

    With steering ≈ L x curvature the loop settles e with the time constant 1 / ki (1 s).
    No proportional part: the curvature answers the steering within a communication step
    (the tires hardly slip), so a gain kp acts around a one-step delay. kp = 0.5 set the
    paper ISM's steering swinging between 0.7 and 9 deg at 3 m/s with a 0.5 ms internal
    step, and the SISM's at 0.5 m/s; the integral alone corrects ki H = 1 % of the error
    per step. The steering needed changes slowly (understeer gradient x 0.01 g/s): the
    radius stays within 0.2 %. Holding the curvature holds the radius;
    only the circle's centre may drift in transients, which a steady-state test does not
    see. At walking pace ψ̇ / v is ill-conditioned: the start from rest steers the
    Ackermann angle alone.
    """

    radius: float  # [m]
    wheelbase: float  # [m]
    ki: float = 1.0  # [1/s]
    integral: float = 0.0  # ∫e dt [s/m]
    history: list[float] = field(default_factory=list)  # every steering returned [rad]

    @property
    def ackermann(self) -> float:
        """atan(L / R) [rad]."""
        return math.atan(self.wheelbase / self.radius)

    def steering(self, o: PlantOutputs) -> float:
        """Steering [rad] for the step that follows the outputs ``o``."""
        self.integral += (1.0 / self.radius - yaw_rate_vertical(o) / max(o.forward_speed, 0.5)) * H
        self.history.append(self.ackermann + self.wheelbase * self.ki * self.integral)
        return self.history[-1]


def steady_state_circle(
    params: QuadBikeParams,
    radius: float = 15.0,
    ay_rate: float = 0.1,
    mu: float = 1.5,
    max_ay: float = 1.2 * GRAVITY,
    linear_ay: float = 0.3,
) -> SteadyStateResult:
    """ISO 4138 steady-state circular driving, constant-radius method, turning left on
    ground of friction ``mu`` [1] (high grip, as the tilt table's deck).

    The driver (:class:`_CurvatureDriver`) holds the rear-axle centre on the circle of
    ``radius`` [m]. The vehicle starts from rest at 1 m/s^2 (open-loop drive torque, the
    Ackermann steer) to the speed of a_y = 0.05 g, holds it 3 s under the plant's PI speed
    driver and the path driver, then the speed reference follows v = sqrt(R a(t)),
    a(t) = 0.05 g + ``ay_rate`` t [m/s^3] (t from the ramp's start), until a wheel lifts,
    the plant reports rollover, a(t) passes ``max_ay`` [m/s^2] or the steering runs away
    (``SteadyStateResult.stopped_by``). The fits take a_y <= ``linear_ay`` g [1].

    Quasi-static: 0.1 m/s^3 (0.01 g/s; the speed then rises by R a' / (2 v), below
    0.1 m/s^2 over the upper half) is two orders slower than the roll and yaw modes (time
    constants below 0.2 s); halving it moved the paper ISM's lift a_y by 0.6 %. The test
    lasts about a_lift / ``ay_rate``: 50 s of simulated time to 0.5 g.

    Raises ``ValueError`` if ``radius`` or ``ay_rate`` is not positive.
    """
    if radius <= 0.0 or ay_rate <= 0.0:
        raise ValueError(f"radius ({radius} m) and ay_rate ({ay_rate} m/s^3) must be > 0")
    model = _start(params, mu)
    driver = _CurvatureDriver(radius, params.geometry.wheelbase)
    ay0 = 0.05 * GRAVITY
    v0 = math.sqrt(radius * ay0)
    k = _accelerate(model, v0, lambda o: driver.ackermann)
    k = _drive(model, k, k * H + 3.0, lambda t, o: PlantInputs(steering=driver.steering(o), speed_ref=v0))
    t0 = k * H

    def command(t: float, o: PlantOutputs) -> PlantInputs:
        return PlantInputs(
            steering=driver.steering(o), speed_ref=math.sqrt(radius * (ay0 + ay_rate * (t - t0)))
        )

    def stop(o: PlantOutputs) -> bool:
        runaway = driver.history[-1] - driver.ackermann > _RUNAWAY_STEER
        return any(o.wheel_lifted) or runaway or ay0 + ay_rate * (o.time - t0) > max_ay

    log: list[PlantOutputs] = []
    first = len(driver.history)
    _drive(model, k, math.inf, command, stop, log)
    kst = float(model.static_stability_factor)
    model.close()
    return _steady_result(driver, log, driver.history[first:], linear_ay, kst)


def _steady_result(
    driver: _CurvatureDriver, log: list[PlantOutputs], steering: list[float], linear_ay: float, kst: float
) -> SteadyStateResult:
    ay = np.array([path_lateral_acceleration(o) for o in log])
    llt = np.array([o.llt for o in log])
    roll = np.array([o.roll for o in log])
    delta = np.array(steering)
    last = log[-1]
    lifted = [name for name, up in zip(WHEEL_NAMES, last.wheel_lifted, strict=True) if up]
    stopped_by: SteadyStop = "lift" if lifted else "rollover" if last.rollover else "limit"
    linear = ay <= linear_ay * GRAVITY
    if lifted:
        linear[-1] = False
    x = ay[linear] / GRAVITY
    roll_gradient, _ = _fit(x, np.degrees(roll[linear]))
    understeer, intercept = _fit(x, np.degrees(delta[linear] - driver.ackermann))
    llt_gradient, _ = _fit(x, llt[linear])
    return SteadyStateResult(
        radius=driver.radius,
        lateral_acceleration=tuple(ay.tolist()),
        llt=tuple(llt.tolist()),
        roll=tuple(roll.tolist()),
        steering=tuple(delta.tolist()),
        speed=tuple(o.forward_speed for o in log),
        ackermann_steer=driver.ackermann,
        steer_intercept=driver.ackermann + math.radians(intercept),
        roll_gradient=roll_gradient,
        understeer_gradient=understeer,
        llt_gradient=llt_gradient,
        lift_ay=_end_of_line(ay) / GRAVITY if lifted else math.nan,
        lifted_wheel=lifted[0] if lifted else "",
        stopped_by=stopped_by,
        kst=kst,
    )


def _end_of_line(x: np.ndarray) -> float:
    """The value at the last sample of the least-squares line through the last second of
    ``x`` (one sample per step)."""
    tail = x[-round(1.0 / H) :]
    if len(tail) < 2:
        return float(x[-1])
    slope, intercept = np.polyfit(np.arange(len(tail)), tail, 1)
    return float(intercept + slope * (len(tail) - 1))


# ------------------------------------------------------------ ISO 7401: step steer
_SETTLE = 2.0  # s of straight running at the test speed before the sweep or the step
_LEAD = 0.5  # s recorded before the steering ramp
_STEADY = 2.0  # s: the steady state is the mean over the last _STEADY s of the hold
_SWEEP_RATE = math.radians(1.0)  # rad/s: the quasi-static steering sweep
_MAX_RUNS = 4


@dataclass(frozen=True)
class StepSteerResult:
    """Result of one step-steer test (ISO 7401), turning left.

    Time runs from the 50 % point of the steering ramp (ISO 7401's origin); the arrays start
    0.5 s before the ramp, one sample per communication step. a_y is
    :func:`path_lateral_acceleration`, the yaw rate :func:`yaw_rate_vertical`; all signals
    are as the plant gives them. (With Newmark gamma 0.6 the yaw rate kept a 25 Hz limit
    cycle of about 3 % after the step at the 2 ms internal step, and the procedure
    low-passed a_y and the yaw rate at 10 Hz. At gamma 0.7 it is gone, and the filter
    moved only the response times, by 2 ms, and the yaw rate's peak time, by 10 ms: it
    was removed.) Steady values are means over the last 2 s of the run, peaks the maxima
    after the ramp's start. What needs a steady state is nan when the vehicle rolled over.

    Attributes:
        speed: test speed, the reference of the plant's PI speed driver [m/s].
        target_ay: the steady a_y aimed at [m/s^2].
        steering_amplitude: the step's centre-wheel steering angle [rad].
        runs: step runs made to find the amplitude (this result is the last).
        time: [s]; steering: [rad]; lateral_acceleration: [m/s^2]; yaw_rate: [rad/s];
            llt: [1]; roll: [rad] (> 0 outward).
        steady_ay, steady_yaw_rate, steady_llt, steady_roll: steady values [m/s^2, rad/s, 1, rad].
        peak_ay, peak_yaw_rate, peak_llt, peak_roll: peak values [m/s^2, rad/s, 1, rad].
        llt_overshoot, roll_overshoot: (peak / steady - 1) x 100 [%].
        ay_response_time, yaw_rate_response_time: ISO 7401 response times, from 50 % of the
            steering to 90 % of the steady value [s].
        yaw_rate_peak_time: from 50 % of the steering to the yaw rate's maximum [s]; nan if
            the yaw rate does not pass its steady value by 1 % (no peak).
        roll_damping: damping ratio of the roll mode [1] (:func:`roll_mode`; > 1 overdamped).
        roll_frequency: its undamped natural frequency [Hz].
        rollover: the plant reported rollover (``PlantOutputs.rollover``: both wheels of a
            side lifted, or the roll past tipping); the run stopped there.
        rollover_time: when, on ``time`` [s]; nan without rollover.
    """

    speed: float
    target_ay: float
    steering_amplitude: float
    runs: int
    time: tuple[float, ...]
    steering: tuple[float, ...]
    lateral_acceleration: tuple[float, ...]
    yaw_rate: tuple[float, ...]
    llt: tuple[float, ...]
    roll: tuple[float, ...]
    steady_ay: float
    steady_yaw_rate: float
    steady_llt: float
    steady_roll: float
    peak_ay: float
    peak_yaw_rate: float
    peak_llt: float
    peak_roll: float
    llt_overshoot: float
    roll_overshoot: float
    ay_response_time: float
    yaw_rate_response_time: float
    yaw_rate_peak_time: float
    roll_damping: float
    roll_frequency: float
    rollover: bool
    rollover_time: float


def step_steer(
    params: QuadBikeParams,
    target_ay: float = 0.3 * GRAVITY,
    speed: float = 8.0,
    ramp: float = 0.1,
    mu: float = 1.5,
    hold: float = 5.0,
    tolerance: float = 0.02,
) -> StepSteerResult:
    """ISO 7401 step steer to the left at ``speed`` [m/s] on ground of friction ``mu`` [1].

    The vehicle starts from rest at 1 m/s^2 (open-loop drive torque), then runs straight
    for 2 s under the plant's PI speed driver at ``speed`` (8 m/s: ISO 7401's 80 km/h is a
    car's; an ATV's turns are driven at 20-40 km/h). Its state there is saved. The steering
    then rises linearly over ``ramp`` [s] (ISO 7401: at most 0.15 s; 0.1 s is 50 deg/s for
    5 deg, the ramp of a handlebar thrown over by the rider), and is held ``hold`` [s].

    The amplitude, for a steady a_y of ``target_ay`` [m/s^2]: a quasi-static sweep from
    the saved state (1 deg/s, at the same speed) gives the steering where a_y reaches the
    target (past a rollover or a 0.5 rad limit of the sweep: the line through its last
    second, extrapolated), and the sweep's slope d a_y / d steering. Step runs, each from
    the saved state, then correct the amplitude by Newton steps on that slope until the
    steady a_y is within ``tolerance`` [1] of the target (at most 4 runs; one for each
    configuration of docs/plant.md). A run that rolls over ends the search: the result says so
    (``rollover``), with nan for the values that need a steady state.

    Raises ``ValueError`` unless ``target_ay``, ``speed`` and ``ramp`` are positive and
    ``hold`` is at least the 2 s of the steady window, or if the sweep's a_y does not grow
    with the steering (the tires slide) before it reaches the target.
    """
    if min(target_ay, speed, ramp) <= 0.0 or hold < _STEADY:
        raise ValueError(f"step_steer needs target_ay, speed, ramp > 0 and hold >= {_STEADY} s")
    model = _start(params, mu)
    k0 = _accelerate(model, speed, lambda o: 0.0)
    k0 = _drive(model, k0, k0 * H + _SETTLE, lambda t, o: PlantInputs(speed_ref=speed))
    straight = model.save_state()
    amplitude, slope = _sweep(model, k0, speed, target_ay)
    runs = 0
    while True:
        model.restore_state(straight)
        runs += 1
        run = _step_run(model, k0, speed, amplitude, ramp, hold)
        steady_ay = _steady(run.time, run.lateral_acceleration)
        if run.rollover or abs(steady_ay / target_ay - 1.0) <= tolerance or runs == _MAX_RUNS:
            break
        amplitude += (target_ay - steady_ay) / slope
    model.close()
    return replace(run, target_ay=target_ay, runs=runs)


def _sweep(model: QuadBikeModel, k0: int, speed: float, target_ay: float) -> tuple[float, float]:
    """(steering [rad] where a quasi-static sweep reaches ``target_ay`` [m/s^2], and
    d a_y / d steering [m/s^2/rad] over the sweep's last second)."""
    t0 = k0 * H
    log: list[PlantOutputs] = []

    def command(t: float, o: PlantOutputs) -> PlantInputs:
        return PlantInputs(steering=_SWEEP_RATE * (t + H - t0), speed_ref=speed)

    _drive(
        model, k0, t0 + 0.5 / _SWEEP_RATE, command, lambda o: path_lateral_acceleration(o) >= target_ay, log
    )
    n = round(1.0 / H)
    delta = _SWEEP_RATE * (np.array([o.time for o in log[-n:]]) - t0)
    ay = np.array([path_lateral_acceleration(o) for o in log[-n:]])
    slope, intercept = _fit(delta, ay)
    if not slope > 0.0:
        raise ValueError(f"a_y does not grow with the steering at {ay[-1]:.3f} m/s^2: the tires slide")
    if ay[-1] >= target_ay:  # reached: between the last two samples
        d0, d1, a0, a1 = delta[-2], delta[-1], ay[-2], ay[-1]
        return float(d0 + (target_ay - a0) * (d1 - d0) / (a1 - a0)), slope
    return (target_ay - intercept) / slope, slope


def _steady(time: tuple[float, ...], x: tuple[float, ...]) -> float:
    """Mean of ``x`` over the last _STEADY s of ``time`` [s]."""
    t = np.asarray(time)
    return float(np.mean(np.asarray(x)[t > t[-1] - _STEADY]))


def _step_run(
    model: QuadBikeModel, k0: int, speed: float, amplitude: float, ramp: float, hold: float
) -> StepSteerResult:
    """One step from the straight state at step ``k0``; target_ay and runs left at 0."""
    start = k0 * H + _LEAD  # the ramp's start [s]

    def profile(t: float) -> float:
        return amplitude * min(1.0, max(0.0, (t - start) / ramp))

    def command(t: float, o: PlantOutputs) -> PlantInputs:
        # the knuckles move linearly over a step to its command: the profile at its end
        return PlantInputs(steering=profile(t + H), speed_ref=speed)

    log: list[PlantOutputs] = []
    _drive(model, k0, start + ramp + hold, command, log=log)
    t = np.array([o.time for o in log])
    signals = {
        "lateral_acceleration": np.array([path_lateral_acceleration(o) for o in log]),
        "yaw_rate": np.array([yaw_rate_vertical(o) for o in log]),
        "llt": np.array([o.llt for o in log]),
        "roll": np.array([o.roll for o in log]),
    }
    time = t - start - 0.5 * ramp
    return _step_result(time, [profile(x) for x in t], signals, speed, amplitude, ramp, log[-1].rollover)


def _step_result(
    time: np.ndarray,
    steering: list[float],
    signals: dict[str, np.ndarray],
    speed: float,
    amplitude: float,
    ramp: float,
    rollover: bool,
) -> StepSteerResult:
    after = time >= -0.5 * ramp - 1e-9  # from the ramp's start
    steady = {k: math.nan if rollover else _steady(tuple(time), tuple(x)) for k, x in signals.items()}
    peak = {k: float(np.max(x[after])) for k, x in signals.items()}
    ay, r = signals["lateral_acceleration"], signals["yaw_rate"]
    i_peak = int(np.argmax(np.where(after, r, -np.inf)))
    has_peak = peak["yaw_rate"] > 1.01 * steady["yaw_rate"]
    zeta, frequency = (math.nan, math.nan) if rollover else roll_mode(time, signals["roll"], steady["roll"])
    return StepSteerResult(
        speed=speed,
        target_ay=0.0,
        steering_amplitude=amplitude,
        runs=0,
        time=tuple(time.tolist()),
        steering=tuple(steering),
        lateral_acceleration=tuple(ay.tolist()),
        yaw_rate=tuple(r.tolist()),
        llt=tuple(signals["llt"].tolist()),
        roll=tuple(signals["roll"].tolist()),
        steady_ay=steady["lateral_acceleration"],
        steady_yaw_rate=steady["yaw_rate"],
        steady_llt=steady["llt"],
        steady_roll=steady["roll"],
        peak_ay=peak["lateral_acceleration"],
        peak_yaw_rate=peak["yaw_rate"],
        peak_llt=peak["llt"],
        peak_roll=peak["roll"],
        llt_overshoot=(peak["llt"] / steady["llt"] - 1.0) * 100.0,
        roll_overshoot=(peak["roll"] / steady["roll"] - 1.0) * 100.0,
        ay_response_time=_crossing(time, ay, 0.9 * steady["lateral_acceleration"]),
        yaw_rate_response_time=_crossing(time, r, 0.9 * steady["yaw_rate"]),
        yaw_rate_peak_time=float(time[i_peak]) if has_peak else math.nan,
        roll_damping=zeta,
        roll_frequency=frequency,
        rollover=rollover,
        rollover_time=float(time[-1]) if rollover else math.nan,
    )


def _crossing(time: np.ndarray, x: np.ndarray, level: float) -> float:
    """First time >= 0 [s] at which ``x`` reaches ``level`` (linear between samples); nan
    if it never does or ``level`` is nan."""
    above = (time >= 0.0) & (x >= level)
    if math.isnan(level) or not above.any():
        return math.nan
    i = int(np.argmax(above))
    if i == 0 or time[i - 1] < 0.0:
        return float(time[i])
    return float(time[i - 1] + (level - x[i - 1]) * (time[i] - time[i - 1]) / (x[i] - x[i - 1]))


def roll_mode(time: np.ndarray, roll: np.ndarray, steady: float) -> tuple[float, float]:
    """(damping ratio [1], undamped natural frequency [Hz]) of the roll mode, from the roll
    φ [rad] of a step response about its ``steady`` value [rad] over ``time`` [s] (0 at
    the step, uniformly sampled).

    The extrema of φ - steady after φ first reaches ``steady``, above a noise floor of 2 %
    of ``steady``, alternate in sign:

    - two or more: the logarithmic decrement. A least-squares line through ln |extremum|
      against its index gives the half-cycle decrement Λ, ζ = Λ / sqrt(π^2 + Λ^2); the
      mean spacing of the extrema is half the damped period. The first half-cycle (from
      the step to the first peak) is left out: the steering ramp and the a_y response
      shape it.
    - one (the first overshoot only, the second below the floor: ζ above about 0.6): the
      overshoot OS of a second-order step response, ζ = -ln OS / sqrt(π^2 + ln^2 OS), and
      its peak time π / ω_d; this takes the excitation as a step, fair when a_y rises
      much faster than the roll period.
    - none (φ never passes ``steady`` by the floor): (1.0, nan), i.e. ζ >= 1, critically
      damped or overdamped, which a step response cannot tell apart; 1.0 is a bound.
    """
    t = np.asarray(time, dtype=float)
    d = np.asarray(roll, dtype=float) - steady
    floor = max(0.02 * abs(steady), 1e-6)
    sign = math.copysign(1.0, steady)
    reached = (t >= 0.0) & (sign * d >= 0.0)
    if not reached.any():
        return 1.0, math.nan
    first = int(np.argmax(reached))
    tail = sign * d[first:]
    extrema: list[int] = []
    for i in sorted([*find_peaks(tail, height=floor)[0], *find_peaks(-tail, height=floor)[0]]):
        if extrema and (tail[i] > 0) == (tail[extrema[-1]] > 0):  # same sign: keep the larger
            if abs(tail[i]) > abs(tail[extrema[-1]]):
                extrema[-1] = i
            continue
        extrema.append(i)
    if not extrema:
        return 1.0, math.nan
    times = t[first:][extrema]
    if len(extrema) == 1:
        decrement = -math.log(tail[extrema[0]] / abs(steady))
        zeta = decrement / math.hypot(math.pi, decrement)
        return zeta, 1.0 / (2.0 * float(times[0]) * math.sqrt(1.0 - zeta**2))
    decrement = -float(np.polyfit(np.arange(len(extrema)), np.log(np.abs(tail[extrema])), 1)[0])
    zeta = decrement / math.hypot(math.pi, decrement)
    half_period = float(np.mean(np.diff(times)))
    return zeta, 1.0 / (2.0 * half_period * math.sqrt(1.0 - zeta**2))
