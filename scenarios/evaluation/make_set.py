"""Writes the evaluation set of this folder: hazardous and benign manoeuvres on four vehicles.

Usage, from the repository root (about 10 minutes on two cores for the flat files, 30 for
the terrain files on two shared cores)::

    .venv/bin/python scenarios/evaluation/make_set.py [--jobs 2] [--terrain | --flat] [--only CLASS/NAME ...]

The set is for the indicator and the controller what the vehicle tests are for the plant:
manoeuvres they were not tuned on. Each of the :data:`HAZARDOUS` and :data:`BENIGN`
templates (a steering shape, a speed, a ground) is written for each of the four vehicles
(ISM and SISM, each with and without the pilot), turning left on some vehicles and right
on the others, so that the set covers

- steering ramps of 0.3-5 deg/s, near steps, sine steering and slaloms at 0.1-0.5 Hz,
  lane changes, a speed ramp in a turn;
- both turn directions, banks up to +-0.1 rad, grip that falls or rises past x = 40 m.

A file's class is its folder: ``hazardous/`` runs reach |LLT| >= 0.8 open loop (plant +
WSM), ``benign/`` ones stay below 0.5. The script makes sure of it on the current plant,
running each file open loop through the master. A hazard is the *least* steering of its
shape that gets there: from 40 % of the template's amplitude the steering grows by 15 %
a run (and, after eight runs, the speed by 0.5 m/s) until the run reaches 0.8, so that a
hazard builds up as a rider's would, rather than at the first instant of a violent
manoeuvre. A benign run that reaches 0.5 has its steering scaled by 0.7. The header of
each file records the runs. Only the open loop is run here: nothing of the indicator's
or the controller's outcome chooses a scenario.

**On natural ground** (``--terrain`` writes only these, ``terrain_*``): the
:data:`TERRAIN_HAZARDOUS` and :data:`TERRAIN_BENIGN` templates (a side slope, ISO 8608
roughness, bumps and ditches, a turn), on the four vehicles, mirrored across the path on
some. The calibration is the same, scaling the template's obstacle height, slope,
steering or roughness class; an impact must also be the hazard (below 0.5 until the
impact). Each file's header carries a tag line (:data:`TAG`) with the hazard's kind and,
where the ground has an obstacle, the time the first wheel meets it in the file's run.

``atvsim evaluate`` runs the set (docs/indicator.md, docs/controller.md).
"""

from __future__ import annotations

import argparse
import math
import sys
import tomllib
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

FOLDER = Path(__file__).resolve().parent
VEHICLES = (("ISM", False), ("ISM", True), ("SISM", False), ("SISM", True))
HAZARD, BENIGN_MAX = 0.8, 0.5  # the classes' bounds on the open loop's max |LLT|
T0 = 5.0  # the manoeuvre starts here [s]; the rider reaches the speed before, from rest
OUTPUTS = (
    'variables = ["plant.LLT", "plant.rollover", "plant.speed", "plant.yaw_rate", '
    '"plant.steering_angle", "wsm.*", "controller.*"]\ninterval = 0.02'
)
#: the sensors every file of the set states (issue 25 §3): the plant's truth read exactly,
#: through the estimator; ``atvsim evaluate --sensors PRESET --seeds N`` runs the set on a
#: real grade (issue 25 §4)
SENSORS = (
    "[sensors]\n# the truth read exactly, through the estimator (atvsim evaluate --sensors: a real grade)\n"
    'preset = "ideal"'
)


