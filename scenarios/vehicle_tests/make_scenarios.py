"""Writes the vehicle-test scenarios of this folder from measurements on the current plant.

Usage, from the repository root (about 3 minutes on two cores)::

    .venv/bin/python scenarios/vehicle_tests/make_scenarios.py [--jobs 2]

For each of the four configurations of docs/plant.md (:data:`CONFIGURATIONS`: the bare ISM,
the paper's ISM, the paper's ISM with the pilot, the SISM) it measures with
``plant_exudyn.vehicle_tests``: :func:`~plant_exudyn.vehicle_tests.tilt_table` (Kst, Ktt),
:func:`~plant_exudyn.vehicle_tests.steady_state_circle` (the lift a_y) and
:func:`~plant_exudyn.vehicle_tests.step_steer` at 0.3 g and 0.5 g (the steering amplitudes).
It then writes ``tilt_table_*.toml``, ``steady_circle_*.toml`` and
``step_steer_*_{03g,05g}.toml``, runs each through the master (``atvsim.scenario.run_scenario``,
the plant FMU, as ``atvsim check`` does) and puts what that run measured in its header: the
rollover time on the tilt table, the time at which the circle reaches 0.9 Ktt g (the end of
its lift windows) and its first lift, the step's steady and peak LLT (its LLT bound). Each
goal is an expectation; the header says whether the run meets it, and the script prints
every expectation's outcome on the run it measured. A goal not met is a failing
expectation of ``atvsim check``, and nothing else fails.

A run that rolls over ends there (the plant FMU requests termination), so a window after
it would fail (``atvsim.expectations``). The 0.5 g step steers that roll over therefore check
the step's response (the yaw rate reaching 90 % of a_y / v) instead of its steady state.

``ten_minute_ride.toml`` is not written here (``benchmarks/long_ride.py --write-scenario``).
"""

from __future__ import annotations

import argparse
import math
import multiprocessing
import sys
import textwrap
import tomllib
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from plant_exudyn.assembly import GRAVITY  # noqa: E402
from plant_exudyn.params import PAPER_ARB_RATE, Morphology, QuadBikeParams, default_params  # noqa: E402
from plant_exudyn.vehicle_tests import (  # noqa: E402
    SteadyStateResult,
    StepSteerResult,
    TiltTableResult,
    steady_state_circle,
    step_steer,
    tilt_table,
)

FOLDER = Path(__file__).resolve().parent
MU = 1.5  # the high-grip deck and ground of every test
GOAL_TILT = 0.85  # Ktt / Kst
GOAL_LIFT = 0.9  # first lift a_y / g against Ktt
GOAL_OVERSHOOT = 25.0  # LLT overshoot [%]
TILT_START = 0.30  # rad: the bank the tilt table starts on (tilt_table's default)
TILT_RATE = 0.25  # deg/s
TILT_STOP = 80.0  # s
RADIUS = 15.0  # m: the circle
WHEELBASE = 1.25  # m
AY0 = 0.05 * GRAVITY  # m/s^2: the circle's first speed
AY_RATE = 0.1  # m/s^3: the circle's ramp
CIRCLE_HOLD = (3.0, 6.0)  # s: the first speed is reached, then held to
CIRCLE_STOP = 80.0  # s
STEP_SPEED = 8.0  # m/s
STEP_AT, STEP_RAMP, STEP_HOLD = 14.0, 0.1, 6.0  # s: the steering ramp's start, length, hold
TARGETS = (0.3, 0.5)  # g


@dataclass(frozen=True)
class Configuration:
    """One vehicle of the tests.

    Attributes:
        key: the file names' part (``tilt_table_<key>.toml``).
        title: what the headers and descriptions call it.
        params: the plant's parameters (the ground and mu are the tests').
        vehicle: the scenario's ``[vehicle]`` table (TOML), which must give the plant FMU
            exactly ``params`` (:func:`fmu_params`).
        tilt_cause: the physical cause if the tilt-table goal is not met.
    """

    key: str
    title: str
    params: QuadBikeParams
    vehicle: str
    tilt_cause: str


