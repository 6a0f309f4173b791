"""The bump-on-a-slope study (issue 24 §3) over campaigns: the smallest bump that rolls each
vehicle over.

Reads finished campaigns whose runs sweep the vehicle (``vehicle.morphology``,
``vehicle.pilot``) and the bump's length and height (``ground.bump.0.length``,
``ground.bump.0.height``) over one base scenario (``scenarios/campaigns/bump_on_slope.toml``
and its refinement), each with the metrics ``rolled`` (max of ``plant.rollover``),
``llt_max``, ``roll_max`` (max |LLT|, max |roll| [rad]) and ``speed_max`` [m/s], and gives:

- per vehicle and bump length, the smallest height whose run the plant declared a
  rollover (on natural ground: one side lifted for ``Solver.lift_duration``, or the roll
  past ``Solver.tipping_roll``), the largest height below it that did not roll over, the
  heights above it that did not, and the heights whose run failed or met a non-physical
  impulse (the speed past ``IMPULSE_SPEED_FACTOR`` times the reference speed);
- a plot of max |LLT| and max |roll| against the bump's height, one line per vehicle and
  length, the plant's rollovers filled;
- with ``--follow``: each vehicle and length's runs from the smallest rolled-over height
  upwards, run again past the plant's declaration (the plant alone, ``plant_exudyn``,
  no master, so no rollover stop) until one tips, its roll against the ground past
  ``Solver.tipping_roll``: a side lifted for 0.25 s may be a hop the vehicle lands from.

    .venv/bin/python -m atvsim.terrain_study out/campaigns/bump_on_slope out/campaigns/bump_on_slope_refine \\
        [--follow] [--jobs 2] [--plot docs/img/bump_on_slope.png]
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import math
from collections.abc import Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

HEIGHT, LENGTH = "ground.bump.0.height", "ground.bump.0.length"
MORPHOLOGY, PILOT = "vehicle.morphology", "vehicle.pilot"
#: a run whose speed passes this many times the reference speed met a non-physical impulse
IMPULSE_SPEED_FACTOR = 1.5
VEHICLES = ("ISM", "ISM + pilot", "SISM", "SISM + pilot")  #: the order of tables and plots


@dataclass(frozen=True)
class Point:
    """One run of the study.

    Attributes:
        vehicle: ``"ISM"``, ``"ISM + pilot"``, ``"SISM"`` or ``"SISM + pilot"``.
        length, height: the bump's [m].
        status: the run's status in its store (``done``, ``failed``, ``pending``).
        rolled: the plant declared a rollover; None when the run is not done.
        llt_max: max |LLT| [1] (nan when not done).
        roll_max: max |roll| against the ground [rad] (nan when not done).
        speed_max: max speed [m/s] (nan when not done or not recorded).
        parameters: the run's overrides.
    """

    vehicle: str
    length: float
    height: float
    status: str
    rolled: bool | None
    llt_max: float
    roll_max: float
    speed_max: float
    parameters: Mapping[str, Any]


def vehicle_label(parameters: Mapping[str, Any]) -> str:
    """The vehicle of a run's overrides: its morphology, ``+ pilot`` with the pilot."""
    label = str(parameters.get(MORPHOLOGY, "ISM"))
    return f"{label} + pilot" if parameters.get(PILOT, False) else label


def read_points(roots: Sequence[Path]) -> list[Point]:
    """Every run of the campaign directories ``roots`` (a height and length run twice: the
    later directory's run), sorted by vehicle, length and height."""
    from atvsim.report import read_campaign

    by_key: dict[tuple[str, float, float], Point] = {}
    for root in roots:
        for r in read_campaign(Path(root)):
            m, done = r.metrics, r.status == "done"
            p = Point(
                vehicle_label(r.parameters),
                float(r.parameters[LENGTH]),
                float(r.parameters[HEIGHT]),
                r.status,
                bool(m["rolled"]) if done and "rolled" in m else None,
                float(m.get("llt_max", math.nan)) if done else math.nan,
                float(m.get("roll_max", math.nan)) if done else math.nan,
                float(m.get("speed_max", math.nan)) if done else math.nan,
                dict(r.parameters),
            )
            by_key[(p.vehicle, p.length, p.height)] = p
    order = {v: i for i, v in enumerate(VEHICLES)}
    return sorted(
        by_key.values(), key=lambda p: (order.get(p.vehicle, len(order)), p.vehicle, p.length, p.height)
    )