@dataclass(frozen=True)
class Template:
    """One manoeuvre: ``shape`` with amplitude ``amp`` [deg] at ``speed`` [m/s].

    ``shape``: ``ramp`` (at ``rate`` deg/s to ``amp``), ``step`` (to ``amp`` in 0.3 s),
    ``sine`` (``amp`` sin 2 pi f t, ``cycles`` cycles), ``lane`` (a lane change: +amp,
    then -amp, in 1/f s), ``speedramp`` (hold ``amp``, speed from ``speed`` to
    ``speed2`` over 10 s), ``straight``. ``mu`` the grip, ``mu2`` past x = 40 m if given,
    ``bank`` [rad] (> 0 raises the left side).
    """

    name: str
    shape: str
    speed: float
    amp: float = 0.0
    rate: float = 1.0
    f: float = 0.2
    cycles: float = 3.0
    speed2: float = 0.0
    mu: float = 1.0
    mu2: float | None = None
    bank: float = 0.0

    def what(self, sign: float) -> str:
        side = "left" if sign > 0 else "right"
        shape = {
            "ramp": f"steering ramp at {self.rate:g} deg/s to {self.amp:.3g} deg ({side})",
            "step": f"near step (0.3 s) to {self.amp:.3g} deg ({side})",
            "sine": f"sine steering +-{self.amp:.3g} deg at {self.f:g} Hz ({side} first)",
            "lane": f"lane change +-{self.amp:.3g} deg in {1 / self.f:g} s ({side} first)",
            "speedramp": f"{self.amp:.3g} deg ({side}), speed {self.speed:g} to {self.speed2:g} m/s in 10 s",
            "straight": "straight",
        }[self.shape]
        ground = f"mu {self.mu:g}" + (f" -> {self.mu2:g} past 40 m" if self.mu2 is not None else "")
        bank = f", bank {self.bank:+g} rad" if self.bank else ""
        return f"{shape} at {self.speed:g} m/s, {ground}{bank}"


#: The hazardous manoeuvres (each on the four vehicles: 44 scenarios).
HAZARDOUS = (
    Template("ramp0.3", "ramp", 7.0, 14.0, rate=0.3, mu=1.0),
    Template("ramp0.5", "ramp", 7.5, 14.0, rate=0.5, mu=0.8, bank=0.05),
    Template("ramp1", "ramp", 7.0, 14.0, rate=1.0, mu=0.6),
    Template("ramp3", "ramp", 8.0, 14.0, rate=3.0, mu=0.9, bank=-0.1),
    Template("ramp5", "ramp", 8.0, 14.0, rate=5.0, mu=1.0),
    Template("step", "step", 7.0, 12.0, mu=0.8),
    Template("sine0.1", "sine", 7.5, 14.0, f=0.1, cycles=1.0, mu=1.0),
    Template("sine0.3", "sine", 8.0, 12.0, f=0.3, cycles=3.0, mu=0.9),
    Template("lane0.5", "lane", 9.0, 12.0, f=0.5, mu=1.0),
    Template("speedramp", "speedramp", 4.0, 10.0, speed2=10.0, mu=0.9),
    Template("gripdrop", "ramp", 8.0, 12.0, rate=1.5, mu=0.9, mu2=0.6, bank=0.1),
)
#: The benign manoeuvres (each on the four vehicles: 44 scenarios).
BENIGN = (
    Template("ramp0.3", "ramp", 6.0, 3.0, rate=0.3, mu=1.0),
    Template("ramp1", "ramp", 5.0, 4.0, rate=1.0, mu=0.6, bank=-0.05),
    Template("ramp3", "ramp", 4.0, 6.0, rate=3.0, mu=0.9),
    Template("step", "step", 4.0, 4.0, mu=1.0),
    Template("sine0.1", "sine", 6.0, 3.0, f=0.1, cycles=1.0, mu=0.8),
    Template("slalom0.2", "sine", 5.0, 3.0, f=0.2, cycles=4.0, mu=0.7),
    Template("slalom0.5", "sine", 5.0, 4.0, f=0.5, cycles=5.0, mu=1.0),
    Template("lane", "lane", 7.0, 2.0, f=0.25, mu=1.0),
    Template("speedramp", "speedramp", 3.0, 3.0, speed2=7.0, mu=0.9),
    Template("bank", "straight", 8.0, mu=1.0, bank=0.1),
    Template("gripchange", "ramp", 6.0, 3.0, rate=0.5, mu=0.9, mu2=0.4),
)