def _bars(p: QuadBikeParams, rate: float) -> QuadBikeParams:
    return replace(p, suspension=replace(p.suspension, front_arb_rate=rate, rear_arb_rate=rate))


_PAPER = default_params(Morphology.ISM)  # the paper's ISM: both bars
_ISM_BARS = f"""[vehicle]
morphology = "ISM"
pilot = {{pilot}}
front_arb_rate = {PAPER_ARB_RATE}  # the paper's ISM: front and rear bars of 8 kN/m (the default ISM)
rear_arb_rate = {PAPER_ARB_RATE}
"""
CONFIGURATIONS = (
    Configuration(
        "ism_bare",
        "the ISM without anti-roll bars",
        _bars(_PAPER, 0.0),
        """[vehicle]
morphology = "ISM"
pilot = false
front_arb_rate = 0.0  # the paper's ISM without its two bars
rear_arb_rate = 0.0
""",
        "the springs' roll compliance without bars",
    ),
    Configuration(
        "ism_paper",
        "the paper's ISM: front and rear anti-roll bars of 8 kN/m",
        _PAPER,
        _ISM_BARS.format(pilot="false"),
        "",
    ),
    Configuration(
        "ism_pilot",
        "the paper's ISM (both bars) with the pilot",
        replace(_PAPER, pilot=replace(_PAPER.pilot, enabled=True)),
        _ISM_BARS.format(pilot="true"),
        "the pilot's 78 kg high above the roll axis",
    ),
    Configuration(
        "sism",
        "the SISM",
        default_params(Morphology.SISM),
        """[vehicle]
morphology = "SISM"
pilot = false
front_arb_rate = 0.0  # the SISM has no bars (the plant FMU's defaults are the paper ISM's)
rear_arb_rate = 0.0

[vehicle.parameters]  # the SISM's Table 1 wheels (the plant FMU's defaults are the ISM's 0.33 m)
wheel_radius_front = 0.254
wheel_radius_rear = 0.23
""",
        "the rigid rear axle takes the roll moment: the inner rear wheel lifts first",
    ),
)


def fmu_params(scenario: Any) -> QuadBikeParams:
    """The parameters the plant FMU builds for ``scenario`` (an ``atvsim.scenario.Scenario``:
    its start values as ``atvsim.scenario`` sets them)."""
    from atvsim.scenario import _plant_parameters
    from fmus.plant.atvsim_plant import atvsim_plant

    slave = atvsim_plant(instance_name="probe", resources=str(ROOT))
    for name, value in _plant_parameters(scenario).items():
        setattr(slave, name, value)
    return slave.params()


def with_ground(p: QuadBikeParams, mu: float = MU, bank: float = 0.0) -> QuadBikeParams:
    """``p`` on the tests' ground: friction ``mu`` [1], bank ``bank`` [rad]."""
    return replace(p, tire=replace(p.tire, mu=mu), ground=replace(p.ground, bank_angle=bank))


# ------------------------------------------------------------------ runs through the master
@dataclass(frozen=True)
class Run:
    """What a scenario's run through the master recorded (the series the texts need)."""

    data: dict[str, np.ndarray]

    @property
    def time(self) -> np.ndarray:
        return self.data["time"]

    @property
    def rollover_time(self) -> float:
        """First time [s] the plant reports rollover; nan if never."""
        up = self.data["plant.rollover"] > 0.5
        return float(self.time[np.argmax(up)]) if up.any() else math.nan


def run(text: str, name: str) -> Run:
    """Run the scenario ``text`` through the master (no files written)."""
    from atvsim.scenario import parse_scenario, run_scenario

    doc = tomllib.loads(text)
    doc["__source__"] = name
    result = run_scenario(parse_scenario(doc))
    return Run({k: np.asarray(v, dtype=float) for k, v in result.data.items()})


# ------------------------------------------------------------------ texts
GENERATED = (
    "GENERATED by `.venv/bin/python scenarios/vehicle_tests/make_scenarios.py` from measurements on"
    " the plant; do not edit by hand."
)
_WIDTH = 94  # header lines, with the "# "


