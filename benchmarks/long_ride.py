"""The ten-minute ride: four vehicles through the master, each for 600 s, once (CI runs it).

Usage (about 4 minutes on 2 idle cores; ``python3 dev.py ride`` runs it in the project env)::

    .venv/bin/python benchmarks/long_ride.py [--jobs 2] [--out results/long_ride] [--only ISM,SISM+pilot]
    .venv/bin/python benchmarks/long_ride.py --write-scenario   # regenerate the ride's scenario
    .venv/bin/python benchmarks/long_ride.py --ground rough     # the rough ride (below)

The ride is ``scenarios/vehicle_tests/ten_minute_ride.toml``: straights at 1, 2, 4, 6, 8,
10 and 7 m/s, a 10 deg bank of the ground (the ``tilt`` input, 0.5 deg/s) driven at 2 m/s,
steady circles both ways at 4-6 m/s, three sine slaloms and a stop, all below about 0.2 g
of lateral acceleration (a ride, not a stability test). Its input tables are written by
:func:`programme` here (``--write-scenario``), so the segments stay readable and the
expectations (speed bands over every steady segment) follow the tables. The four vehicles
(ISM and SISM, each without and with the pilot) are the grid of
``scenarios/campaigns/ten_minute_ride.toml`` over that scenario; ``atvsim campaign run``
runs the same four.

Each vehicle runs through ``atvsim.scenario.run_scenario`` (the plant FMU in the master,
as ``atvsim run`` does), in its own process, ``--jobs`` at a time (the SISM first: its
0.5 ms internal step makes it the slowest). Reported per vehicle: whether the run
reached 600 s, wall and CPU time, real-time factor (simulated s per wall s), rollover,
max |LLT|, max |lateral acceleration|, lifted wheels, the FMU's warnings, the scenario's
expectations, and the error of a run that failed (a diverged plant: the time of the
failed step and the plant's message; Newton's statistics are not visible through the
FMU). Exit status 1 if any vehicle did not complete the ride or failed an expectation.
Each run's recorded series, ``long_ride.md`` and ``long_ride.json`` go to ``--out``
(``results/`` is not tracked by git).

**The rough ride** (``--ground rough``): the same programme, ten-bank section included (the
side slope), over ISO 8608 class C roughness (seed 1) everywhere the ride goes
(``ROUGH_GROUND``), into ``results/long_ride_rough``. A vehicle passes when it reaches
600 s without a rollover; the flat ride's other expectations (no wheel lift, the LLT and
speed bands) are reported, not required, since rough ground lifts wheels for a moment.
The seat's vertical acceleration (``plant.seat_acc_z``) is reported: its RMS and its
largest magnitude.

**The device on the ride** (``--device [--seeds 5] [--preset automotive]``): each vehicle's
ride through ``plant+wsm+controller``, the plant read through the sensors (the preset,
default automotive, once per seed: seeds 0 .. N-1, or ``--seeds 0,3,7``) and the
estimator, into ``results/long_ride_device``. The ride is benign throughout, so the goal
is no alarm and no intervention: reported per ride and per vehicle, alarm episodes (rising
edges of ``wsm.alarm``) and interventions (rising edges of ``controller.intervening``)
per hour of riding, and the time spent in each. A ride passes when it completes without
a rollover, an alarm or an intervention (the speed bands are reported, not required:
the limiter may hold a speed below the rider's). A ride already in ``--out`` (its
``ride.json``) is not run again.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import os
import platform
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

SCENARIO = ROOT / "scenarios" / "vehicle_tests" / "ten_minute_ride.toml"
CAMPAIGN = ROOT / "scenarios" / "campaigns" / "ten_minute_ride.toml"
STOP = 600.0  # [s]
ACCEL = 0.5  # speed ramps [m/s^2]
STEER_RAMP = 2.0  # steering ramps into and out of a circle [s]
TILT_RATE = 0.5  # [deg/s]
SLALOM_POINTS = 12  # table points per slalom period (linear between them)
WHEELBASE = 1.25  # the paper's L [m]: the kinematic lateral acceleration v^2 delta / L
LLT_LIMIT = 0.75  # the ride's bound on |LLT| (an expectation)
#: the rough ride's ground (--ground rough): ISO 8608 class C wherever the ride goes
ROUGH_GROUND = {"terrain": {"kind": "iso8608", "class": "C", "seed": 1, "length": 10000.0}}
RECORDED = (
    *("plant.LLT", "plant.speed", "plant.steering_angle", "plant.lateral_acceleration", "plant.roll"),
    *("plant.yaw_rate", "plant.yaw", "plant.x", "plant.y", "plant.cross_slope", "plant.rollover"),
    "plant.lifted_*",
)
AY_LIMIT = 0.3 * 9.81  # the ride's bound on |a_y| [m/s^2] (an expectation)
DEVICE_SYSTEM = "plant+wsm+controller"  #: --device: the plant through the sensors and the estimator
DEVICE_RECORDED = ("wsm.alarm", "wsm.llt", "controller.intervening", "controller.v_max")


# ------------------------------------------------------------------ the programme


@dataclass(frozen=True)
class Segment:
    """One part of the ride: [start, end] [s], what happens, the reference speed [m/s]."""

    start: float
    end: float
    what: str
    speed: float
    steady: bool  # constant speed reference and steering: its speed is checked


@dataclass
class Programme:
    """Piecewise linear input tables, built segment by segment; each call advances ``t``.

    A change appends the table's current value at ``t`` and its new value at the change's
    end; a table without a point in between holds its value (linear between equal points).
    """

    t: float = 0.0
    speed: list[tuple[float, float]] = field(default_factory=lambda: [(0.0, 0.0)])  # [m/s]
    steering: list[tuple[float, float]] = field(default_factory=lambda: [(0.0, 0.0)])  # [deg]
    tilt: list[tuple[float, float]] = field(default_factory=lambda: [(0.0, 0.0)])  # [deg]
    segments: list[Segment] = field(default_factory=list)
    peak_ay: float = 0.0  # the largest kinematic lateral acceleration v^2 delta / L [m/s^2]

    @staticmethod
    def _to(table: list[tuple[float, float]], t0: float, t1: float, value: float) -> None:
        for point in ((t0, table[-1][1]), (t1, value)):
            if point != table[-1]:
                table.append(point)

    def _turn(self, deg: float) -> None:
        self.peak_ay = max(self.peak_ay, self.speed[-1][1] ** 2 * math.radians(abs(deg)) / WHEELBASE)

    def _segment(self, seconds: float, what: str, steady: bool = False) -> None:
        self.segments.append(Segment(self.t, self.t + seconds, what, self.speed[-1][1], steady))
        self.t += seconds

    def hold(self, seconds: float, what: str) -> Programme:
        """Keep every input for ``seconds``: a steady segment (merged into a like one before)."""
        last = self.segments[-1] if self.segments else None
        if last is not None and last.steady and last.what == what and last.end == self.t:
            self.segments[-1] = Segment(last.start, self.t + seconds, what, last.speed, True)
            self.t += seconds
        else:
            self._segment(seconds, what, steady=True)
        return self

    def speed_to(self, v: float) -> Programme:
        """Ramp the reference speed to ``v`` [m/s] at :data:`ACCEL` (nothing if it is ``v``)."""
        if v == self.speed[-1][1]:
            return self
        seconds = abs(v - self.speed[-1][1]) / ACCEL
        self._to(self.speed, self.t, self.t + seconds, v)
        self._segment(seconds, f"speed {self.speed[-2][1]:g} -> {v:g} m/s")
        return self

    def steer_to(self, deg: float) -> Programme:
        """Ramp the steering to ``deg`` [deg] in :data:`STEER_RAMP` s."""
        self._to(self.steering, self.t, self.t + STEER_RAMP, deg)
        self._turn(deg)
        self._segment(STEER_RAMP, f"steering -> {deg:g} deg")
        return self

    def tilt_to(self, deg: float) -> Programme:
        """Tilt the ground to ``deg`` [deg] (left side up) at :data:`TILT_RATE`."""
        seconds = abs(deg - self.tilt[-1][1]) / TILT_RATE
        self._to(self.tilt, self.t, self.t + seconds, deg)
        self._segment(seconds, f"ground tilt -> {deg:g} deg")
        return self

    def slalom(self, amplitude: float, period: float, periods: int) -> Programme:
        """Sine steering of ``amplitude`` [deg] and ``period`` [s], sampled 12 times a period."""
        for i in range(SLALOM_POINTS * periods + 1):
            point = (
                round(self.t + i * period / SLALOM_POINTS, 6),
                round(amplitude * math.sin(2 * math.pi * i / SLALOM_POINTS), 4) + 0.0,  # no -0
            )
            if point != self.steering[-1]:
                self.steering.append(point)
        self._turn(amplitude)
        self._segment(period * periods, f"slalom {amplitude:g} deg, period {period:g} s, x{periods}")
        return self


def programme() -> Programme:
    """The ride: straights, a bank, circles and slaloms, within 0.2 g; 600 s."""
    p = Programme()
    p.hold(5, "at rest")
    for v in (1, 2):
        p.speed_to(v).hold(20, f"straight at {v} m/s")
    p.tilt_to(10).hold(20, "straight at 2 m/s across a 10 deg bank").tilt_to(0)
    for v in (4, 6, 8, 10):
        p.speed_to(v).hold(20, f"straight at {v} m/s")
    p.speed_to(5).hold(3, "straight at 5 m/s")
    for v, deg, seconds in ((5, 4, 30), (4, 6, 25)):
        p.speed_to(v).hold(2, f"straight at {v} m/s")
        for side in (1, -1):
            p.steer_to(side * deg).hold(seconds, f"circle at {v} m/s, {side * deg} deg")
            p.steer_to(0).hold(3, f"straight at {v} m/s")
    p.speed_to(6).hold(3, "straight at 6 m/s")
    p.steer_to(3).hold(25, "circle at 6 m/s, 3 deg").steer_to(0).hold(4, "straight at 6 m/s")
    for v, amplitude, period, periods in ((5, 4, 3.0, 10), (6, 3, 3.6, 8), (4, 6, 3.0, 10)):
        p.speed_to(v).hold(3, f"straight at {v} m/s")
        p.slalom(amplitude, period, periods).hold(3, f"straight at {v} m/s")
    p.speed_to(7)
    p.hold(STOP - 7 / ACCEL - 16 - p.t, "straight at 7 m/s").speed_to(0).hold(16, "at rest")
    return p


def _array(values: list[float] | list[str], indent: str = "  ", width: int = 100) -> str:
    items = [f"{v:g}" if isinstance(v, float | int) else f'"{v}"' for v in values]
    lines, line = [], indent
    for item in items:
        if len(line) + len(item) + 2 > width:
            lines.append(line.rstrip())
            line = indent
        line += item + ", "
    lines.append(line.rstrip(", "))
    return "[\n" + "\n".join(lines) + ",\n]"


def _table(name: str, points: list[tuple[float, float]], unit: str = "si") -> str:
    t, v = zip(*points, strict=True)
    lines = [f"[inputs.{name}]", 'kind = "table"', *(['unit = "deg"'] if unit == "deg" else [])]
    return "\n".join([*lines, f"times = {_array(list(t))}", f"values = {_array(list(v))}", ""])


def _expectations(p: Programme) -> str:
    out = [
        '[[expect]]\nkind = "no_rollover"\n',
        f'[[expect]]\nkind = "max_abs_below"\nname = "|LLT| < {LLT_LIMIT:g} over the whole ride"\n'
        f'variable = "plant.LLT"\nbelow = {LLT_LIMIT}\n',
        f'[[expect]]\nkind = "max_abs_below"\nname = "a ride: |lateral acceleration| < 0.3 g"\n'
        f'variable = "plant.lateral_acceleration"\nbelow = {AY_LIMIT:.4g}\nstart = 1.0\n',
    ]
    out += [
        f'[[expect]]\nkind = "no_alarm"\nname = "all four wheels stay on the ground ({w})"\n'
        f'variable = "plant.lifted_{w}"\n'
        for w in ("FL", "FR", "RL", "RR")
    ]
    for s in p.segments:
        if s.steady and s.end - s.start >= 10 and s.speed > 0:
            tol = 0.05 * s.speed + 0.1
            out.append(
                f'[[expect]]\nkind = "band"\nname = "{s.what}: speed within {tol:.2g} m/s"\n'
                f'variable = "plant.speed"\nmin = {s.speed - tol:.4g}\nmax = {s.speed + tol:.4g}\n'
                f"start = {s.start + 5:g}\nend = {s.end:g}\n"
            )
    out.append(
        '[[expect]]\nkind = "final_below"\nname = "at rest at the end"\n'
        'variable = "plant.speed"\nbelow = 0.2\n'
    )
    return "\n".join(out)


def scenario_text(p: Programme) -> str:
    """The ride's scenario file, with the programme's segments as its header."""
    if abs(p.t - STOP) > 1e-9:
        raise ValueError(f"the programme lasts {p.t} s, not {STOP} s")
    header = [
        "# The ten-minute ride: a long, varied ride that every vehicle completes (no rollover,",
        "# no divergence). GENERATED by `python benchmarks/long_ride.py --write-scenario` from its",
        "# programme(): edit it there. benchmarks/long_ride.py runs it for the ISM and the SISM,",
        "# each without and with the pilot (scenarios/campaigns/ten_minute_ride.toml).",
        f"# Speed ramps at {ACCEL:g} m/s^2, steering ramps in {STEER_RAMP:g} s, ground tilt at"
        f" {TILT_RATE:g} deg/s;",
        f"# slaloms sampled {SLALOM_POINTS} points a period (linear between).",
        f"# Kinematic lateral acceleration v^2 delta / L (L = {WHEELBASE:g} m) at most {p.peak_ay:.2f} m/s^2"
        f" ({p.peak_ay / 9.81:.2f} g).",
        "# The bank: the tilt input turns the ground about the world x axis, along which the",
        "# vehicle still heads, so it drives across the slope (cross_slope = tilt).",
        f"# Expectations: no rollover, no wheel lift, |LLT| < {LLT_LIMIT:g}, |a_y| < 0.3 g, the speed",
        "# within 5 % + 0.1 m/s of its reference over every steady segment of 10 s or more (from",
        "# its 5th second), at rest at the end. Whether the ride reaches 600 s the benchmark checks.",
        "#",
        "#   start    end  segment",
    ]
    header += [f"# {s.start:7.1f} {s.end:6.1f}  {s.what}" for s in p.segments]
    body = [
        'description = "Ten-minute ride: straights 1-10 m/s, a bank, circles, slaloms"',
        'system = "plant"',
        f"stop = {STOP}",
        "",
        "[vehicle]",
        'morphology = "ISM"',
        "pilot = false",
        "",
        "[ground]",
        "mu = 1.0",
        "",
        _table("speed", p.speed),
        _table("steering", p.steering, "deg"),
        _table("tilt", p.tilt, "deg"),
        "[outputs]",
        f"variables = {_array(list(RECORDED), width=96)}",
        "interval = 0.05",
        "",
        _expectations(p),
    ]
    return "\n".join([*header, "", *body])


def write_scenario() -> Path:
    """Write the ride's scenario file from :func:`programme`."""
    SCENARIO.write_text(scenario_text(programme()), encoding="utf-8")
    return SCENARIO


