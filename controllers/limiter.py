"""The corrective controller: a speed limiter from the predicted steady-state LLT.

The paper stops at the alarm; its future work is a stabilising law acting on the speed
(and possibly the steering). The group's later work limits the speed, as here:

1. Predict the rider's steering H ahead as the indicator does (eq. 11, bounded):
   δ_H = δ + min(H, age)·δ̇, the change at most |δ| (``indicator._steering_ahead``), with
   δ̇ from the same dirty-derivative filter as the indicator's, applied to the rider's
   steering (the rider's intention, not the corrected command).
2. With the ground class the indicator selected, find by bisection the largest speed
   v_max whose steady-state LLT at δ_H equals the limit (default 0.8): ``max_safe_speed``.
   The ground may lie between two classes, so the grip is assumed ``class_margin``
   classes off, whichever way is worse. v_max and the steering limit use the class that
   many places higher in grip: more grip, more LLT. The deceleration limit uses the one
   that many places lower: less grip, less budget.
3. While v_max is below the rider's reference, a first-order PFC reference trajectory
   v_ref ← v_max + λ (v_ref − v_max), λ = exp(−3 Ts / T_close), leads from the speed
   measured when the intervention began to v_max (95 % of the way in the closing time
   T_close), and the command is v_cmd = min(v_rider, v_ref). Otherwise the rider's
   reference passes through and the trajectory is released.
   The trajectory falls at most at ``decel_fraction`` of the selected class's
   friction-limited acceleration 2 C S / m_yaw (C, S at zero load transfer). Slowing
   down on the driven axle in a turn uses that axle's friction: a rear-driven vehicle
   that decelerates harder loses the rear's lateral grip and spins, and a spin rolls it.
   The default 0.25 is the rear axle's share for this vehicle. Its static share is
   a/L ≈ 0.56, and the deceleration moves load forward (÷ 1.4 at μ = 0.7). Half the
   rear's friction is left for cornering (× 0.87), with a margin of 0.75.
   While the vehicle oversteers (the gyro's yaw rate beyond ``oversteer_ratio`` times
   the kinematic one: ``oversteering``), the trajectory falls no lower than the measured
   speed, as an ESC's engine drag torque control does.
4. Optionally brake when the measured speed exceeds v_cmd by more than
   ``brake_margin``, proportionally (``brake_gain``), up to full braking. It is off by
   default: braking in the turn, on top of the PI driver's engine braking, lifted the
   wheels of this plant (as the group's field device did, the limiter acts on the
   throttle only).

On natural ground (the indicator's, ``indicator.ground_filter``), v_max and the steering
limit are computed on the ground's steady bank, the bank input's low-pass, and the
ground's roll excitation takes its allowance (``indicator.allowance``) off the limit that
v_max is found for: the limiter keeps the predicted steady LLT plus what the ground can
add at the limit, as the indicator alarms when they pass its threshold.

5. Steering correction (bounded): while the vehicle is still faster than v_max (speed
   cannot drop at once), the steering is limited to the largest angle whose steady LLT
   at the measured speed is ``steer_margin`` below the limit, changing the rider's steering
   by at most ``max_steering_correction`` [rad] (0 turns it off). The correction is
   applied at most at APPLY_RATE (an actuator's rate) and released at most at
   RELEASE_RATE: a quick release is itself a steering step.

Pure functions: ``initial_state(p)``, then ``step(state, inputs, dt, p) -> (state,
outputs)`` once per sample. The C FMU (``fmus/controller``) implements the same step on
the same core as the WSM FMU (``fmus/wsm/wsm_core.c``), checked on shared vectors.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from . import wsm
from .indicator import (
    EXCITATION_GAIN,
    MAX_CLASSES,
    RATE_HOLD,
    GroundClass,
    GroundFilter,
    IndicatorParams,
    RateAge,
    _filter,
    _rate_age,
    _steering_ahead,
    allowance,
    class_steady_state,
    ground_filter,
)
from .indicator import RANGES as INDICATOR_RANGES
from .ranges import Range, range_problems


@dataclass(frozen=True)
class LimiterParams:
    """Parameters of the speed limiter.

    Attributes:
        indicator: the vehicle and ground-class table (shared with the WSM).
        llt_limit: the steady-state LLT the admissible speed is computed for [1].
        horizon: steering prediction horizon H [s]; the rider's steering rate is
            extrapolated over min(H, the time it has kept its sign), as the indicator's.
        tau_derivative: time constant of the steering-rate filter [s].
        rate_floor: a filtered steering rate below this [rad/s] has no sign: it ends the
            age of the rate (the extrapolation) ...
        rate_hold: ... once it has lasted longer than this [s], as the indicator's.
        closing_time: PFC closing time T_close of the reference trajectory [s].
        v_search_max: the highest speed the bisection considers [m/s].
        brake_margin: overspeed tolerated before braking [m/s].
        brake_gain: brake command per m/s of overspeed beyond the margin [s/m].
        min_speed: v_max is never below this [m/s]: the vehicle may always crawl.
        max_steering_correction: the largest change of the rider's steering [rad]; 0: off.
        decel_fraction: the reference trajectory falls at most at this fraction of a
            class's friction-limited acceleration 2 C S / m_yaw [1]; 0: no limit.
        steer_margin: the steering limit aims this much below llt_limit [1]: it acts on a
            fast transient (a steering step), where the plant's roll overshoots its
            steady state.
        oversteer_ratio: the vehicle oversteers when the gyro's yaw rate exceeds this
            times the kinematic one (plus OVERSTEER_MARGIN); the reference trajectory
            then falls no lower than the measured speed [1]; 0: off.
        class_margin: the grip may be this many classes off the selected one, whichever
            way is worse: v_max and the steering limit come from the class that many
            places higher in grip, the deceleration limit from the one that many lower.
        tau_bank, tau_excitation, tau_rough: the time constants [s] of the bank input's
            filters on natural ground, as the indicator's (``indicator.ground_filter``).
        excitation_gain: the allowance per rad of the ground's roll excitation RMS taken
            off llt_limit for v_max [1/rad], as the indicator's; 0: none.
    """

    indicator: IndicatorParams
    llt_limit: float = 0.8
    horizon: float = 2.0
    tau_derivative: float = 0.3
    rate_floor: float = 0.0035
    rate_hold: float = RATE_HOLD
    closing_time: float = 1.0
    v_search_max: float = 15.0
    brake_margin: float = 0.3
    brake_gain: float = 0.0
    min_speed: float = 1.0
    max_steering_correction: float = 0.2
    decel_fraction: float = 0.25
    oversteer_ratio: float = 1.3
    steer_margin: float = 0.2
    class_margin: int = 1
    tau_bank: float = 0.5
    tau_excitation: float = 0.1
    tau_rough: float = 3.0
    excitation_gain: float = EXCITATION_GAIN

    def problems(self) -> list[str]:
        """Every invalid value, naming the parameter and what would be valid: each
        setting's range (:data:`RANGES`) and the rules between settings."""
        out = self.indicator.problems() + range_problems(self, RANGES)
        if not self.steer_margin < self.llt_limit:
            out.append(
                f"steer_margin = {self.steer_margin!r}: must be in [0, llt_limit) "
                f"(llt_limit = {self.llt_limit!r})"
            )
        if not self.v_search_max > self.min_speed:
            out.append(
                f"v_search_max = {self.v_search_max!r}, min_speed = {self.min_speed!r}: "
                "need v_search_max > min_speed > 0"
            )
        return out


