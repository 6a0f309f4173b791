"""The device's state estimator: speed, yaw rate and the ground's bank from the sensor
readings (issue 25 §2), so that nothing downstream of the plant reads a state that no
sensor measures.

Inputs are the sensor FMU's readings (``controllers/sensors.py``, :data:`INPUTS` order):
the IMU's gyro [rad/s] and accelerometer (specific force, chassis frame ISO: x forward, y
left, z up; at rest on level ground accel_z = +g) [m/s2], the four wheel-speed pickups
[rad/s], the GNSS speed [m/s] and the steering angle [rad]. Outputs (:data:`OUTPUTS`):

- ``speed`` [m/s]: the rear-axle centre's forward speed, from the pickups of the undriven
  axle (2WD drives the rear: the front wheels, their mean times the wheel radius, carried
  to the rear axle on a rigid body, v_rear = sqrt(v_front^2 - (L r)^2) with L the
  ``wheelbase`` and r the yaw rate: the front axle's speed has the rear's and the yaw's
  L r across it); with all four driven
  (4WD), of the axle whose mean is the smaller (a driven wheel's slip makes it read fast
  while the vehicle pulls). ``gnss_weight`` blends in the GNSS speed (0: none). That
  speed is the slow part of a complementary filter whose fast part is the IMU's forward
  acceleration of the rear axle (accel_x less gravity along the estimated attitude and the
  mount's lever arm), integrated: v += dt a_x, then pulled toward the pickups' speed at
  ``tau_speed``. So the speed has no lag on a ramp, and the pickups' counting quantum
  (0.43 m/s a wheel for a 48-tooth wheel over 0.1 s) is smoothed without one. The
  attitude's correction takes the rear axle's dv/dt from the pickups' speed low-passed at
  ``tau_wheel`` (not from the accelerometer it corrects).
- ``yaw_rate`` [rad/s]: the gyro's z less its bias.
- ``roll``, ``pitch`` [rad]: the chassis' attitude against gravity, > 0 the left side up
  (rotation about +x) and the nose down (about +y), from a complementary filter on the
  direction of gravity in the chassis frame: the up vector u (unit, chassis axes) turns
  with the bias-corrected gyro (u' = -omega x u, exactly over each step for a constant
  rate), and is pulled at ``tau_roll`` toward the accelerometer's specific force less the
  IMU's own acceleration (that of the rear-axle centre moving at (v, 0, 0) in the turning
  chassis, dv/dt + omega x v, and the mount's lever arm ``imu_x/y/z``), normalised; the
  pull is skipped where that vector's norm is more than ``accel_gate`` from g (a bump).
  v r is the turn's centripetal part: in a left turn (r > 0) accel_y > 0 with the
  vehicle level; on a bank raising the left, accel_y = +g sin(bank) at rest.
- ``bank_angle`` [rad]: the ground's bank across the heading (> 0 raises the left side:
  the plant's ``cross_slope`` convention) = roll - s, with s the suspension's roll against
  the ground: the chassis rolls against the ground by +K accel_y in a steady state, toward
  the side the lateral specific force does not push (K = ``roll_gradient`` [rad/(m/s2)],
  measured on the plant, a static slope and a steady turn alike), and gets there as a
  damped oscillator of ``roll_frequency`` [Hz] and ``roll_damping`` (the body's roll mode,
  fitted on the plant: docs/sensors.md), s'' = w^2 (K accel_y - s) - 2 zeta w s'.
- ``gyro_bias_x/y/z`` [rad/s] and ``stationary`` (1 at rest): the device calibrates its
  gyro at rest. It is at rest once every pickup reads at most ``still_wheel``, each gyro
  axis less its bias is within ``still_gyro`` and the specific force within
  ``still_accel`` of its mean over the still period, for ``still_time`` seconds on end;
  the bias is then the mean of the gyro over that still period (a running mean, weighted
  at least dt / ``tau_bias`` per step), held while the vehicle moves.

The steering angle is an input but no estimate reads it: the front axle's speed is carried
to the rear by the gyro's yaw rate rather than by cos(steering), which is as exact on a
rolling turn and better in a slide (Fig. 14's slide: 0.013 m/s RMS against 0.060 m/s, ideal
sensors), and a closed loop through the steering (controller, plant, steering sensor,
estimator, controller) is then no algebraic loop.

Pure functions, as the other models: ``initial_state(params)``, then ``step(state,
readings, dt, params) -> (state, outputs)`` once per step of ``dt`` [s] with the readings
at the step's end. The estimator turns on with the first step, as the sensors do: its
attitude, speed and lateral force start from that step's readings (a master sets the
inputs at initialisation before the sensors have read anything). The C FMU
(``fmus/estimator``, ``estimator_core.c``) is a line-by-line port, checked against
``tests/data/estimator_vectors.json``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields, replace

from .ranges import Range, range_problems

#: The readings the estimator takes, in order (the sensor FMU's outputs of those names).
INPUTS = (
    "gyro_x",
    "gyro_y",
    "gyro_z",
    "accel_x",
    "accel_y",
    "accel_z",
    "wheel_speed_FL",
    "wheel_speed_FR",
    "wheel_speed_RL",
    "wheel_speed_RR",
    "gnss_speed",
    "steering_angle",
)
#: Each input's unit (FMI's spelling).
INPUT_UNITS = (*("rad/s",) * 3, *("m/s2",) * 3, *("rad/s",) * 4, "m/s", "rad")
#: What it writes, in order.
OUTPUTS = (
    "speed",
    "yaw_rate",
    "bank_angle",
    "roll",
    "pitch",
    "gyro_bias_x",
    "gyro_bias_y",
    "gyro_bias_z",
    "stationary",
)
OUTPUT_UNITS = ("m/s", "rad/s", "rad", "rad", "rad", "rad/s", "rad/s", "rad/s", "1")
#: the drives: 2 (the rear wheels driven: the plant's 2WD) or 4 (all four)
DRIVES = (2, 4)


@dataclass(frozen=True)
class EstimatorParams:
    """What the estimator knows of the vehicle and how it filters. SI units.

    Attributes:
        wheel_radius_front, wheel_radius_rear: the wheels' rolling radius [m].
        wheelbase: L, from the rear axle to the front [m].
        drive: 2 (rear wheels driven) or 4 (all four).
        roll_gradient: K, the chassis' roll against the ground per unit of lateral
            specific force [rad/(m/s2)] (the vehicle's: ``ROLL_MODELS``).
        roll_frequency, roll_damping: the body's roll mode against the ground [Hz], [1].
        gnss_weight: the GNSS speed's share of the pickups' speed [1].
        tau_speed: the speed's pull toward the pickups' speed, against the integrated
            forward acceleration [s] (0: the pickups' speed as it is).
        tau_wheel: the pickups' speed's low-pass, whose derivative is the rear axle's
            dv/dt in the attitude's correction [s] (0: none).
        tau_roll: the attitude's pull toward the accelerometer [s].
        accel_gate: no pull where the corrected specific force's norm is further than this
            from ``gravity`` [m/s2].
        still_time: at rest after this long still [s].
        still_wheel, still_gyro, still_accel: the bounds of still (each pickup [rad/s],
            each gyro axis less its bias [rad/s], the specific force against its mean over
            the still period [m/s2]).
        tau_bias: the bias' running mean weighs each step at least dt / tau_bias [s].
        gravity: g [m/s2].
        imu_x, imu_y, imu_z: the IMU's mount from the rear-axle centre, chassis axes [m]
            (the plant's parameters of those names: its lever arm).
    """

    wheel_radius_front: float = 0.33
    wheel_radius_rear: float = 0.33
    wheelbase: float = 1.25
    drive: int = 2
    roll_gradient: float = 0.0084
    roll_frequency: float = 3.0
    roll_damping: float = 0.41
    gnss_weight: float = 0.0
    tau_speed: float = 0.3
    tau_wheel: float = 0.1
    tau_roll: float = 0.5
    accel_gate: float = 2.0
    still_time: float = 0.2
    still_wheel: float = 0.5
    still_gyro: float = 0.05
    still_accel: float = 0.2
    tau_bias: float = 10.0
    gravity: float = 9.81
    imu_x: float = 0.45
    imu_y: float = 0.0
    imu_z: float = 0.30

    def problems(self) -> list[str]:
        """Every invalid value, naming the parameter: each range (:data:`RANGES`) and the
        rule a range cannot say (``drive`` is 2 or 4)."""
        out = range_problems(self, RANGES)
        if not out and self.drive not in DRIVES:
            out.append(f"drive = {self.drive!r}: must be 2 (rear wheels driven) or 4 (all four)")
        return out


#: The valid range of every parameter (``controllers/ranges.py``; ``fmus/estimator/build.py``
#: reads them). One rule is not a range: drive is 2 or 4 (:meth:`EstimatorParams.problems`).
RANGES: dict[str, Range] = {
    "wheel_radius_front": Range(0.15, 0.6, "m"),  # the plant's own range
    "wheel_radius_rear": Range(0.15, 0.6, "m"),
    "wheelbase": Range(0.5, 3.0, "m"),
    "drive": Range(2, 4, integer=True),
    # 0: the suspension's roll ignored; 0.1 rad per m/s2 is a body that rolls 60 deg at 1 g
    "roll_gradient": Range(0.0, 0.1, "rad.s2/m"),
    # from a body that takes 10 s to roll to one that follows at once
    "roll_frequency": Range(0.1, 20.0, "Hz"),
    "roll_damping": Range(0.01, 5.0),
    "gnss_weight": Range(0.0, 1.0),
    "tau_speed": Range(0.0, 10.0, "s"),
    "tau_wheel": Range(0.0, 10.0, "s"),
    # a pull of at least a millisecond: the attitude is then the accelerometer's alone
    "tau_roll": Range(1e-3, 1e3, "s"),
    "accel_gate": Range(0.0, 100.0, "m/s2"),
    "still_time": Range(0.0, 100.0, "s"),
    "still_wheel": Range(0.0, 100.0, "rad/s"),
    "still_gyro": Range(0.0, 10.0, "rad/s"),
    "still_accel": Range(0.0, 10.0, "m/s2"),
    "tau_bias": Range(1e-3, 1e6, "s"),
    "gravity": Range(1.0, 20.0, "m/s2"),
    # the plant's own ranges
    "imu_x": Range(-1.0, 3.0, "m"),
    "imu_y": Range(-1.0, 1.0, "m"),
    "imu_z": Range(-0.5, 2.0, "m"),
}
PARAMETERS = tuple(f.name for f in fields(EstimatorParams))
assert tuple(RANGES) == PARAMETERS, "every parameter has its range, in the same order"


@dataclass(frozen=True)
class RollModel:
    """A vehicle's roll against the ground: K [rad/(m/s2)], the mode's frequency [Hz] and
    damping [1] (the estimator's ``roll_gradient``, ``roll_frequency``, ``roll_damping``)."""

    gradient: float
    frequency: float
    damping: float

    def values(self) -> dict[str, float]:
        return {
            "roll_gradient": self.gradient,
            "roll_frequency": self.frequency,
            "roll_damping": self.damping,
        }


#: The four vehicles' roll models, measured on the plant and keyed as the WSM's learnt files
#: (``fmus/wsm/vehicles/<morphology>_<pilot|nopilot>.json``). K: the chassis' roll against
#: the ground over accel_y at the IMU, at rest on a 0.1 rad bank and in a steady 6 m/s
#: turn, their mean (they agree within 5 %; ``tests/test_estimator.py`` measures them
#: again). The mode: fitted to the plant's roll against accel_y on Fig. 6's inputs (ideal
#: sensors, 8 s to 0.3 s before |LLT| 0.9; docs/sensors.md).
ROLL_MODELS: dict[str, RollModel] = {
    "ISM_nopilot": RollModel(0.0084, 3.03, 0.41),
    "ISM_pilot": RollModel(0.0122, 2.29, 0.29),
    "SISM_nopilot": RollModel(0.0034, 4.35, 0.28),
    "SISM_pilot": RollModel(0.0050, 3.51, 0.28),
}


def with_values(p: EstimatorParams, **values: float | int) -> EstimatorParams:
    """``p`` with some parameters replaced by name. Raises KeyError for an unknown name."""
    unknown = set(values) - set(PARAMETERS)
    if unknown:
        raise KeyError(f"no estimator parameter {', '.join(sorted(unknown))}")
    return replace(p, **values)


# ------------------------------------------------------------------ state


@dataclass(frozen=True)
class EstimatorState:
    """The estimator between steps.

    Attributes:
        started: the first step has turned it on.
        n_still: the steps it has been still on end; mean, accel: the gyro's and the
            accelerometer's means over them [rad/s], [m/s2].
        bias: the gyro's bias [rad/s]. up: the up vector in chassis axes (unit).
        wheel: the pickups' speed low-passed [m/s]. speed: the estimated speed [m/s].
        suspension, suspension_rate: the suspension's roll against the ground [rad] and
            its rate [rad/s].
        rate: the last bias-corrected gyro [rad/s] (its difference is the angular acceleration).
        outputs: the last outputs (:data:`OUTPUTS` order).
    """

    started: bool
    n_still: int
    mean: tuple[float, float, float]
    accel: tuple[float, float, float]
    bias: tuple[float, float, float]
    up: tuple[float, float, float]
    wheel: float
    speed: float
    suspension: float
    suspension_rate: float
    rate: tuple[float, float, float]
    outputs: tuple[float, ...]


def initial_state(params: EstimatorParams) -> EstimatorState:
    """The estimator before its first step: level, at rest, no bias known; its outputs 0.
    Raises ValueError naming each invalid parameter (:meth:`EstimatorParams.problems`)."""
    problems = params.problems()
    if problems:
        raise ValueError("; ".join(problems))
    zero = (0.0, 0.0, 0.0)
    return EstimatorState(
        False, 0, zero, zero, zero, (0.0, 0.0, 1.0), 0.0, 0.0, 0.0, 0.0, zero, (0.0,) * len(OUTPUTS)
    )


def _norm3(x: float, y: float, z: float) -> float:
    return math.sqrt(x * x + y * y + z * z)


def wheel_speed(readings: Sequence[float], yaw_rate: float, p: EstimatorParams) -> float:
    """The rear-axle centre's forward speed the pickups give [m/s] (C: ``wheel_speed``):
    the front axle's mean, carried to the rear axle on a rigid body turning at
    ``yaw_rate`` [rad/s] (sqrt(v^2 - (L r)^2), its sign kept), the rear axle's mean; 2WD
    takes the front, 4WD the smaller in magnitude."""
    front = p.wheel_radius_front * (0.5 * (readings[6] + readings[7]))
    across = p.wheelbase * yaw_rate
    carried = math.sqrt(max(front * front - across * across, 0.0))
    front = carried if front >= 0.0 else -carried
    if p.drive == 2:
        return front
    rear = p.wheel_radius_rear * (0.5 * (readings[8] + readings[9]))
    return front if abs(front) <= abs(rear) else rear


def _raw_speed(readings: Sequence[float], yaw_rate: float, p: EstimatorParams) -> float:
    w = p.gnss_weight
    return (1.0 - w) * wheel_speed(readings, yaw_rate, p) + w * readings[10]


def _rotate(u: tuple[float, float, float], wx: float, wy: float, wz: float, dt: float):
    """``u`` (a world-fixed vector in chassis axes) after the chassis turned at the rate
    (wx, wy, wz) [rad/s] for ``dt`` [s]: Rodrigues' rotation by -|w| dt about w."""
    rate = _norm3(wx, wy, wz)
    angle = rate * dt
    if angle <= 0.0:
        return u
    kx, ky, kz = wx / rate, wy / rate, wz / rate
    c, s = math.cos(angle), -math.sin(angle)
    dot = kx * u[0] + ky * u[1] + kz * u[2]
    cx, cy, cz = ky * u[2] - kz * u[1], kz * u[0] - kx * u[2], kx * u[1] - ky * u[0]
    d = dot * (1.0 - c)
    return (u[0] * c + cx * s + kx * d, u[1] * c + cy * s + ky * d, u[2] * c + cz * s + kz * d)


def _lever_arm(w: Sequence[float], w_prev: Sequence[float], dt: float, p: EstimatorParams):
    """The IMU's acceleration against the rear-axle centre's, in chassis axes [m/s2] (C:
    ``lever_arm``): dw/dt x r + w x (w x r), r = (imu_x, imu_y, imu_z) the mount, dw/dt the
    gyro's difference over the step."""
    rx, ry, rz = p.imu_x, p.imu_y, p.imu_z
    dx, dy, dz = (w[0] - w_prev[0]) / dt, (w[1] - w_prev[1]) / dt, (w[2] - w_prev[2]) / dt
    cx, cy, cz = w[1] * rz - w[2] * ry, w[2] * rx - w[0] * rz, w[0] * ry - w[1] * rx  # w x r
    lx = (dy * rz - dz * ry) + (w[1] * cz - w[2] * cy)
    ly = (dz * rx - dx * rz) + (w[2] * cx - w[0] * cz)
    lz = (dx * ry - dy * rx) + (w[0] * cy - w[1] * cx)
    return lx, ly, lz


def _suspension(s: float, rate: float, accel_y: float, dt: float, p: EstimatorParams) -> tuple[float, float]:
    """The suspension's roll against the ground [rad] and its rate [rad/s] after ``dt``
    (C: ``suspension``): s'' = w^2 (K accel_y - s) - 2 zeta w s', semi-implicit Euler in
    ``n`` equal substeps of w dt / n <= 0.2 (stable to w dt / n = 2)."""
    w = 2.0 * math.pi * p.roll_frequency
    n = max(1, math.ceil(w * dt / 0.2))
    h = dt / n
    target = p.roll_gradient * accel_y
    for _ in range(n):
        rate = rate + h * (w * w * (target - s) - 2.0 * p.roll_damping * w * rate)
        s = s + h * rate
    return s, rate


def _outputs(state: EstimatorState, yaw_rate: float, p: EstimatorParams, stationary: bool):
    ux, uy, uz = state.up
    roll = math.atan2(uy, uz)
    pitch = math.atan2(-ux, math.sqrt(uy * uy + uz * uz))
    bank = roll - state.suspension
    b = state.bias
    return (state.speed, yaw_rate, bank, roll, pitch, b[0], b[1], b[2], 1.0 if stationary else 0.0)


def _still(
    readings: Sequence[float], bias: Sequence[float], accel: Sequence[float], n_still: int, p: EstimatorParams
) -> bool:
    """Whether these readings are those of a vehicle at rest (C: ``still``): every pickup
    and every gyro axis less its bias within its bound, and, after the first still step, the
    specific force within ``still_accel`` of its mean ``accel`` over the still period (a
    vehicle pulling away changes it within a tenth of a second, even before its pickups
    count an edge; its norm against g would not do: an accelerometer's turn-on bias is of
    the order of the bound)."""
    for i in range(6, 10):
        if not abs(readings[i]) <= p.still_wheel:
            return False
    if not all(abs(readings[i] - bias[i]) <= p.still_gyro for i in range(3)):
        return False
    if n_still == 0:
        return True
    dx, dy, dz = readings[3] - accel[0], readings[4] - accel[1], readings[5] - accel[2]
    return _norm3(dx, dy, dz) <= p.still_accel


def _turn_on(readings: Sequence[float], dt: float, p: EstimatorParams) -> EstimatorState:
    """The estimator turned on with the first step's readings (C: ``turn_on``): up along
    the specific force (level if it reads nothing), the speed as read, the suspension's
    roll at K accel_y, no bias known; still for one step if the readings are."""
    fx, fy, fz = readings[3], readings[4], readings[5]
    n = _norm3(fx, fy, fz)
    up = (fx / n, fy / n, fz / n) if n > 0.5 * p.gravity else (0.0, 0.0, 1.0)
    zero = (0.0, 0.0, 0.0)
    still = _still(readings, zero, zero, 0, p)
    mean = (readings[0], readings[1], readings[2]) if still else zero
    accel = (fx, fy, fz) if still else zero
    stationary = still and dt >= p.still_time
    bias = mean if stationary else zero
    rate = (readings[0] - bias[0], readings[1] - bias[1], readings[2] - bias[2])
    raw = _raw_speed(readings, rate[2], p)
    suspension = p.roll_gradient * fy  # at rest, or in a steady state
    state = EstimatorState(
        True, 1 if still else 0, mean, accel, bias, up, raw, raw, suspension, 0.0, rate, ()
    )
    return replace(state, outputs=_outputs(state, readings[2] - state.bias[2], p, stationary))


def step(
    state: EstimatorState, readings: Sequence[float], dt: float, params: EstimatorParams
) -> tuple[EstimatorState, tuple[float, ...]]:
    """One step of ``dt`` [s] with the readings at its end (:data:`INPUTS` order, SI
    units): the outputs at the step's end (:data:`OUTPUTS` order). The first step turns
    the estimator on with its readings."""
    p = params
    if not state.started:
        new = _turn_on(readings, dt, p)
        return new, new.outputs
    # at rest: the gyro's mean over the still period is its bias
    n_still, mean, accel, bias = state.n_still, state.mean, state.accel, state.bias
    if _still(readings, bias, accel, n_still, p):
        n_still = n_still + 1
        gain = max(1.0 / n_still, dt / p.tau_bias)
        mean = tuple(mean[i] + gain * (readings[i] - mean[i]) for i in range(3))
        accel = tuple(accel[i] + gain * (readings[3 + i] - accel[i]) for i in range(3))
    else:
        n_still = 0
    stationary = n_still > 0 and n_still * dt >= p.still_time
    if stationary:
        bias = mean
    wx, wy, wz = readings[0] - bias[0], readings[1] - bias[1], readings[2] - bias[2]
    # the pickups' speed, low-passed, and its rate of change (the low-pass' own derivative)
    raw = _raw_speed(readings, wz, p)
    wheel_dot = (raw - state.wheel) / (p.tau_wheel + dt)
    wheel = state.wheel + dt * wheel_dot
    lx, ly, lz = (0.0, 0.0, 0.0) if stationary else _lever_arm((wx, wy, wz), state.rate, dt, p)
    # the attitude: turned by the gyro, pulled toward the specific force less the IMU's own
    # acceleration, the rear axle's (a point moving at (v, 0, 0) in the turning chassis:
    # dv/dt + w x v) and the lever arm's; none at rest
    u = _rotate(state.up, wx, wy, wz, dt)
    v = state.speed
    ax, ay, az = (0.0, 0.0, 0.0) if stationary else (wheel_dot + lx, v * wz + ly, -v * wy + lz)
    mx, my, mz = readings[3] - ax, readings[4] - ay, readings[5] - az
    n = _norm3(mx, my, mz)
    if n > 0.0 and abs(n - p.gravity) <= p.accel_gate:
        a = dt / (p.tau_roll + dt)
        u = (u[0] + a * (mx / n - u[0]), u[1] + a * (my / n - u[1]), u[2] + a * (mz / n - u[2]))
    nu = _norm3(u[0], u[1], u[2])
    u = (u[0] / nu, u[1] / nu, u[2] / nu)
    # the speed: the rear axle's forward acceleration (accel_x less gravity and the lever
    # arm) integrated, pulled toward the pickups' speed
    forward = 0.0 if stationary else readings[3] - p.gravity * u[0] - lx
    predicted = v + dt * forward
    speed = predicted + dt / (p.tau_speed + dt) * (raw - predicted)
    suspension, suspension_rate = _suspension(state.suspension, state.suspension_rate, readings[4], dt, p)
    new = EstimatorState(
        True, n_still, mean, accel, bias, u, wheel, speed, suspension, suspension_rate, (wx, wy, wz), ()
    )
    out = _outputs(new, wz, p, stationary)
    return replace(new, outputs=out), out