def impulse(p: Point, reference_speed: float) -> bool:
    """Whether the run met a non-physical impulse: its speed past
    ``IMPULSE_SPEED_FACTOR`` times the reference speed [m/s]."""
    return p.speed_max > IMPULSE_SPEED_FACTOR * reference_speed


@dataclass(frozen=True)
class Threshold:
    """The smallest bump of one vehicle and length that the plant declared a rollover.

    Attributes:
        vehicle, length: as in :class:`Point` [m].
        height: the smallest height rolled over [m]; None: none up to ``max_height``.
        below: the largest height below ``height`` (or up to ``max_height``) that did not
            roll over [m]; None: none.
        max_height: the largest height with a result [m]; None: no run has one.
        not_rolled_above: heights above ``height`` that did not roll over [m].
        failed: heights without a result (the run failed, is pending, or met an impulse) [m].
        tipped: the smallest height that tipped when run on (``--follow``) [m]; None: none
            of those run on, or not followed.
        followed: the heights run on past the plant's declaration [m].
    """

    vehicle: str
    length: float
    height: float | None
    below: float | None
    max_height: float | None
    not_rolled_above: tuple[float, ...] = ()
    failed: tuple[float, ...] = ()
    tipped: float | None = None
    followed: tuple[float, ...] = ()


def thresholds(points: Sequence[Point], reference_speed: float) -> list[Threshold]:
    """One :class:`Threshold` per vehicle and length of ``points``, in their order; a run
    that failed or met an impulse (:func:`impulse`) counts as no result."""
    groups: dict[tuple[str, float], list[Point]] = {}
    for p in points:
        groups.setdefault((p.vehicle, p.length), []).append(p)
    out = []
    for (vehicle, length), ps in groups.items():
        ps = sorted(ps, key=lambda p: p.height)
        valid = [p for p in ps if p.rolled is not None and not impulse(p, reference_speed)]
        failed = tuple(p.height for p in ps if p not in valid)
        rolled = [p.height for p in valid if p.rolled]
        height = rolled[0] if rolled else None
        safe = [p.height for p in valid if not p.rolled and (height is None or p.height < height)]
        above = tuple(p.height for p in valid if not p.rolled and height is not None and p.height > height)
        top = valid[-1].height if valid else None
        out.append(Threshold(vehicle, length, height, safe[-1] if safe else None, top, above, failed))
    return out


def _mm(heights: Sequence[float]) -> str:
    return ", ".join(f"{1000 * h:.0f}" for h in heights) or "-"


def threshold_table(ts: Sequence[Threshold]) -> str:
    """The thresholds as a Markdown table, heights in mm."""
    followed = any(t.followed for t in ts)
    head = (
        "| vehicle | bump length [m] | smallest height rolled over [mm] | largest height below it "
        "not rolled over [mm] | heights above it not rolled over [mm] | no result [mm] |"
    )
    rows = [head + (" tipped when run on [mm] |" if followed else ""), "|---|---:|---:|---:|---|---|"]
    rows[1] += "---:|" if followed else ""
    for t in ts:
        first = (
            f"{1000 * t.height:.0f}"
            if t.height is not None
            else "no result"
            if t.max_height is None
            else f"none up to {1000 * t.max_height:.0f}"
        )
        below = f"{1000 * t.below:.0f}" if t.below is not None else "-"
        above, failed = _mm(t.not_rolled_above), _mm(t.failed)
        row = f"| {t.vehicle} | {t.length:g} | {first} | {below} | {above} | {failed} |"
        if followed:
            tip = f"{1000 * t.tipped:.0f}" if t.tipped is not None else f"none of {_mm(t.followed) or '-'}"
            row += f" {tip} |"
        rows.append(row)
    return "\n".join(rows) + "\n"