def _steering(t: Template, sign: float) -> tuple[str, float]:
    """The TOML of the steering profile [deg] and the time the manoeuvre ends [s]."""
    a = sign * t.amp

    def ramp(duration: float) -> str:
        end = T0 + duration
        return f'kind = "ramp"\nunit = "deg"\nstart = {T0}\nend = {end:.4g}\nfrom = 0.0\nto = {a:.4g}'

    if t.shape == "ramp":
        return ramp(t.amp / t.rate), T0 + t.amp / t.rate
    if t.shape == "step":
        return ramp(0.3), T0 + 4
    if t.shape in ("sine",):
        end = T0 + t.cycles / t.f
        times = [0.0, *np.round(np.arange(T0, end + 1e-9, 0.05), 3).tolist()]
        values = [0.0] + [round(a * math.sin(2 * math.pi * t.f * (x - T0)), 4) for x in times[1:]]
        values[-1] = 0.0
        return f'kind = "table"\nunit = "deg"\ntimes = {times}\nvalues = {values}', end
    if t.shape == "lane":
        p = 1.0 / t.f  # the lane change's period [s]
        times = [0.0, T0, T0 + p / 4, T0 + 3 * p / 4, T0 + p]
        values = [0.0, 0.0, round(a, 4), round(-a, 4), 0.0]
        return f'kind = "table"\nunit = "deg"\ntimes = {times}\nvalues = {values}', T0 + p
    if t.shape == "speedramp":
        return ramp(1.0), T0 + 12
    return 'kind = "constant"\nvalue = 0.0', T0 + 8


def scenario_text(t: Template, vehicle: tuple[str, bool], sign: float, header: str = "") -> str:
    morphology, pilot = vehicle
    steering, end = _steering(t, sign)
    if t.shape == "speedramp":
        speed = (
            f'kind = "table"\ntimes = [0.0, 4.0, {T0 + 1.0}, {T0 + 11.0}]\n'
            f"values = [0.0, {t.speed}, {t.speed}, {t.speed2}]"
        )
    else:
        speed = f'kind = "ramp"\nstart = 0.0\nend = 4.0\nfrom = 0.0\nto = {t.speed}'
    ground = f"[ground]\nmu = {t.mu}\nbank_angle = {t.bank}\n"
    if t.mu2 is not None:
        ground += f"\n[[ground.patch]]\nx_min = 40.0\nx_max = 1.0e9\nmu = {t.mu2}\n"
    lines = [
        "# GENERATED by `.venv/bin/python scenarios/evaluation/make_set.py`; do not edit by hand.",
        *(f"# {line}" for line in header.splitlines()),
        f'description = "{t.what(sign)}"',
        'system = "plant+wsm"',
        f"stop = {math.ceil((end + 3.0) * 10.0) / 10.0:g}",  # a multiple of the base step
        "",
        f'[vehicle]\nmorphology = "{morphology}"\npilot = {"true" if pilot else "false"}',
        "",
        ground,
        f"[inputs.speed]\n{speed}",
        "",
        f"[inputs.steering]\n{steering}",
        "",
        f"[outputs]\n{OUTPUTS}",
        "",
        SENSORS,
        "",
    ]
    return "\n".join(lines)


def open_loop(text: str) -> dict[str, np.ndarray]:
    """The open loop's recorded outputs (name -> array), run through the master."""
    from atvsim.scenario import parse_scenario, run_scenario

    doc = tomllib.loads(text)
    doc["__source__"] = str(FOLDER / "<evaluation>")  # a terrain file's path is read beside the set
    result = run_scenario(parse_scenario(doc))
    return {k: np.asarray(v, dtype=float) for k, v in result.data.items()}


#: runs tried again when they fail otherwise than by the plant's divergence (a crash)
RETRIES = 2


def open_loop_apart(text: str) -> dict[str, np.ndarray]:
    """:func:`open_loop` in a process of its own: each run loads the plant FMU (pythonfmu,
    whose Python module a process imports once) in a fresh interpreter. When the plant's
    sources changed while a calibration ran, the FMU was rebuilt, and every later run of
    the pool's long-lived workers failed in fmi2SetString (a Python exception "(127,)"
    from the plant, the old module on the new model description); a run that fails
    otherwise than by the plant's divergence is run again (RETRIES).

    Raises RuntimeError with the run's last line of error when it fails."""
    import subprocess
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        scenario, out = Path(tmp) / "scenario.toml", Path(tmp) / "data.npz"
        scenario.write_text(text)
        code = (
            f"import sys; sys.path.insert(0, {str(FOLDER)!r}); import make_set, numpy as np, pathlib; "
            f"np.savez({str(out)!r}, **make_set.open_loop(pathlib.Path({str(scenario)!r}).read_text()))"
        )
        for _ in range(RETRIES + 1):
            proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
            lines = [x for x in proc.stderr.splitlines() if x.strip()]
            why = lines[-1] if lines else f"exit {proc.returncode}"
            if proc.returncode == 0 or "diverged" in proc.stderr:
                break
        if proc.returncode != 0:
            raise RuntimeError(why)
        with np.load(out) as data:
            return {k: np.asarray(data[k]) for k in data.files}