# ------------------------------------------------------------------ running it


@dataclass(frozen=True)
class RideResult:
    """One vehicle's ride. Times in s; ``error``: the message of a run that failed."""

    vehicle: str
    completed: bool
    status: str
    end_time: float
    wall_s: float
    cpu_s: float
    rollover: bool
    max_llt: float
    max_llt_time: float
    max_ay: float
    lifted: tuple[str, ...]
    warnings: int
    expectations_failed: tuple[str, ...]
    error: str = ""
    seat_rms: float = math.nan  #: RMS of the seat's vertical acceleration [m/s^2] (rough ride)
    seat_max: float = math.nan  #: its largest magnitude [m/s^2]
    rough: bool = False
    seed: int | None = None  #: the sensors' seed of a ride through the device (--device)
    alarm_episodes: int = 0  #: rising edges of wsm.alarm (--device)
    alarm_s: float = 0.0  #: time with the alarm raised [s]
    interventions: int = 0  #: rising edges of controller.intervening (--device)
    intervening_s: float = 0.0  #: time intervening [s]
    first_alarm: float = math.nan  #: [s]
    first_intervention: float = math.nan  #: [s]

    @property
    def device(self) -> bool:
        return self.seed is not None

    @property
    def rtf(self) -> float:
        """Real-time factor: simulated s per wall s."""
        return self.end_time / self.wall_s if self.wall_s > 0 else math.nan

    @classmethod
    def broken(cls, vehicle: str, error: str) -> RideResult:
        """A ride that produced no result at all (its process raised or died)."""
        nan = math.nan
        return cls(vehicle, False, "error", nan, nan, nan, False, nan, nan, nan, (), 0, (), error)

    @property
    def ok(self) -> bool:
        """Passed: completed, no error; on the flat ride every expectation met, on the rough
        ride no rollover (rough ground lifts wheels for a moment), through the device no
        rollover, no alarm and no intervention."""
        if self.device:
            return (
                self.completed
                and not self.rollover
                and not self.error
                and not self.alarm_episodes + self.interventions
            )
        if self.rough:
            return self.completed and not self.rollover and not self.error
        return self.completed and not self.expectations_failed and not self.error