def _header(*paragraphs: str) -> str:
    """Comment lines: each paragraph wrapped to the header's width (never inside "x / y")."""
    lines = []
    for paragraph in paragraphs:
        lines += textwrap.wrap(paragraph.replace(" / ", "\x01/\x01"), _WIDTH - 2, break_on_hyphens=False)
    return "".join(f"# {line}\n".replace("\x01", " ") for line in lines)


def _status(met: bool) -> str:
    return "goal met" if met else "goal not met"


# ------------------------------------------------------------------ tilt table
def _tilt_goal(kst: float) -> tuple[float, float, float]:
    """(tan, angle [rad], time [s]) of the tilt goal Ktt = 0.85 Kst."""
    tan = GOAL_TILT * kst
    angle = math.atan(tan)
    return tan, angle, (angle - TILT_START) / math.radians(TILT_RATE)


def tilt_body(c: Configuration) -> str:
    return f"""description = "Tilt table: {c.title}"
system = "plant"
stop = {TILT_STOP}

{c.vehicle}
[ground]
mu = {MU}
bank_angle = {TILT_START}

[inputs.tilt]
kind = "ramp"
unit = "deg"
start = 0.0
end = {TILT_STOP}
from = 0.0
to = {TILT_RATE * TILT_STOP}

[outputs]
variables = ["plant.LLT", "plant.roll", "plant.cross_slope", "plant.Fn_*", "plant.rollover"]
interval = 0.1
"""


def tilt_text(c: Configuration, r: TiltTableResult, here: Run) -> str:
    tan, angle, t_goal = _tilt_goal(r.kst)
    met = r.ratio >= GOAL_TILT
    t_roll = here.rollover_time
    here_ratio = math.tan(TILT_START + math.radians(TILT_RATE) * t_roll) / r.kst
    header = _header(
        f"Tilt table (SAE J2180 / ISO 16231-2): {c.title}, parked on a high-grip deck (mu {MU:g}).",
        GENERATED,
        f"The plant starts in static equilibrium on a {TILT_START:.2f} rad bank; the deck then tilts"
        f" at {TILT_RATE} deg/s until both uphill wheels lift (the plant's rollover flag). The goal of"
        f" docs/plant.md is Ktt / Kst >= {GOAL_TILT} with the model's own Kst = {r.kst:.4f}: lift-off"
        f" no earlier than tan(angle) = {tan:.4f}, i.e. {angle:.4f} rad, at t = {t_goal:.1f} s.",
        f"Measured (plant_exudyn.vehicle_tests.tilt_table): Ktt = {r.ktt:.4f}, Ktt / Kst ="
        f" {r.ratio:.3f}, the first wheel lifts at tan {r.first_lift:.3f} ({_status(met)}"
        + ("" if met else f": {c.tilt_cause}")
        + f"). This run: rollover at t = {t_roll:.2f} s, Ktt / Kst = {here_ratio:.3f}.",
    )
    expect = f"""
[[expect]]
kind = "rollover"
start = {math.floor(t_goal * 100.0) / 100.0:.2f}
"""
    return header + tilt_body(c) + expect


# ------------------------------------------------------------------ steady-state circle
def _circle_speed_table() -> tuple[list[float], list[float]]:
    """The speed reference: 0 at t = 0, the speed of 0.05 g from 3 s to 6 s, then
    v = sqrt(R a(t)) with a rising at AY_RATE, in 4 s segments to 78 s."""
    v0 = math.sqrt(RADIUS * AY0)
    times = [0.0, *CIRCLE_HOLD, *np.arange(10.0, CIRCLE_STOP, 4.0).tolist()]
    values = [0.0, v0, v0] + [math.sqrt(RADIUS * (AY0 + AY_RATE * (t - CIRCLE_HOLD[1]))) for t in times[3:]]
    return times, values


def circle_body(c: Configuration) -> str:
    times, values = _circle_speed_table()
    steer = math.degrees(math.atan(WHEELBASE / RADIUS))
    variables = (
        '"plant.LLT", "plant.roll", "plant.lateral_acceleration_cg", "plant.speed", "plant.yaw_rate", '
        '"plant.lifted_*", "plant.rollover"'
    )
    return f"""description = "Steady-state circle (ISO 4138, constant steer): {c.title}"
system = "plant"
stop = {CIRCLE_STOP}

{c.vehicle}
[ground]
mu = {MU}

[inputs.steering]
kind = "constant"
unit = "deg"
value = {steer:.4f}

[inputs.speed]
times = [{", ".join(f"{t:g}" for t in times)}]
values = [{", ".join(f"{v:.4f}" for v in values)}]

[outputs]
variables = [{variables}]
interval = 0.05
"""