def plot_study(
    points: Sequence[Point],
    path: Path,
    reference_speed: float,
    anchor: float | None = 0.1,
    follows: Mapping[tuple[str, float], Sequence[FollowThrough]] | None = None,
    tipping_roll: float | None = None,
) -> Path:
    """Max |LLT| and max |roll| [deg] against the bump's height [mm], one line per vehicle
    (colour) and length (line style); filled markers where the plant declared a rollover,
    open where not; runs without a result left out. ``anchor`` [m]: a vertical line (Hicks
    et al.'s ~100 mm), None for none. ``follows`` (:func:`follow_thresholds`): a star at
    each run that tipped when run on, at its max |roll|; ``tipping_roll`` [rad]: a
    horizontal line there."""
    from atvsim.plotting import pyplot, save_png

    plt = pyplot()
    colours = dict(zip(VEHICLES, ("tab:blue", "tab:cyan", "tab:red", "tab:orange"), strict=True))
    lengths = sorted({p.length for p in points})
    styles = dict(zip(lengths, ("-", "--", ":", "-."), strict=False))
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.8))
    groups: dict[tuple[str, float], list[Point]] = {}
    for p in points:
        if p.rolled is not None and not impulse(p, reference_speed):
            groups.setdefault((p.vehicle, p.length), []).append(p)
    for (vehicle, length), ps in groups.items():
        ps.sort(key=lambda p: p.height)
        h = np.array([1000 * p.height for p in ps])
        colour, style = colours.get(vehicle, "k"), styles.get(length, "-")
        for ax, values in ((a1, [p.llt_max for p in ps]), (a2, [math.degrees(p.roll_max) for p in ps])):
            v = np.array(values)
            ax.plot(h, v, style, color=colour, lw=1.2, label=f"{vehicle}, {length:g} m")
            rolled = np.array([bool(p.rolled) for p in ps])
            ax.plot(h[rolled], v[rolled], "o", color=colour, ms=4)
            ax.plot(h[~rolled], v[~rolled], "o", mfc="none", color=colour, ms=4)
        for f in (follows or {}).get((vehicle, length), ()):
            if f.tipped is not None:
                a2.plot(1000 * f.height, math.degrees(f.roll_max), "*", color=colour, ms=10, mec="k", mew=0.5)
    for ax, label in ((a1, "max |LLT| [-]"), (a2, "max |roll| against the ground [deg]")):
        if anchor is not None:
            ax.axvline(1000 * anchor, color="grey", ls="--", lw=0.8)
        ax.axvspan(50, 200, color="grey", alpha=0.08)
        ax.set_xlabel("bump height [mm]")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    title = "roll up to the plant's declaration (the run stops there)"
    if tipping_roll is not None:
        a2.axhline(math.degrees(tipping_roll), color="k", ls=":", lw=0.8)
        title += (
            f";\nstars: run on, the smallest height whose roll passes {math.degrees(tipping_roll):.1f} deg"
        )
    a1.set_title(
        "filled: the plant declared a rollover; dashed: Hicks et al. (2018), ~100 mm; shaded: 50-200 mm",
        fontsize=8,
    )
    a2.set_title(title, fontsize=8)
    a2.legend(fontsize=6, ncol=2)
    fig.tight_layout()
    return save_png(fig, path, dpi=100)


# ------------------------------------------------------------------ run on past the flag


@dataclass(frozen=True)
class FollowThrough:
    """A run of the plant alone, on past its rollover declaration.

    Attributes:
        height: the bump's height [m].
        declared: the time the plant declared a rollover [s]; None: it did not.
        tipped: the time the roll against the ground passed ``Solver.tipping_roll`` [s]
            (the run stops there); None: it did not, up to the scenario's stop time.
        roll_max: max |roll| against the ground [rad].
        end: the last time simulated [s].
        error: why the run stopped early (the plant diverged), else "".
    """

    height: float
    declared: float | None
    tipped: float | None
    roll_max: float
    end: float
    error: str = ""