def vehicle_name(doc: dict[str, Any]) -> str:
    veh = doc.get("vehicle", {})
    return f"{veh.get('morphology', 'ISM')}{'+pilot' if veh.get('pilot') else ''}"


def ride_folder(doc: dict[str, Any]) -> str:
    """The folder of a ride's results under ``--out``: the vehicle, and its seed through the device."""
    seed = doc.get("sensors", {}).get("seed") if doc.get("system") == DEVICE_SYSTEM else None
    return vehicle_name(doc).replace("+", "_") + ("" if seed is None else f"_seed{seed}")


def _device(doc: dict[str, Any], preset: str, seed: int) -> dict[str, Any]:
    """The ride through the device (DEVICE_SYSTEM) on ``preset`` and ``seed``, recording the
    alarm and the controller's intervening at the WSM's rate."""
    outputs = dict(doc.get("outputs", {}))
    outputs["variables"] = [*outputs.get("variables", []), *DEVICE_RECORDED]
    outputs["interval"] = 0.02  # the WSM's and the controller's step: no episode falls between samples
    return {**doc, "system": DEVICE_SYSTEM, "sensors": {"preset": preset, "seed": seed}, "outputs": outputs}


def _episodes(x: Any) -> int:
    """Rising edges of a recorded Boolean (one if it starts raised)."""
    import numpy as np

    on = np.asarray(x, dtype=float) > 0.5
    return int(on[:1].sum()) + int(np.sum(on[1:] & ~on[:-1]))