@dataclass(frozen=True)
class CircleRun:
    """The constant-steer run's numbers for its header and windows.

    Attributes:
        reach: first time |a_y (CG)| >= 0.9 Ktt g [s]; the programme's if the run ended first.
        reach_from_programme: True if the run ended first (``reach`` is then the time at
            which the speed programme's a(t) reaches the level).
        lift_time: first lift [s]; nan if none.
        lift_wheel: the first lifted wheel, "" if none.
        lift_ay: a_y (CG) / g at the first lift, on a line through its last second [1].
        end: the run's last time [s].
    """

    reach: float
    reach_from_programme: bool
    lift_time: float
    lift_wheel: str
    lift_ay: float
    end: float

    def meets_goal(self, ktt: float) -> bool:
        """No wheel lifted before ``reach``, nor below 0.9 ``ktt`` g."""
        if math.isnan(self.lift_time):
            return True
        return self.lift_time > self.reach and self.lift_ay >= GOAL_LIFT * ktt


def circle_run(here: Run, ktt: float) -> CircleRun:
    t, ay = here.time, np.abs(here.data["plant.lateral_acceleration_cg"])
    level = GOAL_LIFT * ktt * GRAVITY
    above = ay >= level
    reach, from_programme = (float(t[np.argmax(above)]), False) if above.any() else (math.nan, True)
    if from_programme:
        reach = CIRCLE_HOLD[1] + (level - AY0) / AY_RATE
    lifts = {
        w: float(t[np.argmax(here.data[f"plant.lifted_{w}"] > 0.5)])
        for w in ("FL", "FR", "RL", "RR")
        if (here.data[f"plant.lifted_{w}"] > 0.5).any()
    }
    if not lifts:
        return CircleRun(reach, from_programme, math.nan, "", math.nan, float(t[-1]))
    wheel = min(lifts, key=lambda w: lifts[w])
    tail = (t <= lifts[wheel]) & (t > lifts[wheel] - 1.0)
    slope, intercept = np.polyfit(t[tail], ay[tail], 1)
    lift_ay = (intercept + slope * lifts[wheel]) / GRAVITY
    return CircleRun(reach, from_programme, lifts[wheel], wheel, lift_ay, float(t[-1]))