def peak_llt(data: dict[str, np.ndarray]) -> float:
    """The max |LLT| of a run's outputs (a rollover counts 1)."""
    rolled = np.any(data["plant.rollover"] > 0.5)
    return 1.0 if rolled else float(np.abs(data["plant.LLT"]).max())


def max_llt(text: str) -> float:
    """The open loop's max |LLT| (a rollover counts 1), run through the master."""
    return peak_llt(open_loop(text))


def calibrate(job: tuple[str, Template, tuple[str, bool], float]) -> tuple[str, str | None, list[float]]:
    """The file's text with its class met, or None (then it is left out of the set)."""
    cls, t, vehicle, sign = job
    tries = []
    if cls == "hazardous":
        t = replace(t, amp=0.4 * t.amp)
    for i in range(16 if cls == "hazardous" else 6):
        llt = max_llt(scenario_text(t, vehicle, sign))
        tries.append(llt)
        if (llt >= HAZARD) if cls == "hazardous" else (llt < BENIGN_MAX):
            break
        if cls == "hazardous":
            t = replace(t, amp=t.amp * 1.15, speed=t.speed + (0.5 if i >= 7 else 0.0))
        else:
            t = replace(t, amp=t.amp * 0.7)
    else:
        return cls, None, tries
    ok = f"open loop (plant + WSM): max |LLT| = {tries[-1]:.3f}"
    if len(tries) > 1:
        before = ", ".join(f"{x:.3f}" for x in tries[:-1])
        ok += f"\nafter {len(tries) - 1} run(s) of less steering, max |LLT| {before}"
    return cls, scenario_text(t, vehicle, sign, f"{cls}: {ok}"), tries


# ------------------------------------------------------------------ natural ground

TERRAIN_OUTPUTS = (
    'variables = ["plant.LLT", "plant.rollover", "plant.speed", "plant.yaw_rate", '
    '"plant.steering_angle", "plant.x", "plant.y", "plant.yaw", "plant.roll", "plant.cross_slope", '
    '"wsm.*", "controller.*"]\ninterval = 0.02'
)
#: The tag line of a terrain file's header (``atvsim.evaluation`` reads it): a TOML table
#: after this prefix, ``{terrain = true, hazard = "build-up" | "impact" | "none",
#: impact_time = t}``, t [s] when the first wheel meets the first obstacle (impacts only).
TAG = "# evaluation = "
SIDES = {"left": (0.0, 5.0), "right": (-5.0, 0.0), "both": (None, None)}
#: the distance from the rear axle ahead to the front axle [m] and the front wheel radius [m]
#: of each morphology (plant_exudyn.params: Geometry, sism_geometry)
FRONT = {"ISM": (1.25, 0.33), "SISM": (1.25, 0.254)}
TRACK = 0.95  #: [m]
TOUCH = 1e-3  #: [m] a disc meets an obstacle when its rim is this close to the ground's profile


@dataclass(frozen=True)
class Obstacle:
    """A bump (``height`` > 0) or a hollow or ditch (< 0) [m] at ``x`` [m], ``length`` [m]
    along x, under the ``side`` wheels ("left", "right", "both": across the whole path)."""

    x: float
    length: float
    height: float
    side: str = "both"