#: The valid range of each limiter setting (``controllers/ranges.py``; the controller
#: FMU's table reads these, ``fmus/controller/build.py``). Two rules between settings
#: are not ranges: steer_margin < llt_limit and v_search_max > min_speed
#: (:meth:`LimiterParams.problems`); each range's top leaves room for them.
RANGES: dict[str, Range] = {
    # |LLT| 1 is a wheel off the ground: the admissible speed aims below it
    "llt_limit": Range(1e-3, 0.999),
    "horizon": Range(0.0, 60.0, "s"),
    # below 0.1 ms the filter does nothing, and its rate (x - y_f)/tau overflows
    "tau_derivative": Range(1e-4, 100.0, "s"),
    "rate_floor": Range(0.0, 10.0, "rad/s"),
    "rate_hold": Range(0.0, 100.0, "s"),
    # lambda = exp(-3 Ts / T_close): at least 1 ms
    "closing_time": Range(1e-3, 100.0, "s"),
    # bounds the speed scan (1e12 m/s ran for minutes)
    "v_search_max": Range(0.1, 100.0, "m/s"),
    "brake_margin": Range(0.0, 100.0, "m/s"),
    "brake_gain": Range(0.0, 100.0, "s/m"),
    # the vehicle may always crawl: above 1 mm/s, and below v_search_max's top
    "min_speed": Range(1e-3, 50.0, "m/s"),
    "max_steering_correction": Range(0.0, 1.0, "rad"),
    "decel_fraction": Range(0.0, 10.0),
    "oversteer_ratio": Range(0.0, 100.0),
    # below llt_limit's top (0.999)
    "steer_margin": Range(0.0, 0.99),
    # a class index offset: at most the table's size (INT_MAX overflowed it)
    "class_margin": Range(0, MAX_CLASSES, integer=True),
    # the ground's filters: the indicator's ranges
    **{n: INDICATOR_RANGES[n] for n in ("tau_bank", "tau_excitation", "tau_rough", "excitation_gain")},
}