def vehicles() -> list[dict[str, Any]]:
    """The four resolved scenarios of the ride's campaign, the slowest (SISM) first."""
    from atvsim.campaign import load_campaign, resolve_runs
    from atvsim.scenario import read_document

    spec = load_campaign(CAMPAIGN)
    docs = [run.scenario for run in resolve_runs(spec, read_document(spec.base))]
    return sorted(docs, key=lambda d: (d["vehicle"]["morphology"] != "SISM", not d["vehicle"]["pilot"]))


def ride(doc: dict[str, Any], outdir: Path | None) -> RideResult:
    """Run one vehicle's ride through the master (in this process) and summarise it."""
    import numpy as np

    from atvsim.expectations import evaluate
    from atvsim.scenario import parse_scenario, run_scenario
    from cosim.errors import CosimError
    from cosim.observers import EventKind

    name = vehicle_name(doc)
    wall0, cpu0 = time.perf_counter(), time.process_time()
    error = ""
    try:
        scenario = parse_scenario(doc)
        result = run_scenario(scenario, outdir / ride_folder(doc) if outdir else None)
    except CosimError as err:
        result = getattr(err, "result", None)
        error = str(err)
        if result is None:
            raise
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    data = result.data
    seat = np.asarray(data.get("plant.seat_acc_z", [math.nan]), dtype=float)
    llt = np.abs(np.asarray(data.get("plant.LLT", [0.0]), dtype=float))
    i = int(np.argmax(llt))
    failed = tuple(f"{o.name}: {o.message}" for o in evaluate(scenario.expect, data) if not o.passed)
    return RideResult(
        vehicle=name,
        completed=result.status.value == "completed" and abs(result.end_time - float(doc["stop"])) < 1e-6,
        status=result.status.value,
        end_time=float(result.end_time),
        wall_s=wall,
        cpu_s=cpu,
        rollover=bool(np.any(np.asarray(data.get("plant.rollover", [0.0])) > 0.5)),
        max_llt=float(llt[i]),
        max_llt_time=float(np.asarray(data["time"])[i]) if len(data.get("time", ())) else math.nan,
        max_ay=float(np.max(np.abs(np.asarray(data.get("plant.lateral_acceleration", [0.0]))))),
        lifted=tuple(
            w
            for w in ("FL", "FR", "RL", "RR")
            if np.any(np.asarray(data.get(f"plant.lifted_{w}", [0])) > 0.5)
        ),
        warnings=sum(e.kind is EventKind.WARNING for e in result.events),
        expectations_failed=failed,
        error=error,
        seat_rms=float(np.sqrt(np.mean(seat**2))),
        seat_max=float(np.max(np.abs(seat))),
        rough="terrain" in doc.get("ground", {}),
        **_device_measures(doc, data),
    )