@dataclass(frozen=True)
class TerrainTemplate:
    """One manoeuvre on natural ground (``plant_exudyn/terrain.py``), at ``speed`` [m/s].

    ``hazard``: "build-up" (a hazard that grows over seconds: the steering or the slope),
    "impact" (one met at an obstacle, which the device cannot see coming) or "none" (a
    benign template). ``scale``: what the calibration scales, "steer" [deg], "height"
    (every obstacle's), "angle" (the slope's) or "rough" (the class, one down or up).
    The steering ramps at ``rate`` [deg/s] from ``steer_at`` [s] to ``steer`` [deg] and
    is held (0: straight). A side slope of
    ``angle`` [rad] (> 0 raises the left side) rises over ``transition`` [m] from
    ``slope_x`` [m]; ``rough``: an ISO 8608 class over the whole run ("" none), with
    ``seed``; ``obstacles``. ``hold`` [s]: the run goes on after the manoeuvre (the
    steering's ramp, the last obstacle) by this much.
    """

    name: str
    hazard: str
    speed: float
    scale: str
    steer: float = 0.0
    rate: float = 1.0
    steer_at: float = T0
    angle: float = 0.0
    slope_x: float = 15.0
    transition: float = 10.0
    rough: str = ""
    seed: int = 1
    obstacles: tuple[Obstacle, ...] = ()
    mu: float = 1.0
    hold: float = 4.0

    def scaled(self, k: float) -> TerrainTemplate:
        """This template with its ``scale`` multiplied by ``k``."""
        if self.scale == "steer":
            return replace(self, steer=self.steer * k)
        if self.scale == "angle":
            return replace(self, angle=self.angle * k)
        if self.scale == "rough":  # a class halves the amplitude: one class down or up
            shift = 0 if k == 1.0 else -1 if k < 1.0 else 1
            return replace(self, rough="ABCDEFGH"[min(max("ABCDEFGH".index(self.rough) + shift, 0), 7)])
        return replace(self, obstacles=tuple(replace(o, height=o.height * k) for o in self.obstacles))

    def mirrored(self, sign: float) -> TerrainTemplate:
        """The mirror image across the path for ``sign`` < 0: steering, slope and sides."""
        if sign > 0:
            return self
        swap = {"left": "right", "right": "left", "both": "both"}
        return replace(
            self,
            steer=-self.steer,
            angle=-self.angle,
            obstacles=tuple(replace(o, side=swap[o.side]) for o in self.obstacles),
        )

    def what(self) -> str:
        """The manoeuvre in words (the file's description)."""
        parts = []
        if self.steer:
            side = "left" if self.steer > 0 else "right"
            ramp = f"steering ramp at {self.rate:g} deg/s to {abs(self.steer):.3g} deg ({side})"
            parts.append(f"{ramp} from {self.steer_at:g} s")
        else:
            parts.append("straight")
        parts.append(f"at {self.speed:g} m/s, mu {self.mu:g}")
        if self.angle:
            slope = f"side slope {self.angle:+.3g} rad"
            parts.append(f"{slope} from x = {self.slope_x:g} m over {self.transition:g} m")
        if self.rough:
            parts.append(f"ISO 8608 class {self.rough} roughness")
        for o in self.obstacles:
            kind = "bump" if o.height > 0 else "ditch" if o.side == "both" else "hollow"
            under = "across the path" if o.side == "both" else f"under the {o.side} wheels"
            parts.append(f"{abs(o.height) * 100:.3g} cm {kind} {under} at x = {o.x:g} m")
        return ", ".join(parts)

    def distance(self, t: float) -> float:
        """The distance driven by ``t`` [s] on the speed profile (0 to ``speed`` over 4 s)."""
        return 0.5 * self.speed * t * t / 4.0 if t < 4.0 else self.speed * (2.0 + t - 4.0)

    def time_at(self, x: float) -> float:
        """When the speed profile has driven ``x`` [m] (a straight path) [s]."""
        return math.sqrt(8.0 * x / self.speed) if x < 2.0 * self.speed else 4.0 + x / self.speed - 2.0

    def stop(self) -> float:
        """The run's duration [s]: the manoeuvre's end (the steering's ramp, the slope's
        transition, the last obstacle passed by the rear wheels), plus ``hold``."""
        end = self.steer_at + abs(self.steer) / self.rate if self.steer else 0.0
        if self.angle:
            end = max(end, self.time_at(self.slope_x + self.transition))
        for o in self.obstacles:
            end = max(end, self.time_at(o.x + o.length + 2.0))
        return math.ceil((end + self.hold) * 10.0) / 10.0