def _plant_inputs(profiles: Sequence[Any], t: float):
    """The plant's inputs at ``t`` [s] from the system's input profiles targeting it."""
    from cosim.system import Interpolation
    from plant_exudyn.outputs import PlantInputs

    names = {f.name for f in dataclasses.fields(PlantInputs)}
    values = {}
    for prof in profiles:
        name = prof.target.split(".", 1)[1]
        if name not in names:
            raise ValueError(f"{prof.target}: not an input of the plant ({', '.join(sorted(names))})")
        times, vals = np.asarray(prof.times), np.asarray(prof.values)
        if prof.interpolation is Interpolation.LINEAR:
            values[name] = float(np.interp(t, times, vals))
        else:
            values[name] = float(vals[max(int(np.searchsorted(times, t, side="right")) - 1, 0)])
    return PlantInputs(**values)


def follow_through(document: Mapping[str, Any], parameters: Mapping[str, Any]) -> FollowThrough:
    """Run the scenario ``document`` with ``parameters`` (campaign overrides) on the plant
    alone (``plant_exudyn``: the plant FMU's parameters, its inputs at each communication
    point, no rollover stop) to its stop time or until the roll against the ground passes
    ``Solver.tipping_roll``. The scenario's system must be ``"plant"``."""
    from atvsim.campaign.spec import apply_override
    from atvsim.scenario import parse_scenario, scenario_system
    from plant_exudyn.errors import PlantDivergedError
    from plant_exudyn.interface import FlatPlant
    from plant_exudyn.model import build_quad_bike

    doc = copy.deepcopy(dict(document))
    for key, value in parameters.items():
        apply_override(doc, key, value)
    scenario = parse_scenario(doc)
    if scenario.system != "plant":
        raise ValueError(f"follow_through runs the plant alone; the scenario's system is {scenario.system!r}")
    spec = scenario_system(scenario)
    flat = FlatPlant()
    flat.init_variables()
    for name, value in spec.components[0].parameters.items():
        setattr(flat, name, value)
    params = flat.params()
    model = build_quad_bike(params)
    model.initialize()
    profiles = [p for p in spec.inputs if p.target.startswith("plant.")]
    dt, tipping = scenario.step, params.solver.tipping_roll
    declared = tipped = None
    roll_max, t, error = 0.0, 0.0, ""
    try:
        for k in range(round(scenario.stop / dt)):
            t = k * dt
            model.set_inputs(_plant_inputs(profiles, t))
            out = model.step(t, dt)
            t = out.time
            roll_max = max(roll_max, abs(out.roll))
            if out.rollover and declared is None:
                declared = out.time
            if abs(out.roll) > tipping:
                tipped = out.time
                break
    except PlantDivergedError as err:
        error = str(err).splitlines()[0]
    finally:
        model.close()
    return FollowThrough(float(parameters.get(HEIGHT, 0.0)), declared, tipped, roll_max, t, error)


def _follow_group(document: Mapping[str, Any], runs: Sequence[Mapping[str, Any]]) -> list[FollowThrough]:
    """``runs`` (overrides, by increasing height) run on until the first that tips."""
    out = []
    for parameters in runs:
        out.append(follow_through(document, parameters))
        if out[-1].tipped is not None:
            break
    return out


def follow_thresholds(
    ts: Sequence[Threshold], points: Sequence[Point], document: Mapping[str, Any], jobs: int = 1
) -> tuple[list[Threshold], dict[tuple[str, float], list[FollowThrough]]]:
    """Each threshold with ``tipped`` and ``followed``: its rolled-over runs from the
    smallest height upwards, run on (:func:`follow_through`) until the first that tips;
    ``jobs`` processes, one vehicle and length each. Also every run's
    :class:`FollowThrough`, by (vehicle, length)."""
    work: dict[tuple[str, float], list[Mapping[str, Any]]] = {}
    for t in ts:
        if t.height is not None:
            rolled = [p for p in points if (p.vehicle, p.length) == (t.vehicle, t.length) and p.rolled]
            work[(t.vehicle, t.length)] = [p.parameters for p in sorted(rolled, key=lambda p: p.height)]
    with ProcessPoolExecutor(max_workers=max(1, jobs)) as pool:
        futures = {key: pool.submit(_follow_group, document, runs) for key, runs in work.items()}
        results = {key: f.result() for key, f in futures.items()}
    out = []
    for t in ts:
        runs = results.get((t.vehicle, t.length), [])
        tip = next((f.height for f in runs if f.tipped is not None), None)
        out.append(dataclasses.replace(t, tipped=tip, followed=tuple(f.height for f in runs)))
    return out, results