def _device_measures(doc: dict[str, Any], data: dict[str, Any]) -> dict[str, Any]:
    """A ride through the device: its seed, alarm episodes and interventions ({} otherwise)."""
    import numpy as np

    if doc.get("system") != DEVICE_SYSTEM:
        return {}
    t = np.asarray(data["time"], dtype=float)
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    out: dict[str, Any] = {"seed": int(doc["sensors"]["seed"])}
    for key, var in (("alarm", "wsm.alarm"), ("intervention", "controller.intervening")):
        on = np.asarray(data[var], dtype=float) > 0.5
        out["alarm_episodes" if key == "alarm" else "interventions"] = _episodes(on)
        out["alarm_s" if key == "alarm" else "intervening_s"] = float(np.sum(on) * dt)
        out[f"first_{key}"] = float(t[np.argmax(on)]) if on.any() else math.nan
    return out


def _rough(doc: dict[str, Any]) -> dict[str, Any]:
    """The ride's scenario over ROUGH_GROUND, recording the seat's vertical acceleration."""
    out = {**doc, "ground": {**doc.get("ground", {}), **ROUGH_GROUND}}
    outputs = dict(doc.get("outputs", {}))
    outputs["variables"] = [*outputs.get("variables", []), "plant.seat_acc_z"]
    out["outputs"] = outputs
    return out