def terrain_ground(t: TerrainTemplate) -> str:
    """The TOML of the template's ``[ground]``."""
    lines = [f"[ground]\nmu = {t.mu}\n"]
    if t.angle:
        lines.append(
            f'[[ground.terrain]]\nkind = "slope"\nx_start = {t.slope_x}\ntransition = {t.transition}\n'
            f"angle = {t.angle:.4g}\n"
        )
    if t.rough:
        length = math.ceil(t.distance(t.stop()) + 10.0)
        iso = f'kind = "iso8608"\nclass = "{t.rough}"\nseed = {t.seed}\nlength = {length}.0'
        lines.append(f"[[ground.terrain]]\n{iso}\n")
    for o in t.obstacles:
        y_min, y_max = SIDES[o.side]
        across = "" if y_min is None else f"y_min = {y_min}\ny_max = {y_max}\n"
        bump = f"x_start = {o.x}\nlength = {o.length}\nheight = {o.height:.4g}"
        lines.append(f"[[ground.bump]]\n{bump}\n{across}")
    return "\n".join(lines)


def terrain_text(t: TerrainTemplate, vehicle: tuple[str, bool], header: str = "", tag: str = "") -> str:
    """The scenario file of template ``t`` (already mirrored) on ``vehicle``."""
    morphology, pilot = vehicle
    if t.steer:
        end = t.steer_at + abs(t.steer) / t.rate
        steering = (
            f'kind = "ramp"\nunit = "deg"\nstart = {t.steer_at}\nend = {end:.4g}\n'
            f"from = 0.0\nto = {t.steer:.4g}"
        )
    else:
        steering = 'kind = "constant"\nvalue = 0.0'
    lines = [
        "# GENERATED by `.venv/bin/python scenarios/evaluation/make_set.py --terrain`; do not edit by hand.",
        *(f"# {line}" for line in header.splitlines()),
        *([f"{TAG}{tag}"] if tag else []),
        f'description = "{t.what()}"',
        'system = "plant+wsm"',
        f"stop = {t.stop():g}",
        "",
        f'[vehicle]\nmorphology = "{morphology}"\npilot = {"true" if pilot else "false"}',
        "",
        terrain_ground(t),
        f'[inputs.speed]\nkind = "ramp"\nstart = 0.0\nend = 4.0\nfrom = 0.0\nto = {t.speed}',
        "",
        f"[inputs.steering]\n{steering}",
        "",
        f"[outputs]\n{TERRAIN_OUTPUTS}",
        "",
        SENSORS,
        "",
    ]
    return "\n".join(lines)


def touch_distance(obstacle: Obstacle, radius: float) -> float:
    """How far [m] before a bump's start a wheel's centre is when its disc first comes
    within TOUCH of the bump's cosine profile (0 for a hollow: the wheel meets it when it
    starts to drop, its centre over the start)."""
    if obstacle.height <= 0.0:
        return 0.0
    x = np.linspace(0.0, obstacle.length, 401)
    z = 0.5 * obstacle.height * (1.0 - np.cos(2.0 * np.pi * x / obstacle.length))
    for d in np.linspace(radius, 0.0, 331):  # the centre at -d: the rim's height over each x
        s = x + d
        inside = np.abs(s) < radius
        rim = radius - np.sqrt(np.maximum(radius**2 - s**2, 0.0))
        if np.any(inside & (z > rim - TOUCH)):
            return float(d)
    return 0.0


def impact_time(t: TerrainTemplate, vehicle: tuple[str, bool], data: dict[str, np.ndarray]) -> float:
    """When the first wheel meets the first obstacle [s] in a run's outputs: each front
    wheel's centre, from the rear axle's position and the heading (plant.x, plant.y, plant.yaw),
    reaches the obstacle's start less the disc's touch distance, within the obstacle's
    y extent; NaN if no wheel meets it."""
    ahead, radius = FRONT[vehicle[0]]
    first = min(t.obstacles, key=lambda o: o.x)
    y_min, y_max = SIDES[first.side]
    x, y, yaw = data["plant.x"], data["plant.y"], data["plant.yaw"]
    hit = np.zeros(len(x), dtype=bool)
    for side in (1.0, -1.0):  # left, right wheel
        wx = x + ahead * np.cos(yaw) - side * TRACK / 2 * np.sin(yaw)
        wy = y + ahead * np.sin(yaw) + side * TRACK / 2 * np.cos(yaw)
        within = np.ones(len(x), dtype=bool) if y_min is None else (wy >= y_min) & (wy <= y_max)
        hit |= within & (wx >= first.x - touch_distance(first, radius))
    return float(data["time"][np.argmax(hit)]) if hit.any() else math.nan