def circle_text(c: Configuration, ktt: float, circle: SteadyStateResult, cr: CircleRun) -> str:
    level = GOAL_LIFT * ktt * GRAVITY
    steer = math.degrees(math.atan(WHEELBASE / RADIUS))
    if cr.reach_from_programme:
        reach = f"which the speed programme reaches at t = {cr.reach:.2f} s (this run ends at {cr.end:.2f} s)"
    else:
        reach = f"which this run reaches at t = {cr.reach:.2f} s"
    if math.isnan(cr.lift_time):
        measured = f"no wheel lifts ({_status(True)})"
    else:
        measured = (
            f"the first wheel, {cr.lift_wheel}, lifts at t = {cr.lift_time:.2f} s, a_y = {cr.lift_ay:.3f} g"
            f" = {cr.lift_ay / ktt:.3f} Ktt ({_status(cr.meets_goal(ktt))})"
        )
    if circle.stopped_by == "lift":
        procedure = (
            f"the first wheel, {circle.lifted_wheel}, lifts at a_y = {circle.lift_ay:.3f} g ="
            f" {circle.lift_ratio(ktt):.3f} Ktt ({_status(circle.meets_lift_goal(ktt, GOAL_LIFT))})"
        )
    else:
        procedure = f"no wheel lifts (stopped by: {circle.stopped_by})"
    header = _header(
        f"Steady-state circular driving (ISO 4138, constant steering-wheel angle): {c.title}, on high"
        f" grip (mu {MU:g}).",
        GENERATED,
        f"The steering is held at the Ackermann angle of a {RADIUS:g} m circle, atan(L / R) = {steer:.4f}"
        f" deg, and the speed reference rises from the {math.sqrt(RADIUS * AY0):.2f} m/s of 0.05 g on"
        f" that circle (reached by {CIRCLE_HOLD[0]:g} s, held to {CIRCLE_HOLD[1]:g} s) along"
        f" v = sqrt(R a(t)), a(t) rising at {AY_RATE} m/s^3 (0.01 g/s, quasi-static; a table of 4 s"
        f" segments), until the plant reports rollover. The vehicle is close to neutral steer, so the"
        f" radius stays near {RADIUS:g} m. The closed-loop constant-radius method is"
        f' plant_exudyn.vehicle_tests.steady_state_circle (docs/plant.md, "Steady-state circle"):'
        f" there {procedure}.",
        f"Goal: no wheel lifts below {GOAL_LIFT} Ktt g of lateral acceleration, Ktt = {ktt:.3f} the tilt"
        f" table's (tilt_table_{c.key}.toml): {GOAL_LIFT} Ktt g = {level:.3f} m/s^2 of"
        f" plant.lateral_acceleration_cg (the chassis CG), {reach}: neither inner (left) wheel may"
        f" lift before (the lifted_* flags: clamped normal force below 1 N). Measured here: {measured}.",
    )
    expect = f"""
[[expect]]
name = "the run reaches {GOAL_LIFT} Ktt g"
kind = "max_abs_above"
variable = "plant.lateral_acceleration_cg"
above = {level:.3f}
"""
    for wheel, where in (("FL", "front"), ("RL", "rear")):
        expect += f"""
[[expect]]
name = "no inner {where} lift below {GOAL_LIFT} Ktt g"
kind = "max_abs_below"
variable = "plant.lifted_{wheel}"
below = 0.5
end = {cr.reach:.2f}
"""
    return header + circle_body(c) + expect


# ------------------------------------------------------------------ step steer
_STEP_VARIABLES = (
    '"plant.LLT", "plant.roll", "plant.lateral_acceleration_cg", "plant.speed", "plant.yaw_rate", '
    '"plant.Fn_*", "plant.rollover"'
)


def step_body(c: Configuration, target: float, amplitude_deg: float) -> str:
    return f"""description = "Step steer (ISO 7401) to {target} g at {STEP_SPEED:g} m/s: {c.title}"
system = "plant"
stop = {STEP_AT + STEP_RAMP + STEP_HOLD:g}

{c.vehicle}
[ground]
mu = {MU}

[inputs.speed]
kind = "ramp"
start = 0.0
end = {STEP_SPEED}
from = 0.0
to = {STEP_SPEED}

[inputs.steering]
kind = "ramp"
unit = "deg"
start = {STEP_AT:g}
end = {STEP_AT + STEP_RAMP:g}
from = 0.0
to = {amplitude_deg:.4f}

[outputs]
variables = [{_STEP_VARIABLES}]
interval = 0.01
"""


@dataclass(frozen=True)
class StepRun:
    """The step run's numbers: steady LLT (nan after a rollover), peak LLT from the ramp's
    start, rollover time [s] (nan if none)."""

    steady_llt: float
    peak_llt: float
    rollover_time: float

    @property
    def rolled(self) -> bool:
        return not math.isnan(self.rollover_time)

    @property
    def bound(self) -> float:
        """The goal's LLT bound, 1.25 x the steady LLT (inf after a rollover)."""
        return math.inf if self.rolled else (1.0 + GOAL_OVERSHOOT / 100.0) * self.steady_llt


def step_run(here: Run) -> StepRun:
    t, llt = here.time, here.data["plant.LLT"]
    t_roll = here.rollover_time
    steady = math.nan if not math.isnan(t_roll) else float(np.mean(llt[t > t[-1] - 2.0]))
    return StepRun(steady, float(np.max(llt[t >= STEP_AT - 1e-9])), t_roll)