@dataclass(frozen=True)
class LimiterInputs:
    """One sample's inputs: the rider's commands and what the vehicle and the WSM report."""

    v_rider: float  #: rider's reference speed [m/s]
    delta_rider: float  #: rider's steering [rad]
    v_measured: float  #: measured speed at the rear axle [m/s]
    selected_class: int  #: the WSM's ground class
    bank_angle: float = 0.0  #: the ground's bank angle [rad], > 0 raises the left side
    yaw_rate_measured: float = 0.0  #: the gyro's yaw rate [rad/s]


@dataclass(frozen=True)
class LimiterState:
    v_ref: float  #: the PFC reference trajectory [m/s]
    delta_filtered: float  #: low-pass of the rider's steering [rad]
    active: bool  #: the reference trajectory is engaged (v_max below the rider's speed)
    correction: float  #: the steering correction applied [rad] (reduction of |δ|)
    started: bool
    delta_cmd: float = 0.0  #: the steering last commanded [rad]
    delta_dot: float = 0.0  #: the last filtered rate of the rider's steering [rad/s]
    rate_age: float = 0.0  #: how long that rate has kept its sign [s]
    rate_sign: float = 0.0  #: the sign of its last value above the floor (0: none yet)
    rate_quiet: float = 0.0  #: how long it has been at or below the floor [s]
    ground: GroundFilter = field(default_factory=GroundFilter)  #: (``indicator.ground_filter``)


@dataclass(frozen=True)
class LimiterOutputs:
    v_cmd: float  #: commanded speed [m/s]
    brake: float  #: brake command in [0, 1]
    delta_cmd: float  #: commanded steering [rad] (the rider's)
    v_max: float  #: admissible speed at the predicted steering [m/s]
    #: the command differs from the rider's: a lower speed (by any amount), a brake
    #: command, or another steering angle (when it does not, v_cmd equals v_rider exactly)
    intervening: bool


SCAN = 0.5  #: speed step [m/s] of the scan for the first inadmissible speed


def max_safe_speed(
    delta: float,
    p: wsm.WsmParams,
    cls: GroundClass,
    llt_limit: float,
    v_lo: float,
    v_hi: float,
    iterations: int = 30,
    bank: float = 0.0,
) -> float:
    """The largest v in [v_lo, v_hi] below which the steady |LLT| at δ on ground ``cls``
    banked by ``bank`` [rad] (vehicle ``p``; ``indicator.class_steady_state``) stays <=
    llt_limit.

    A scan upward in steps of SCAN finds the first inadmissible speed, then bisection
    refines it: the steady LLT need not be monotonic in v (a saturated yaw frame has
    other equilibria at high speed), and the first crossing is the one that matters.
    Returns v_hi if no speed up to v_hi is inadmissible, v_lo if even v_lo is not.
    """
    if abs(class_steady_state(p, cls, v_lo, delta, bank=bank).LLT) > llt_limit:
        return v_lo
    lo, hi, v = v_lo, None, v_lo
    while v < v_hi:
        v = min(v + SCAN, v_hi)
        if abs(class_steady_state(p, cls, v, delta, bank=bank).LLT) > llt_limit:
            hi = v
            break
        lo = v
    if hi is None:
        return v_hi
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        if abs(class_steady_state(p, cls, mid, delta, bank=bank).LLT) <= llt_limit:
            lo = mid
        else:
            hi = mid
    return lo


def max_safe_steering(
    v: float,
    p: wsm.WsmParams,
    cls: GroundClass,
    llt_limit: float,
    delta_hi: float = 0.6,
    iterations: int = 30,
    bank: float = 0.0,
) -> float:
    """The largest |δ| in [0, delta_hi] whose steady |LLT| at speed v on ground ``cls``
    banked by ``bank`` [rad] stays <= llt_limit."""
    if abs(class_steady_state(p, cls, v, delta_hi, bank=bank).LLT) <= llt_limit:
        return delta_hi
    lo, hi = 0.0, delta_hi
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        if abs(class_steady_state(p, cls, v, mid, bank=bank).LLT) <= llt_limit:
            lo = mid
        else:
            hi = mid
    return lo


#: The steering correction is released at most this fast [rad/s] (2 deg/s).
RELEASE_RATE = math.radians(2.0)
#: The steering correction is applied at most this fast [rad/s]: a steering actuator's rate,
#: and the plant's knuckles would otherwise jump within one step.
APPLY_RATE = 0.5


#: The yaw rate must exceed the kinematic one by this much too [rad/s] (the gyro's noise).
OVERSTEER_MARGIN = 0.05