def _ride_in_child(doc: dict[str, Any], outdir: Path | None) -> RideResult:
    import warnings

    warnings.simplefilter("ignore", DeprecationWarning)
    saved = outdir / ride_folder(doc) / "ride.json" if outdir and doc.get("system") == DEVICE_SYSTEM else None
    if saved is not None and saved.is_file():  # a ride through the device done before: resume
        fields = json.loads(saved.read_text(encoding="utf-8"))
        fields["lifted"], fields["expectations_failed"] = (
            tuple(fields["lifted"]),
            tuple(fields["expectations_failed"]),
        )
        return RideResult(**fields)
    r = ride(doc, outdir)
    if saved is not None:
        saved.parent.mkdir(parents=True, exist_ok=True)
        saved.write_text(json.dumps(asdict(r), indent=1), encoding="utf-8")
    return r


def run_all(docs: list[dict[str, Any]], jobs: int, outdir: Path | None) -> tuple[list[RideResult], float]:
    """Every vehicle's ride, ``jobs`` processes at a time; (results, total wall [s])."""
    from fmus.catalog import standard_fmu

    standard_fmu("plant")  # build the FMU once, before the workers look for it
    wall0 = time.perf_counter()
    with ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
        futures = [pool.submit(_ride_in_child, doc, outdir) for doc in docs]
        results = []
        for doc, fut in zip(docs, futures, strict=True):
            try:
                r = fut.result()
            except Exception as err:  # a bug, or a worker that died: report it with the others
                r = RideResult.broken(vehicle_name(doc), f"{type(err).__name__}: {err}")
                if doc.get("system") == DEVICE_SYSTEM:
                    r = replace(r, seed=int(doc["sensors"]["seed"]))
            results.append(r)
            seed = "" if r.seed is None else f" seed {r.seed}"
            device = f", {r.alarm_episodes} alarms, {r.interventions} interventions" if r.device else ""
            print(
                f"  {r.vehicle}{seed}: {r.status} at t = {r.end_time:g} s, {r.wall_s:.0f} s wall{device}",
                flush=True,
            )
    return results, time.perf_counter() - wall0