def _no_rollover_goal(target: float, circle: SteadyStateResult) -> str:
    """Why a step's goal is only "no rollover": its LLT bound would exceed 1."""
    if circle.stopped_by == "lift" and circle.lift_ay < target:
        return (
            f"A wheel lifts below {target} g on the steady circle already (steady_state_circle: at"
            f" {circle.lift_ay:.3f} g), so at {target} g the goal is: no rollover (both inner wheels lifted)."
        )
    llt = float(np.interp(target * GRAVITY, circle.lateral_acceleration, circle.llt))
    return (
        f"1.25 x the steady LLT at {target} g (the steady circle's, {llt:.3f}) exceeds 1, so here the"
        " goal is: no rollover (both inner wheels lifted)."
    )


def _step_goal(target: float, circle: SteadyStateResult, sr: StepRun) -> str:
    head = f"Goal: LLT overshoot <= {GOAL_OVERSHOOT:g} % and no rollover."
    if sr.rolled:
        after = sr.rollover_time - STEP_AT - 0.5 * STEP_RAMP
        return (
            f"{head} {_no_rollover_goal(target, circle)} Measured: rollover at t = {sr.rollover_time:.2f} s,"
            f" {after:.2f} s after 50 % of the steering ({_status(False)})."
        )
    if sr.bound >= 1.0:
        return f"{head} {_no_rollover_goal(target, circle)} Measured: no rollover ({_status(True)})."
    overshoot = (sr.peak_llt / sr.steady_llt - 1.0) * 100.0
    return (
        f"{head} Here the steady LLT is {sr.steady_llt:.4f}, so the LLT must stay below 1.25 x"
        f" {sr.steady_llt:.4f} = {sr.bound:.4f} over the transient. Measured: peak LLT {sr.peak_llt:.4f},"
        f" overshoot {overshoot:.0f} % ({_status(overshoot <= GOAL_OVERSHOOT)})."
    )


def step_text(
    c: Configuration, target: float, r: StepSteerResult, circle: SteadyStateResult, sr: StepRun
) -> str:
    amplitude = math.degrees(r.steering_amplitude)
    yaw = target * GRAVITY / STEP_SPEED
    if r.rollover:
        procedure = f"a rollover {r.rollover_time:.2f} s after 50 % of the steering"
    else:
        procedure = (
            f"an LLT overshoot of {r.llt_overshoot:.0f} %, a roll mode of damping ratio"
            f" {r.roll_damping:.2f} at {r.roll_frequency:.2f} Hz"
        )
    if sr.rolled:
        steady = (
            "The run rolls over before a steady state, and a window after its end fails: instead of the"
            " steady a_y, the last expectation checks the step's response, the yaw rate reaching 90 % of"
            f" a_y / v = {yaw:.4f} rad/s before the rollover."
        )
    else:
        steady = (
            'Steady state: the mean over the last 2 s (docs/plant.md, "Step steer"); the last'
            f" expectation checks it on the yaw rate, a_y / v = {yaw:.4f} rad/s +-10 % (the procedure's"
            " a_y = v yaw rate; the CG's acceleration also carries the roll's oscillation)."
        )
    header = _header(
        f"Step steer (ISO 7401) to {target} g at {STEP_SPEED:g} m/s on high grip (mu {MU:g}): {c.title}.",
        GENERATED,
        f"The speed reference rises to {STEP_SPEED:g} m/s by 8 s (PI driver) and the vehicle runs"
        f" straight to {STEP_AT:g} s; the steering then ramps in {STEP_RAMP} s to {amplitude:.4f} deg"
        f" (left), the angle that plant_exudyn.vehicle_tests.step_steer found for a steady a_y of"
        f" {target} g ({target * GRAVITY:.3f} m/s^2), and is held for {STEP_HOLD:g} s. That procedure"
        f" measured {procedure}.",
        steady,
        _step_goal(target, circle, sr),
    )
    expect = '\n[[expect]]\nkind = "no_rollover"\n'
    if sr.bound < 1.0:
        expect += f"""
[[expect]]
name = "LLT overshoot <= {GOAL_OVERSHOOT:g} %"
kind = "max_abs_below"
variable = "plant.LLT"
below = {sr.bound:.4f}
start = {STEP_AT:g}
"""
    if sr.rolled:
        expect += f"""
[[expect]]
name = "the step's yaw rate reaches 90 % of a_y / v = {yaw:.4f} rad/s"
kind = "max_abs_above"
variable = "plant.yaw_rate"
above = {0.9 * yaw:.4f}
start = {STEP_AT:g}
"""
    else:
        expect += f"""
[[expect]]
name = "steady a_y = v yaw_rate within 10 % of {target} g"
kind = "band"
variable = "plant.yaw_rate"
min = {0.9 * yaw:.4f}
max = {1.1 * yaw:.4f}
start = {STEP_AT + STEP_RAMP + STEP_HOLD - 2.0:g}
"""
    return header + step_body(c, target, amplitude) + expect