def oversteering(u: LimiterInputs, delta_cmd: float, vehicle: wsm.WsmParams, p: LimiterParams) -> bool:
    """Whether the gyro's yaw rate exceeds the kinematic one, v tan δ / L at the steering
    last commanded, by ``oversteer_ratio`` and OVERSTEER_MARGIN, turning the same way.

    Slowing down on the driven axle in a turn can use up that axle's grip on a sudden
    low-grip patch: the rear slides, and the yaw rate runs away from the kinematic one.
    Then, as the engine drag torque control of an ESC does, the controller stops asking
    for deceleration, so that the rear wheels grip again.
    """
    if not p.oversteer_ratio > 0:
        return False
    r_kin = u.v_measured * math.tan(delta_cmd) / (vehicle.a + vehicle.b)
    r = u.yaw_rate_measured
    return r * r_kin >= 0 and abs(r) > p.oversteer_ratio * abs(r_kin) + OVERSTEER_MARGIN


def initial_state(p: LimiterParams) -> LimiterState:
    return LimiterState(v_ref=0.0, delta_filtered=0.0, active=False, correction=0.0, started=False)


def step(
    state: LimiterState, u: LimiterInputs, dt: float, p: LimiterParams
) -> tuple[LimiterState, LimiterOutputs]:
    """One sample of dt [s]."""
    n = len(p.indicator.classes)
    k = min(max(int(u.selected_class), 0), n - 1)
    vehicle = p.indicator.vehicle
    cls = p.indicator.classes[max(k - p.class_margin, 0)]  # higher grip: the larger LLT
    slip = p.indicator.classes[min(k + p.class_margin, n - 1)]  # lower grip: the smaller budget
    if state.started:
        df, delta_dot = _filter(state.delta_filtered, u.delta_rider, dt, p.tau_derivative)
    else:
        df, delta_dot = u.delta_rider, 0.0
    last = RateAge(state.rate_age, state.rate_sign, state.rate_quiet)
    rate = _rate_age(state.started, last, state.delta_dot, delta_dot, dt, p.rate_floor, p.rate_hold)
    age = rate.age
    delta_h = _steering_ahead(u.delta_rider, delta_dot, age, p.horizon)
    taus = (p.tau_bank, p.tau_excitation, p.tau_rough)
    ground = ground_filter(state.ground, state.started, u.bank_angle, dt, *taus)
    bank = ground.steady  # the ground's steady bank, as the indicator's
    # a slope is counted where it adds to the turn's LLT, not where it relieves it: the
    # effective (h, k_r) map a slope's lean less surely than a turn's (docs/controller.md)
    adds = bank if bank * delta_h > 0 else 0.0
    # what the ground's roll excitation can add is taken off the limit (the indicator's allowance)
    limit = max(p.llt_limit - allowance(ground.roughness, p.excitation_gain), 0.0)
    v_max = max_safe_speed(delta_h, vehicle, cls, limit, p.min_speed, p.v_search_max, bank=adds)
    active = v_max < u.v_rider
    if active:
        start = state.v_ref if state.active else min(u.v_measured, u.v_rider)
        v_ref = v_max + math.exp(-3.0 * dt / p.closing_time) * (start - v_max)
        if p.decel_fraction > 0:  # within the driven axle's friction budget
            C, S = slip.at(0.0)
            v_ref = max(v_ref, start - p.decel_fraction * 2.0 * C * S / vehicle.m_yaw * dt)
        if oversteering(u, state.delta_cmd, vehicle, p):  # drag torque control
            v_ref = max(v_ref, u.v_measured)
        v_cmd = min(u.v_rider, v_ref)
    else:
        v_ref = v_cmd = u.v_rider
    over = u.v_measured - v_cmd - p.brake_margin
    brake = min(1.0, p.brake_gain * over) if over > 0 else 0.0
    correction = 0.0  # how much |δ| is reduced [rad]
    if p.max_steering_correction > 0 and u.v_measured > v_max:
        # max_safe_steering works on left turns: a right turn on a bank b is the mirror
        # image of a left turn on the bank -b
        mirrored = max(math.copysign(1.0, u.delta_rider) * bank, 0.0)  # where it adds
        limit = max_safe_steering(u.v_measured, vehicle, cls, p.llt_limit - p.steer_margin, bank=mirrored)
        correction = min(max(abs(u.delta_rider) - limit, 0.0), p.max_steering_correction)
    # applied at an actuator's rate, released gently (a quick release is itself a step)
    correction = min(correction, state.correction + APPLY_RATE * dt)
    correction = max(correction, state.correction - RELEASE_RATE * dt)
    correction = min(correction, abs(u.delta_rider))
    delta_cmd = (
        math.copysign(abs(u.delta_rider) - correction, u.delta_rider) if correction > 0 else u.delta_rider
    )
    intervening = v_cmd < u.v_rider or brake > 0.0 or delta_cmd != u.delta_rider
    out = LimiterOutputs(v_cmd, brake, delta_cmd, v_max, intervening)
    new = LimiterState(
        v_ref, df, active, correction, True, delta_cmd, delta_dot, age, rate.sign, rate.quiet, ground
    )
    return new, out
