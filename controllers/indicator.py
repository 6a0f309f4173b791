"""The rollover-risk indicator: ground-class selection and the predictive LLT (paper §4.4–4.5).

A bank of yaw frames runs in parallel, one per ground class (its cornering stiffness C
and slip threshold S); the yaw frame does not depend on roll, and one roll frame, the
vehicle's, is driven by the class selected so far. Each yaw rate is compared with the
gyro's; the class whose yaw rate
fits best is selected, with hysteresis and a minimum dwell time so that noise does not
make the choice chatter. The instantaneous LLT is the selected WSM's. The predicted LLT
is the selected class's *steady-state* LLT at the inputs extrapolated H seconds ahead
(eq. 11), and the alarm is raised when it exceeds the threshold.

The steering is extrapolated at its rate for no longer than that rate has lasted: over
min(H, age), where age is the time the filtered steering rate has kept its sign (above
``rate_floor``; a spell at or below the floor shorter than ``rate_hold`` keeps the sign:
the staircase a quantised steering sensor reads of a slow ramp). A rider's turn-in that
has gone on for 2 s is taken to go on for 2 s more, as eq. 11 does; a slalom's or a lane
change's rate, which reverses within a second, or a brief correction, is not
extrapolated beyond what it has shown. The change is also bounded by the angle the rider
holds, |δ| (a turn is measured from straight ahead: ``_steering_ahead``). The speed is
extrapolated over H, as in eq. 11.

**Natural ground.** The bank input φ_r is what an inclinometer reads of the ground
under the vehicle: on natural ground it carries a bump's or a hollow's short roll
excitation, and the ground's roughness, on top of the slope. A bump is not a steady
bank, and the WSM takes the ground's steady bank as its input (the paper's φ_r): the
WSM and the prediction are driven by the low-pass of the input (``tau_bank``). What is
left, the excitation, is measured (:func:`ground_filter`): the input's second-order
high-pass at the body's roll time (``tau_excitation``), so that neither a steady slope
nor the slow change of a slope entered or a turn on a bank counts, and its mean absolute
value over ``tau_rough``. An obstacle on rough ground cannot be seen coming, but the
roughness says how uneven the ground is: the alarm takes an allowance for the roll
excitation that ground can give, ``excitation_gain`` times the excitation's RMS (its
mean absolute value times sqrt(pi/2), a Gaussian's), on top of the predicted |LLT|.

Derivatives of v and δ come from a first-order "dirty derivative" filter: a low-pass
y_f with time constant τ (backward Euler, y_f += dt/(τ+dt)·(x − y_f)), whose rate
(x − y_f)/τ is the derivative estimate, i.e. s/(τs + 1).

Pure functions of (state, inputs, params), as in ``controllers.wsm``:
``initial_state(params) -> IndicatorState``, then ``step(state, v, delta, yaw_rate, dt,
params) -> (IndicatorState, IndicatorOutputs)`` once per sample. The C FMU
(``fmus/wsm``) implements the same step, checked against ``tests/data/wsm_vectors.json``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from . import wsm
from .errors import ParameterFileError
from .ranges import Range, number_text, range_problems

MAX_LOAD_POINTS = 3  #: network points beyond LLT 0 per class (WSM_MAX_LOAD in wsm_core.h)
MAX_CLASSES = 8  #: ground classes at most (WSM_MAX_CLASSES in wsm_core.h: the C twin's table)

#: How many ground classes a table may have (the FMUs' ``n_classes``).
N_CLASSES = Range(1, MAX_CLASSES, integer=True)
#: The valid range of a ground class's values (``controllers/ranges.py``): its C and S
#: at LLT 0 and at each network point, the vehicle's (``wsm.RANGES``), and the network's
#: size and LLTs. The LLTs must also ascend from the class's own point at LLT 0, which
#: one range cannot say (:meth:`GroundClass.problems`).
CLASS_RANGES: dict[str, Range] = {
    "C": wsm.RANGES["C"],
    "S": wsm.RANGES["S"],
    "n_load": Range(0, MAX_LOAD_POINTS, integer=True),
    "load_llt": Range(0.0, 1.0),
    "load_C": wsm.RANGES["C"],
    "load_S": wsm.RANGES["S"],
}


@dataclass(frozen=True)
class GroundClass:
    """One learnt grip condition of the ground classes network (paper §4.3, Fig. 11).

    The cornering stiffness C [N/rad] and threshold S [rad] depend on the grip (the
    class) and on the load transfer. ``C`` and ``S`` are the class's values at zero load
    transfer; ``network`` holds up to MAX_LOAD_POINTS further points (|LLT|, C, S), with
    |LLT| ascending in (0, 1]. Between points C and S are linear in |LLT|, and beyond the
    last point they are held. An empty network is a class independent of the load.
    The LLT the network is read at is the NSM's (``wsm.nsm_steady_llt``), as in the
    paper's algorithm (Fig. 12): it does not depend on the class.
    """

    name: str
    C: float
    S: float
    network: tuple[tuple[float, float, float], ...] = ()

    def at(self, llt: float) -> tuple[float, float]:
        """(C, S) at the load transfer ``llt`` [1]."""
        x = abs(llt)
        l0, C0, S0 = 0.0, self.C, self.S
        for l1, C1, S1 in self.network:
            if x < l1:
                w = (x - l0) / (l1 - l0)
                return C0 + w * (C1 - C0), S0 + w * (S1 - S0)
            l0, C0, S0 = l1, C1, S1
        return C0, S0

    def problems(self, i: int) -> list[str]:
        """Every invalid value of class ``i``, naming it and what would be valid
        (:data:`CLASS_RANGES`)."""
        here = f"classes[{i}] '{self.name}'"
        out = []
        C_range, S_range = CLASS_RANGES["C"], CLASS_RANGES["S"]
        if not (self.C in C_range and self.S in S_range):
            out.append(
                f"{here}: C and S must be > 0, C in {C_range.text()} and S in {S_range.text()} "
                f"(got {self.C}, {self.S})"
            )
        if len(self.network) not in CLASS_RANGES["n_load"]:
            out.append(
                f"{here}: network has {len(self.network)} points; at most {MAX_LOAD_POINTS} beyond LLT 0"
            )
        llt_range, C_range, S_range = CLASS_RANGES["load_llt"], CLASS_RANGES["load_C"], CLASS_RANGES["load_S"]
        last = llt_range.lo  # the class's own point, at LLT 0
        ascent = f"({number_text(llt_range.lo)}, {number_text(llt_range.hi)}]"
        for j, (llt, C, S) in enumerate(self.network):
            if not (llt in llt_range and llt > last):
                above = f"point {j - 1}'s {last!r}" if j else "the class's own point at LLT 0"
                why = f"each in {llt_range.text()}" if llt not in llt_range else f"this one above {above}"
                out.append(
                    f"{here}: network point {j} at LLT {llt}: the LLTs must ascend in {ascent} ({why})"
                )
            if not (C in C_range and S in S_range):
                out.append(
                    f"{here}: network point {j}: C and S must be > 0, C in {C_range.text()} and S in "
                    f"{S_range.text()} (got {C}, {S})"
                )
            last = llt
        return out


#: The default allowance per rad of the ground's roll excitation RMS [1/rad]
#: (docs/indicator.md, "The indicator on natural ground"): 3 (a Gaussian's peak over a
#: run) times the plant's LLT RMS per rad of the excitation's RMS, 47 /rad, measured on
#: the ISM driven straight at 6 m/s over ISO 8608 class D ground (seed 101, not an
#: evaluation case; the SISM with pilot's is 76 /rad) with the input the standard systems
#: give the WSM, the estimator's bank on ideal sensors (``benchmarks/excitation_gain.py``).
#: On the plant's contact-plane cross slope, the input before the sensors, it was 67 /rad
#: (a gain of 200): the estimated bank, the body's roll less its suspension's, carries
#: 1.4 times the contact plane's excitation on that ground.
EXCITATION_GAIN = 140.0
#: The default ``rate_hold`` [s]: one LSB of the standard steering sensor (0.1°,
#: ``controllers.sensors``) at the default ``rate_floor`` (0.0035 rad/s, 0.2°/s).
RATE_HOLD = 0.5


@dataclass(frozen=True)
class RateAge:
    """The age of the steering rate (:func:`_rate_age`)."""

    age: float = 0.0  #: how long the rate has kept its sign [s]
    sign: float = 0.0  #: the sign of its last value above the floor (0: none)
    quiet: float = 0.0  #: how long it has been at or below the floor [s]


@dataclass(frozen=True)
class IndicatorParams:
    """Parameters of the indicator.

    Attributes:
        vehicle: the WSM's vehicle parameters (its C and S are replaced per class).
        classes: the ground classes, highest grip first (the initial class).
        horizon: prediction horizon H [s] (eq. 11).
        threshold: alarm threshold on |LLT| [1].
        tau_derivative: time constant of the derivative filters of v and δ [s].
        tau_error: time constant of the yaw-rate error filter [s].
        hysteresis: a class replaces the selected one only if its error is below
            (1 − hysteresis) times the selected one's [1] ...
        error_floor: ... and below it by more than this [rad²/s²]: differences within
            the gyro's noise never change the class.
        dwell: minimum time between two class changes [s].
        rate_floor: a filtered steering rate below this [rad/s] has no sign: it ends
            the age of the steering rate (the extrapolation, see the module docstring)...
        rate_hold: ... once it has lasted longer than this [s]; 0: at once. A shorter
            spell keeps the age counting, with the sign the rate had: a quantised
            steering sensor reads a slow ramp as a staircase, whose filtered rate falls
            below the floor between its steps. The default, 0.5 s, is the time a ramp at
            the floor's rate takes to move one LSB of the standard steering sensor (0.1°).
        substeps: the minimum number of RK4 substeps per sample; more are taken where
            the yaw frame needs them to stay stable (``wsm.substeps_for``).
        tau_bank: time constant of the low-pass of the bank input that the WSM and the
            prediction take as the ground's bank φ_r [s]; 0: the input itself.
        tau_excitation: time constant of each of the two first-order high-passes whose
            cascade is the ground's roll excitation [s]: the body's roll time.
        tau_rough: time constant of the mean of the excitation's absolute value [s].
        excitation_gain: the alarm's allowance per rad of the excitation's RMS, added to
            the predicted |LLT| against the threshold [1/rad]; 0: none.
    """

    vehicle: wsm.WsmParams
    classes: tuple[GroundClass, ...]
    horizon: float = 2.0
    threshold: float = 0.8
    tau_derivative: float = 0.3
    tau_error: float = 0.3
    hysteresis: float = 0.3
    error_floor: float = 1e-4
    dwell: float = 0.5
    rate_floor: float = 0.0035
    rate_hold: float = RATE_HOLD
    substeps: int = 5
    tau_bank: float = 0.5
    tau_excitation: float = 0.1
    tau_rough: float = 3.0
    excitation_gain: float = EXCITATION_GAIN

    def problems(self) -> list[str]:
        """Every invalid value, naming the parameter and its valid range (:data:`RANGES`,
        :data:`N_CLASSES`, :data:`CLASS_RANGES`, ``wsm.RANGES``)."""
        out = self.vehicle.problems()
        if not self.classes:
            out.append("classes: the ground-class table is empty; give at least one class")
        elif len(self.classes) not in N_CLASSES:
            out.append(f"classes: {len(self.classes)} ground classes; valid: {N_CLASSES.text()}")
        for i, cls in enumerate(self.classes):
            out += cls.problems(i)
        return out + range_problems(self, RANGES)

    @property
    def has_network(self) -> bool:
        """Whether any class depends on the load (else the NSM's LLT is not needed)."""
        return any(cls.network for cls in self.classes)

    def class_params(self, k: int, llt: float = 0.0) -> wsm.WsmParams:
        """The WSM's parameters with class k's (C, S) at the NSM load transfer ``llt``."""
        C, S = self.classes[k].at(llt)
        return replace(self.vehicle, C=C, S=S)


#: The valid range of each indicator setting (``controllers/ranges.py``; the WSM FMU's
#: table reads these, ``fmus/wsm/build.py``).
RANGES: dict[str, Range] = {
    "horizon": Range(0.0, 60.0, "s"),
    # an alarm threshold of |LLT| 0 would never be off
    "threshold": Range(1e-3, 1.0),
    # below 0.1 ms, far under the 10-20 ms sample, the filter does nothing, and its rate
    # (x - y_f)/tau overflows
    "tau_derivative": Range(1e-4, 100.0, "s"),
    "tau_error": Range(1e-4, 1e3, "s"),
    # a class replaces the selected one below (1 - hysteresis) times its error: at 1 none
    # ever could; 0.99 leaves a margin of 1 %
    "hysteresis": Range(0.0, 0.99),
    "error_floor": Range(0.0, 1e3, "rad2/s2"),
    "dwell": Range(0.0, 1e3, "s"),
    "rate_floor": Range(0.0, 10.0, "rad/s"),
    "rate_hold": Range(0.0, 100.0, "s"),
    # the RK4 loop runs substeps times per sample (2e9 ran for minutes)
    "substeps": Range(1, 1000, integer=True),
    # 0 takes the bank input as it is; 100 s is far beyond any slope's entry
    "tau_bank": Range(0.0, 100.0, "s"),
    # the high-pass divides by it (x - y_f)/tau: at least 0.1 ms, as tau_derivative
    "tau_excitation": Range(1e-4, 100.0, "s"),
    "tau_rough": Range(1e-4, 1e3, "s"),
    # 0: no allowance; 1000 per rad is an allowance of 1 for 1 mrad of excitation
    "excitation_gain": Range(0.0, 1e3, "1/rad"),
}


def class_steady_state(
    vehicle: wsm.WsmParams,
    cls: GroundClass,
    v: float,
    delta: float,
    guess: wsm.SteadyState | None = None,
    bank: float = 0.0,
) -> wsm.SteadyState:
    """The WSM's steady state at (v, δ) on ground ``cls`` banked by ``bank`` [rad], its
    (C, S) read from the network at the NSM's steady LLT at the same inputs."""
    C, S = cls.at(wsm.nsm_steady_llt(v, delta, vehicle, bank) if cls.network else 0.0)
    return wsm.steady_state(v, delta, replace(vehicle, C=C, S=S), guess, bank)


#: sqrt(pi/2): a Gaussian's RMS over its mean absolute value
SQRT_HALF_PI = 1.2533141373155003
#: A sample of the excitation counts for at most this many times the roughness so far:
#: a Gaussian's |x| exceeds 3 times its mean (2.4 sigma) 1.7 % of the time, while a bump
#: on smooth ground is tens of times the ground's own excitation.
ROUGH_CLIP = 3.0
#: [rad] ... and at least this, so that roughness is found from smooth ground within a few
#: tau_rough: ISO 8608 class D gave the ISM 0.0032 rad of mean absolute excitation at
#: 6 m/s (docs/indicator.md), and each class below halves it.
ROUGH_FLOOR = 1e-3


@dataclass(frozen=True)
class GroundFilter:
    """The filters of the bank input on natural ground (:func:`ground_filter`), in rad."""

    steady: float = 0.0  #: the ground's steady bank: the input's low-pass at tau_bank
    fast: float = 0.0  #: the input's low-pass at tau_excitation
    fast2: float = 0.0  #: the low-pass at tau_excitation of the input's high-pass
    roughness: float = 0.0  #: the mean of the excitation's absolute value


@dataclass(frozen=True)
class IndicatorState:
    """Everything the indicator remembers between samples."""

    yaw: tuple[tuple[float, float], ...]  #: yaw-frame state (β, r) per class
    roll: tuple[float, float]  #: roll-frame state (φ, φ̇), driven by the selected class
    steady: wsm.SteadyState | None  #: the last prediction, which warm-starts the next
    error: tuple[float, ...]  #: filtered squared yaw-rate error per class [rad²/s²]
    selected: int
    since_change: float  #: time since the last class change [s]
    v_filtered: float
    delta_filtered: float
    started: bool
    delta_dot: float = 0.0  #: the last filtered steering rate [rad/s]
    rate_age: float = 0.0  #: how long the steering rate has kept its sign [s]
    rate_sign: float = 0.0  #: the sign of its last value above the floor (0: none yet)
    rate_quiet: float = 0.0  #: how long it has been at or below the floor [s]
    ground: GroundFilter = field(default_factory=GroundFilter)  #: the bank input's filters


@dataclass(frozen=True)
class IndicatorOutputs:
    """What the indicator outputs after a sample."""

    llt: float  #: instantaneous LLT of the selected class's WSM [1]
    llt_predicted: float  #: steady-state LLT at the inputs H ahead [1]
    alarm: bool
    selected: int
    C: float  #: cornering stiffness of the selected class at the current load [N/rad]
    yaw_rate: float  #: ψ̇ of the selected WSM [rad/s]
    beta: float  #: β of the selected WSM [rad]
    v_dot: float  #: filtered derivative of v [m/s²]
    delta_dot: float  #: filtered derivative of δ [rad/s]
    bank_steady: float = 0.0  #: the ground's steady bank the WSM takes [rad]
    allowance: float = 0.0  #: the alarm's allowance for the ground's roll excitation [1]


def initial_state(p: IndicatorParams) -> IndicatorState:
    n = len(p.classes)
    return IndicatorState(
        yaw=((0.0, 0.0),) * n,
        roll=(0.0, 0.0),
        steady=None,
        error=(0.0,) * n,
        selected=0,
        since_change=0.0,
        v_filtered=0.0,
        delta_filtered=0.0,
        started=False,
    )


def _filter(prev: float, x: float, dt: float, tau: float) -> tuple[float, float]:
    """(new low-pass value, derivative estimate) of the dirty-derivative filter."""
    if tau <= 0.0:
        return x, (x - prev) / dt if dt > 0 else 0.0
    new = prev + dt / (tau + dt) * (x - prev)
    return new, (x - new) / tau


def _rate_age(
    started: bool, age: RateAge, previous: float, rate: float, dt: float, floor: float, hold: float
) -> RateAge:
    """How long the filtered steering ``rate`` [rad/s] has kept its sign [s] (``age``), from
    the last sample's and its ``previous`` rate: 0 once it turns, or once it has been at or
    below ``floor`` for longer than ``hold`` [s]. Through a shorter spell in which it keeps
    the sign it had above the floor, the age counts on, so that a slow ramp read by a
    quantised sensor, a staircase whose filtered rate falls below the floor between its
    steps, keeps its age; a rate that turns within the spell (a slalom's peak) ends it
    there. With ``hold`` 0 a rate at the floor ends it at once (the rule before). The
    steering is extrapolated over min(H, the age) (the indicator's and the limiter's)."""
    if not started:
        return RateAge()
    if abs(rate) > floor:
        held = age.quiet > 0.0 and rate * age.sign > 0.0 and age.quiet <= hold
        return RateAge(age.age + dt if held or rate * previous > 0.0 else 0.0, math.copysign(1.0, rate), 0.0)
    quiet = age.quiet + dt
    held = quiet <= hold and rate * age.sign > 0.0
    return RateAge(age.age + dt if held else 0.0, age.sign, quiet)


def _steering_ahead(delta: float, rate: float, age: float, horizon: float) -> float:
    """The rider's steering H ahead: δ + min(H, age)·δ̇, the change bounded by |δ|.

    A turn is measured from straight ahead: the rate is extrapolated for no longer than
    it has lasted (``age``, :func:`_rate_age`), and the steering for no more than the
    angle the rider already holds (δ_H between 0 and 2δ). From straight ahead the bound
    is the age's own (δ = rate × age on a ramp from 0). It binds where the steering has
    come through zero: a lane change's or a slalom's reversal, which the rider ends at
    about the angle of the first half, is not taken to go on to twice that.
    """
    change = min(horizon, age) * rate
    bound = abs(delta)
    return delta + max(-bound, min(bound, change))


def ground_filter(
    g: GroundFilter,
    started: bool,
    bank: float,
    dt: float,
    tau_bank: float,
    tau_excitation: float,
    tau_rough: float,
) -> GroundFilter:
    """The filters ``g`` after a sample of the bank input ``bank`` [rad] (the indicator's
    and the limiter's), with time constants [s]; ``started`` False: the first sample.

    The steady bank is the input's low-pass at ``tau_bank``. The excitation is the
    input's second-order high-pass at ``tau_excitation``, two first-order ones in
    cascade: a steady slope, a slope's entry and a turn on a bank (ramps of the input)
    leave none, a bump or rough ground does. The roughness is the low-pass at
    ``tau_rough`` of its absolute value, each sample's clipped at ROUGH_CLIP times the
    roughness so far (at least ROUGH_FLOOR): the ground's lasting unevenness, which one
    bump on smooth ground barely moves. The first sample starts every filter at rest on
    the input.
    """
    if not started:
        return GroundFilter(bank, bank, 0.0, 0.0)
    steady, _ = _filter(g.steady, bank, dt, tau_bank)
    fast, _ = _filter(g.fast, bank, dt, tau_excitation)
    fast2, _ = _filter(g.fast2, bank - fast, dt, tau_excitation)
    clip = ROUGH_CLIP * max(g.roughness, ROUGH_FLOOR)
    excitation = min(abs(bank - fast - fast2), clip)
    roughness, _ = _filter(g.roughness, excitation, dt, tau_rough)
    return GroundFilter(steady, fast, fast2, roughness)


def allowance(roughness: float, gain: float) -> float:
    """The allowance for the ground's roll excitation [1]: ``gain`` [1/rad] times its RMS,
    the mean absolute value ``roughness`` [rad] times sqrt(pi/2) (a Gaussian's)."""
    return gain * SQRT_HALF_PI * roughness


def _select(
    state: IndicatorState, error: tuple[float, ...], dt: float, p: IndicatorParams
) -> tuple[int, float]:
    selected, since = state.selected, state.since_change + dt
    best = min(range(len(error)), key=lambda i: (error[i], i))
    if (
        best != selected
        and since >= p.dwell
        and error[best] < (1.0 - p.hysteresis) * error[selected]
        and error[selected] - error[best] > p.error_floor
    ):
        return best, 0.0
    return selected, since


def step(
    state: IndicatorState,
    v: float,
    delta: float,
    yaw_rate: float,
    dt: float,
    p: IndicatorParams,
    bank: float = 0.0,
) -> tuple[IndicatorState, IndicatorOutputs]:
    """One sample of dt [s]: inputs v [m/s], δ [rad], measured yaw rate [rad/s], and the
    ground's bank angle φ_r [rad] (> 0 raises the left side; on natural ground the WSM
    takes its low-pass, :func:`ground_filter`)."""
    taus = (p.tau_bank, p.tau_excitation, p.tau_rough)
    ground = ground_filter(state.ground, state.started, bank, dt, *taus)
    bank = ground.steady
    if not state.started:
        vf, df = v, delta
        v_dot = delta_dot = 0.0
    else:
        vf, v_dot = _filter(state.v_filtered, v, dt, p.tau_derivative)
        df, delta_dot = _filter(state.delta_filtered, delta, dt, p.tau_derivative)
    u = np.array([v, v_dot, delta, bank])
    load = wsm.nsm_steady_llt(v, delta, p.vehicle, bank) if p.has_network else 0.0
    yaw, errors = [], []
    roll = state.roll
    a_err = dt / (p.tau_error + dt)
    for k in range(len(p.classes)):
        beta, r = state.yaw[k]
        cp = p.class_params(k, load)
        n = wsm.substeps_for(dt, v, cp, p.substeps)
        if k == state.selected:  # the roll frame follows the class selected so far
            x = wsm.rk4_step(0.0, np.array([beta, r, *roll]), u, dt, cp, n)
            beta, r, roll = float(x[0]), float(x[1]), (float(x[2]), float(x[3]))
        else:
            beta, r = wsm.rk4_yaw(beta, r, u, dt, cp, n)
        yaw.append((beta, r))
        errors.append(state.error[k] + a_err * ((r - yaw_rate) ** 2 - state.error[k]))
    error = tuple(errors)
    selected, since = _select(state, error, dt, p)
    cp = p.class_params(selected, load)
    out = wsm.outputs(0.0, np.array([*yaw[selected], *roll]), u, cp)
    last = RateAge(state.rate_age, state.rate_sign, state.rate_quiet)
    rate = _rate_age(state.started, last, state.delta_dot, delta_dot, dt, p.rate_floor, p.rate_hold)
    age = rate.age
    future = class_steady_state(
        p.vehicle,
        p.classes[selected],
        max(v + p.horizon * v_dot, 0.0),
        _steering_ahead(delta, delta_dot, age, p.horizon),
        state.steady,
        bank,
    )
    new_state = IndicatorState(
        tuple(yaw),
        roll,
        future,
        error,
        selected,
        since,
        vf,
        df,
        True,
        delta_dot,
        age,
        rate.sign,
        rate.quiet,
        ground,
    )
    margin = allowance(ground.roughness, p.excitation_gain)
    outputs = IndicatorOutputs(
        llt=out["LLT"],
        llt_predicted=future.LLT,
        alarm=abs(future.LLT) + margin >= p.threshold or abs(out["LLT"]) >= p.threshold,
        selected=selected,
        C=cp.C,
        yaw_rate=out["yaw_rate"],
        beta=out["beta"],
        v_dot=v_dot,
        delta_dot=delta_dot,
        bank_steady=ground.steady,
        allowance=margin,
    )
    return new_state, outputs


def load_params(path: Path | str) -> IndicatorParams:
    """Read an ``atvsim-wsm-parameters`` file (vehicle, ground classes, indicator settings).

    Raises ParameterFileError naming the file and every problem of its content.
    """
    path = Path(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
        if doc.get("format") != "atvsim-wsm-parameters":
            raise ValueError("'format' is not 'atvsim-wsm-parameters'")
        vehicle = wsm.WsmParams(**doc["vehicle"], C=1.0, S=1.0)
        classes = tuple(
            GroundClass(
                c["name"],
                float(c["C"]),
                float(c["S"]),
                tuple((float(x), float(C), float(S)) for x, C, S in c.get("network", ())),
            )
            for c in doc["classes"]
        )
        params = IndicatorParams(vehicle=vehicle, classes=classes, **doc.get("indicator", {}))
    except (OSError, KeyError, TypeError, ValueError) as err:
        raise ParameterFileError(f"{path}: not a valid WSM parameter file: {err}") from err
    problems = params.problems()
    if problems:
        raise ParameterFileError(f"{path}: invalid parameters: " + "; ".join(problems))
    return params