def report(results: list[RideResult], total_wall: float, jobs: int) -> str:
    """The Markdown table of the rides, with the machine and the total wall time."""
    lines = [
        f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs; "
        f"Python {platform.python_version()}. {len(results)} vehicles, {jobs} at a time.",
        "",
        "| vehicle | completed | end [s] | wall [s] | CPU [s] | RT factor | rollover | max \\|LLT\\| (at [s])"
        " | max \\|a_y\\| [m/s²] | wheels lifted | FMU warnings | expectations failed |",
        "|---|---|---:|---:|---:|---:|---|---:|---:|---|---:|---:|",
    ]
    rough = any(r.rough for r in results)
    if rough:
        lines[2] += r" seat a_z RMS [m/s²] | seat \|a_z\| max [m/s²] |"
        lines[3] += "---:|---:|"
    for r in results:
        lines.append(
            f"| {r.vehicle} | {'yes' if r.completed else '**no**'} | {r.end_time:.2f} | {r.wall_s:.0f} "
            f"| {r.cpu_s:.0f} | {r.rtf:.1f}x | {'**yes**' if r.rollover else 'no'} "
            f"| {r.max_llt:.3f} ({r.max_llt_time:.1f}) | {r.max_ay:.2f} | {', '.join(r.lifted) or 'none'} "
            f"| {r.warnings} "
            f"| {len(r.expectations_failed)} |" + (f" {r.seat_rms:.2f} | {r.seat_max:.2f} |" if rough else "")
        )
    ran = [r for r in results if math.isfinite(r.wall_s)]
    cpu, wall = sum(r.cpu_s for r in ran), sum(r.wall_s for r in ran) or math.nan
    lines += [
        "",
        f"Total wall time: {total_wall:.0f} s. CPU / wall of the rides: {cpu / wall:.2f} (below about 0.9 the"
        f" rides waited for a core: other processes ran); load average {os.getloadavg()[0]:.1f}.",
    ]
    for r in results:
        for msg in ([r.error] if r.error else []) + list(r.expectations_failed):
            lines.append(f"- {r.vehicle}{'' if r.seed is None else f' (seed {r.seed})'}: {msg}")
    if any(r.device for r in results):
        lines += ["", *device_report(results)]
    return "\n".join(lines) + "\n"