#: The hazardous templates on natural ground (each on the four vehicles). Impacts: an
#: obstacle met on a side slope, or in a turn; build-ups: a turn into a side slope, a turn
#: on rough ground, a turn uphill across a slope.
TERRAIN_HAZARDOUS = (
    TerrainTemplate("terrain_slopebump", "impact", 5.5, "height", angle=0.2, slope_x=12.0,
                    obstacles=(Obstacle(35.0, 0.4, 0.2, "left"),)),
    TerrainTemplate("terrain_roughslopebump", "impact", 5.0, "height", angle=0.15, slope_x=12.0, rough="B",
                    seed=3, obstacles=(Obstacle(35.0, 0.5, 0.3, "left"),)),
    TerrainTemplate("terrain_ditchturn", "impact", 6.0, "height", steer=3.5, rate=2.0,
                    obstacles=(Obstacle(27.0, 0.6, -0.5, "both"),)),
    TerrainTemplate("terrain_slopeturn", "build-up", 6.0, "steer", steer=14.0, rate=1.0, steer_at=T0,
                    angle=0.15, slope_x=20.0, transition=12.0),
    TerrainTemplate("terrain_roughturn", "build-up", 7.0, "steer", steer=14.0, rate=1.0, rough="C", seed=5),
    TerrainTemplate("terrain_uphillturn", "build-up", 6.0, "steer", steer=14.0, rate=2.0, steer_at=8.0,
                    angle=0.18, slope_x=10.0, transition=8.0),
)  # fmt: skip
#: The benign templates on natural ground: rough ground driven straight, bumps at walking
#: pace, a gentle slope, a gentle turn on rough ground, a small bump on a gentle slope, a
#: ditch and a bump across the path at walking pace, a gentle rough slope.
TERRAIN_BENIGN = (
    TerrainTemplate("terrain_rough", "none", 6.0, "rough", rough="D", seed=11, hold=12.0),
    TerrainTemplate("terrain_walkbumps", "none", 1.5, "height",
                    obstacles=(Obstacle(8.0, 0.4, 0.15, "left"), Obstacle(12.0, 0.4, 0.15, "right"),
                               Obstacle(16.0, 0.6, 0.15, "both"), Obstacle(20.0, 0.5, -0.12, "left"))),
    TerrainTemplate("terrain_gentleslope", "none", 6.0, "angle", steer=3.0, rate=1.0, steer_at=9.0,
                    angle=0.1, slope_x=15.0, transition=10.0),
    TerrainTemplate("terrain_roughturn", "none", 5.0, "rough", steer=3.0, rate=1.0, rough="C", seed=13),
    TerrainTemplate("terrain_slopebump", "none", 4.0, "height", angle=0.08, slope_x=12.0,
                    obstacles=(Obstacle(30.0, 0.5, 0.08, "left"),)),
    TerrainTemplate("terrain_walkditch", "none", 1.5, "height",
                    obstacles=(Obstacle(8.0, 0.8, -0.15, "both"), Obstacle(14.0, 0.6, 0.12, "both"))),
    TerrainTemplate("terrain_roughslope", "none", 4.0, "rough", angle=0.08, slope_x=12.0, rough="B", seed=17),
)  # fmt: skip