def follow_table(results: Mapping[tuple[str, float], Sequence[FollowThrough]]) -> str:
    """Every run run on, as a Markdown table: when the plant declared the rollover, when
    (if) it tipped, its max |roll| [deg]."""
    rows = [
        "| vehicle | bump length [m] | height [mm] | declared at [s] | tipped at [s] "
        "| max \\|roll\\| [deg] |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for (vehicle, length), runs in results.items():
        for f in runs:
            declared = f"{f.declared:.2f}" if f.declared is not None else "-"
            tipped = (
                f"{f.tipped:.2f}" if f.tipped is not None else (f"failed: {f.error}" if f.error else "no")
            )
            rows.append(
                f"| {vehicle} | {length:g} | {1000 * f.height:.0f} | {declared} | {tipped} | "
                f"{math.degrees(f.roll_max):.1f} |"
            )
    return "\n".join(rows) + "\n"


def reference_speed(document: Mapping[str, Any]) -> float:
    """The largest speed the scenario ``document``'s speed profile commands [m/s]."""
    from atvsim.scenario import parse_scenario

    scenario = parse_scenario(copy.deepcopy(dict(document)))
    speed = scenario.inputs.get("speed")
    if speed is None:
        raise ValueError("the base scenario has no speed profile (inputs.speed)")
    return float(np.max(np.abs(speed.table(scenario.stop, scenario.step)[1])))


def _base_document(roots: Sequence[Path]) -> dict[str, Any]:
    """The base scenario the campaign directories ``roots`` share (their ``base.toml``)."""
    from atvsim.scenario import read_document

    texts = {(Path(r) / "base.toml").read_text(encoding="utf-8") for r in roots}
    if len(texts) != 1:
        raise SystemExit(f"the campaigns {', '.join(map(str, roots))} have different base scenarios")
    return read_document(Path(roots[0]) / "base.toml")


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(
        description="bump on a slope: the smallest bump that rolls each vehicle over"
    )
    ap.add_argument("campaigns", type=Path, nargs="+", help="campaign directories (one base scenario)")
    ap.add_argument(
        "--plot", type=Path, default=None, help="the plot's PNG (default: FIRST/study/bump_study.png)"
    )
    ap.add_argument("--follow", action="store_true", help="run the rolled-over runs on past the plant's flag")
    ap.add_argument("--jobs", type=int, default=2, help="processes for --follow (default 2)")
    args = ap.parse_args(argv)
    document = _base_document(args.campaigns)
    speed = reference_speed(document)
    points = read_points(args.campaigns)
    ts = thresholds(points, speed)
    results: dict[tuple[str, float], list[FollowThrough]] = {}
    if args.follow:
        ts, results = follow_thresholds(ts, points, document, args.jobs)
    n_done = sum(p.rolled is not None for p in points)
    print(f"{len(points)} runs: {n_done} with a result, {len(points) - n_done} failed or not run\n")
    print(threshold_table(ts))
    for p in points:
        if p.rolled is not None and impulse(p, speed):
            print(f"non-physical impulse (max speed {p.speed_max:.2f} m/s): {dict(p.parameters)}")
    if results:
        print(follow_table(results))
    from plant_exudyn.params import Solver

    path = args.plot or args.campaigns[0] / "study" / "bump_study.png"
    path.parent.mkdir(parents=True, exist_ok=True)
    print(
        plot_study(
            points, path, speed, follows=results, tipping_roll=Solver().tipping_roll if results else None
        )
    )


if __name__ == "__main__":
    main()