# ------------------------------------------------------------------ measuring and writing
def _job(job: tuple[str, str]) -> tuple[tuple[str, str], Any]:
    """One test of one configuration and its scenario's run: ("tilt" | "circle" | "0.3" |
    "0.5", key) -> (procedure's result, the run's record)."""
    import warnings

    warnings.simplefilter("ignore", DeprecationWarning)
    kind, key = job
    c = next(c for c in CONFIGURATIONS if c.key == key)
    if kind == "tilt":
        return job, (tilt_table(c.params, start=TILT_START, mu=MU), run(tilt_body(c), key))
    if kind == "circle":
        return job, (steady_state_circle(c.params, mu=MU), run(circle_body(c), key))
    r = step_steer(c.params, target_ay=float(kind) * GRAVITY, speed=STEP_SPEED, ramp=STEP_RAMP, mu=MU)
    return job, (r, run(step_body(c, float(kind), math.degrees(r.steering_amplitude)), key))


def check_configurations() -> None:
    """Raise ``AssertionError`` unless each configuration's ``[vehicle]`` table gives the
    plant FMU exactly its parameters."""
    for c in CONFIGURATIONS:
        doc = tomllib.loads(c.vehicle + f"[ground]\nmu = {MU}\n")
        assert fmu_params(doc) == with_ground(c.params), f"{c.key}: [vehicle] does not build its params"


def _report(name: str, text: str, here: Run) -> list[str]:
    """Each expectation of ``text`` on the run ``here``: 'PASS|FAIL name: message'."""
    from atvsim.expectations import evaluate

    outcomes = evaluate(tomllib.loads(text).get("expect", []), here.data)
    return [f"{'PASS' if o.passed else 'FAIL'} {name}: {o.name}: {o.message}" for o in outcomes]


Results = dict[tuple[str, str], Any]
"""(kind, configuration key) -> (the procedure's result, the scenario's :class:`Run`)."""


def measure(jobs: int) -> Results:
    """Every test of every configuration and its scenario's run, ``jobs`` processes at a time."""
    check_configurations()
    from fmus.catalog import standard_fmu

    standard_fmu("plant")  # build the FMU once, before the workers look for it
    kinds = ("circle", "tilt", *map(str, TARGETS))  # the slow ones first
    todo = [(kind, c.key) for kind in kinds for c in CONFIGURATIONS]
    with ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
        return dict(pool.map(_job, todo))


def texts(results: Results) -> dict[str, tuple[str, Run]]:
    """File name -> (the scenario's text, the run it was measured on)."""
    out = {}
    for c in CONFIGURATIONS:
        tilt, tilt_run = results["tilt", c.key]
        circle, circle_here = results["circle", c.key]
        out[f"tilt_table_{c.key}.toml"] = (tilt_text(c, tilt, tilt_run), tilt_run)
        cr = circle_run(circle_here, tilt.ktt)
        out[f"steady_circle_{c.key}.toml"] = (circle_text(c, tilt.ktt, circle, cr), circle_here)
        for target in TARGETS:
            r, here = results[str(target), c.key]
            name = f"step_steer_{c.key}_{round(target * 10):02d}g.toml"
            out[name] = (step_text(c, target, r, circle, step_run(here)), here)
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=2, help="processes (default 2)")
    args = parser.parse_args()
    written = texts(measure(args.jobs))
    for name, (text, here) in written.items():
        (FOLDER / name).write_text(text, encoding="utf-8")
        print("\n".join(_report(name, text, here)))
    print(f"wrote {len(written)} scenarios to {FOLDER.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