def device_report(results: list[RideResult]) -> list[str]:
    """The rides through the device: per ride, then per vehicle per hour of riding."""
    lines = [
        "Through the device (alarm episodes: rising edges of wsm.alarm; interventions: of"
        " controller.intervening):",
        "",
        "| vehicle | seed | completed | alarm episodes | alarm [s] | first alarm [s] | interventions"
        " | intervening [s] | first intervention [s] |",
        "|---|---:|---|---:|---:|---:|---:|---:|---:|",
    ]
    for r in results:
        lines.append(
            f"| {r.vehicle} | {r.seed} | {'yes' if r.completed else '**no**'} | {r.alarm_episodes} "
            f"| {r.alarm_s:.2f} | {_t(r.first_alarm)} | {r.interventions} | {r.intervening_s:.2f} "
            f"| {_t(r.first_intervention)} |"
        )
    lines += [
        "",
        "| vehicle | rides | hours ridden | alarm episodes | per hour | interventions | per hour |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for vehicle in dict.fromkeys(r.vehicle for r in results):
        mine = [r for r in results if r.vehicle == vehicle]
        hours = sum(r.end_time for r in mine if math.isfinite(r.end_time)) / 3600.0
        alarms, interventions = sum(r.alarm_episodes for r in mine), sum(r.interventions for r in mine)
        per_hour = [n / hours if hours else math.nan for n in (alarms, interventions)]
        lines.append(
            f"| {vehicle} | {len(mine)} | {hours:.3f} | {alarms} | {per_hour[0]:.1f} "
            f"| {interventions} | {per_hour[1]:.1f} |"
        )
    return lines


def _t(x: float) -> str:
    return "" if math.isnan(x) else f"{x:.2f}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1), help="processes (default 2)")
    parser.add_argument(
        "--out",
        type=Path,
        default=ROOT / "results" / "long_ride",
        help="results folder (default results/long_ride)",
    )
    parser.add_argument("--only", help="comma-separated vehicles to run (ISM, ISM+pilot, SISM, SISM+pilot)")
    parser.add_argument("--write-scenario", action="store_true", help="regenerate the scenario and stop")
    parser.add_argument(
        "--ground",
        choices=("flat", "rough"),
        default="flat",
        help="rough: over ISO 8608 class C (ROUGH_GROUND), into results/long_ride_rough by default",
    )
    parser.add_argument(
        "--device",
        action="store_true",
        help=f"through {DEVICE_SYSTEM}: the sensors, the estimator, the WSM and the controller",
    )
    parser.add_argument("--seeds", default="5", help="with --device: N (seeds 0..N-1) or a,b,c (default 5)")
    parser.add_argument("--preset", default="automotive", help="with --device: the sensor preset")
    args = parser.parse_args()
    if args.write_scenario:
        print(f"wrote {write_scenario()}")
        return 0
    docs = [d for d in vehicles() if args.only is None or vehicle_name(d) in args.only.split(",")]
    if args.ground == "rough":
        docs = [_rough(d) for d in docs]
        if args.out == ROOT / "results" / "long_ride":
            args.out = ROOT / "results" / "long_ride_rough"
    if not docs:
        parser.error(f"--only {args.only}: no such vehicle (ISM, ISM+pilot, SISM, SISM+pilot)")
    if args.device:
        from atvsim.evaluation import parse_seeds

        try:
            seeds = parse_seeds(args.seeds)
        except ValueError as err:
            parser.error(str(err))
        docs = [_device(d, args.preset, seed) for d in docs for seed in seeds]
        if args.out == ROOT / "results" / "long_ride":
            args.out = ROOT / "results" / "long_ride_device"
    print(
        f"ten-minute ride ({SCENARIO.relative_to(ROOT)}), {len(docs)} rides, {args.jobs} at a time",
        flush=True,
    )
    results, total = run_all(docs, args.jobs, args.out)
    text = report(results, total, args.jobs)
    print(text)
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "long_ride.md").write_text(text, encoding="utf-8")
        payload = {
            "total_wall_s": total,
            "jobs": args.jobs,
            "rides": [asdict(r) | {"rtf": r.rtf} for r in results],
        }
        (args.out / "long_ride.json").write_text(json.dumps(payload, indent=2), encoding="utf-8")
    return 0 if all(r.ok for r in results) else 1


if __name__ == "__main__":
    raise SystemExit(main())