def calibrate_terrain(
    job: tuple[str, TerrainTemplate, tuple[str, bool], float],
) -> tuple[str, str | None, list[float]]:
    """A terrain file's text with its class met, or None (then it is left out), as
    :func:`calibrate` does: a hazard is the least ``scale`` from 40 % of the template's
    that reaches |LLT| 0.8 (15 % more a run), a benign run that reaches 0.5 is scaled by
    0.7. An impact must be the hazard: its open loop stays below 0.5 until the impact;
    the tag records the impact time of the file's own run."""
    cls, base, vehicle, sign = job
    t = base.mirrored(sign).scaled(0.4 if cls == "hazardous" else 1.0)
    tries, note = [], ""
    for _ in range(16 if cls == "hazardous" else 6):
        try:
            data = open_loop_apart(terrain_text(t, vehicle))
        except RuntimeError as err:  # a run that fails (the plant diverged) leaves the case out
            print(f"{base.name} on {vehicle}: the run failed ({str(err).splitlines()[0]})", flush=True)
            return cls, None, tries
        llt = peak_llt(data)
        tries.append(llt)
        if cls == "hazardous" and llt >= HAZARD:
            break
        if cls == "benign" and llt < BENIGN_MAX:
            break
        t = t.scaled(1.15 if cls == "hazardous" else 0.7)
    else:
        return cls, None, tries
    tag = f'{{terrain = true, hazard = "{t.hazard}"'
    if t.obstacles:
        when = impact_time(t, vehicle, data)
        if math.isnan(when):
            return cls, None, tries
        before = np.abs(data["plant.LLT"][data["time"] < when])
        if t.hazard == "impact" and len(before) and before.max() >= BENIGN_MAX:
            return cls, None, [*tries, float(before.max())]  # the hazard is not the impact's
        tag += f", impact_time = {when:.2f}"
        note = f"\nthe first wheel meets the first obstacle at {when:.2f} s"
    ok = f"open loop (plant + WSM): max |LLT| = {tries[-1]:.3f}"
    if len(tries) > 1:
        before_runs = ", ".join(f"{x:.3f}" for x in tries[:-1])
        ok += f"\nafter {len(tries) - 1} run(s) of less {t.scale}, max |LLT| {before_runs}"
    return cls, terrain_text(t, vehicle, f"{cls}: {ok}{note}", tag + "}"), tries


def terrain_jobs() -> list[tuple[str, str, tuple[str, TerrainTemplate, tuple[str, bool], float]]]:
    out = []
    for cls, templates in (("hazardous", TERRAIN_HAZARDOUS), ("benign", TERRAIN_BENIGN)):
        for i, t in enumerate(templates):
            for j, vehicle in enumerate(VEHICLES):
                sign = 1.0 if (i + j) % 2 == 0 else -1.0
                name = f"{t.name}_{vehicle[0].lower()}_{'pilot' if vehicle[1] else 'nopilot'}"
                out.append((cls, name, (cls, t, vehicle, sign)))
    return out


def jobs() -> list[tuple[str, str, tuple[str, Template, tuple[str, bool], float]]]:
    out = []
    for cls, templates in (("hazardous", HAZARDOUS), ("benign", BENIGN)):
        for i, t in enumerate(templates):
            for j, vehicle in enumerate(VEHICLES):
                sign = 1.0 if (i + j) % 2 == 0 else -1.0
                name = f"{t.name}_{vehicle[0].lower()}_{'pilot' if vehicle[1] else 'nopilot'}"
                out.append((cls, name, (cls, t, vehicle, sign)))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2, help="parallel runs (default 2)")
    which = ap.add_mutually_exclusive_group()
    which.add_argument("--terrain", action="store_true", help="write only the terrain files (terrain_*)")
    which.add_argument("--flat", action="store_true", help="write only the files on flat ground")
    ap.add_argument("--only", nargs="*", default=(), help="write only these files (<class>/<name>)")
    args = ap.parse_args()
    todo = ([] if args.terrain else [(j, calibrate) for j in jobs()]) + (
        [] if args.flat else [(j, calibrate_terrain) for j in terrain_jobs()]
    )
    if args.only:
        todo = [(j, f) for j, f in todo if f"{j[0]}/{j[1]}" in args.only]
    with ProcessPoolExecutor(args.jobs) as pool:
        done = list(pool.map(_call, [(f, j) for (_, _, j), f in todo]))
    for ((cls, name, _), _), (_, text, tries) in zip(todo, done, strict=True):
        folder = FOLDER / cls
        folder.mkdir(exist_ok=True)
        (folder / f"{name}.toml").unlink(missing_ok=True)
        if text is None:
            print(f"{cls:9s} {name:28s} LEFT OUT: class not met ({', '.join(f'{x:.3f}' for x in tries)})")
            continue
        (folder / f"{name}.toml").write_text(text)
        print(f"{cls:9s} {name:28s} max |LLT| {tries[-1]:.3f} ({len(tries)} run(s))")


def _call(job):
    """``job``'s function on its arguments (a pool maps one function)."""
    function, args = job
    return function(args)


if __name__ == "__main__":
    main()
