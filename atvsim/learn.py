"""Learn the WSM FMU's parameters on the Exudyn plant (paper §4.3, the offline step).

Runs the plant (``plant_exudyn``, its stepping API) over a fixed design of experiments,
identifies the NSM's (h_rc, h, k_r, b_r) on the high-grip runs, then fits one ground class per
grip condition, its (C, S) at the NSM load transfers 0, 0.5 and 1 (the ground classes
network, paper Fig. 11), and writes a versioned ``atvsim-wsm-parameters`` file that the
FMU build reads (``fmus/wsm/build.py``). Measured, not identified: masses, inertias,
track and axle distances, from the plant's parameters.

    .venv/bin/python -m atvsim.learn [-o fmus/wsm/wsm_parameters.json] [--plot docs/img/fig11_network.png]
    .venv/bin/python -m atvsim.learn --all      # one file per ISM/SISM x pilot, fmus/wsm/vehicles/
"""

from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import dataclass, fields, replace
from pathlib import Path

import numpy as np

from controllers import identify, wsm
from fmus.wsm.build import DEFAULT_PARAMETERS, VEHICLE_DIR, vehicle_file
from plant_exudyn.errors import PlantDivergedError
from plant_exudyn.model import build_quad_bike
from plant_exudyn.outputs import PlantInputs
from plant_exudyn.params import QuadBikeParams, default_params

DT = 0.01


@dataclass(frozen=True)
class Run:
    """One identification run: grip, speed [m/s], steering profile (degrees, > 0 left)."""

    label: str
    mu: float
    speed: float
    steer_deg: float
    kind: str = "step"  # step: ramp in 0.4 s at 3.5 s; ramp: `rate` deg/s from 3.5 s; sine: 0.5 Hz
    duration: float = 8.0
    rate: float = 2.0  #: the ramp's steering rate [deg/s]

    def inputs(self, t: float) -> PlantInputs:
        v = self.speed * min(1.0, t / 3.0)
        s = max(0.0, t - 3.5)
        if self.kind == "step":
            deg = self.steer_deg * min(1.0, s / 0.4)
        elif self.kind == "ramp":
            deg = min(self.steer_deg, self.rate * s)
        else:
            deg = self.steer_deg * math.sin(2 * math.pi * 0.5 * s) * min(1.0, s)
        return PlantInputs(steering=math.radians(deg), speed_ref=v)


def _grid(prefix: str, mu: float, speeds, steers) -> tuple[Run, ...]:
    return tuple(Run(f"{prefix} v{v:g} d{d:g}", mu, v, d) for v in speeds for d in steers)


#: NSM: high grip, moderate lateral accelerations (no sliding, no lift-off): the steps.
NSM_RUNS = _grid("nsm", 1.0, (3.0, 4.0, 5.0), (3.0, 6.0, 9.0))
#: NSM: steering ramps at high grip, through a wheel's lift up to the rollover (the record
#: ends there): the roll stiffness beyond the lift. The 2°/s ramps inform the dynamics;
#: the 0.5°/s ones also give steady points: beyond the lift the plant's roll is slow,
#: and at 2°/s it lags its steady state by 0.1 in LLT.
NSM_RAMPS = tuple(Run(f"nsm ramp v{v:g}", 1.0, v, 14.0, "ramp", 10.0) for v in (5.0, 7.0))
NSM_SLOW_RAMPS = tuple(Run(f"nsm slow ramp v{v:g}", 1.0, v, 14.0, "ramp", 31.5, rate=0.5) for v in (5.0, 7.0))
#: Ground classes: grip -> steady runs over speed x steering, into sliding.
CLASSES = {
    "high grip": (1.0, _grid("high", 1.0, (4.0, 5.5, 7.0), (3.0, 5.0, 7.0))),
    "firm": (0.7, _grid("firm", 0.7, (4.0, 5.5, 7.0), (3.0, 6.0, 9.0))),
    "slippery": (0.45, _grid("slippery", 0.45, (4.0, 5.5, 7.0), (4.0, 8.0, 12.0))),
    "very slippery": (0.3, _grid("very slippery", 0.3, (4.0, 5.5, 7.0), (4.0, 8.0, 12.0))),
}


def plant_record(base: QuadBikeParams, run: Run, log=print) -> identify.PlantRecord:
    """Run the plant; sample every DT until the end or a rollover."""
    model = build_quad_bike(replace(base, tire=replace(base.tire, mu=run.mu)))
    model.initialize()
    rows = []
    try:
        for k in range(round(run.duration / DT)):
            inp = run.inputs(k * DT)
            model.set_inputs(inp)
            out = model.step(k * DT, DT)
            if out.rollover:
                break
            rows.append((out.speed, inp.steering, out.yaw_rate, out.roll, out.llt))
    except PlantDivergedError as err:
        log(f"  {run.label}: the plant diverged at t = {err.time:.2f} s; the run ends there")
    finally:
        model.close()
    a = np.array(rows)
    return identify.PlantRecord(run.label, DT, a[:, 0], a[:, 1], a[:, 2], a[:, 3], a[:, 4])


def measured_vehicle(p: QuadBikeParams) -> wsm.WsmParams:
    """The WSM's measured parameters from the plant's (identified ones are placeholders)."""
    mass = p.masses.vehicle_mass + (p.pilot.fixed_mass + p.pilot.torso_mass if p.pilot.enabled else 0.0)
    ix, iy, iz = p.masses.chassis_inertia
    b = p.geometry.cg_ahead_of_rear_axle
    a = p.geometry.wheelbase - b
    wheels_iz = 4 * p.masses.wheel_mass * ((p.geometry.track / 2) ** 2 + ((a + b) / 2) ** 2)
    return wsm.WsmParams(
        m=mass,
        I_x=ix,
        I_y=iy,
        I_z=iz,
        m_yaw=mass,
        I_z_yaw=iz + wheels_iz,
        a=a,
        b=b,
        c=p.geometry.track,
        h=1.0,
        k_r=1e4,
        b_r=1e3,
        C=2e4,
        S=0.1,
        u_min=1.5,
    )


#: The ground classes network's load points beyond LLT 0: the NSM's |LLT| (paper Fig. 11).
LOADS = (0.5, 1.0)
FALLBACK_RMS = 0.05  #: a class fit worse than this (steady LLT RMS) is replaced by the Coulomb limit


def steady_records(base: QuadBikeParams, runs, log) -> tuple[list, list]:
    """Run each; keep the runs that reached a steady state without lifting a wheel."""
    records, points = [], []
    for run in runs:
        rec = plant_record(base, run, log)
        if len(rec.v) < round(run.duration / DT):
            log(f"  {run.label}: did not reach its end (rollover or divergence), not used")
            continue
        records.append(rec)
        points.append(identify.steady_point(rec))
    return records, points


def learn(base: QuadBikeParams, log=print) -> dict:
    t0 = time.monotonic()
    vehicle = measured_vehicle(base)
    records, points = steady_records(base, NSM_RUNS, log)
    ramps = [plant_record(base, run, log) for run in NSM_RAMPS]
    slow = [plant_record(base, run, log) for run in NSM_SLOW_RAMPS]
    quasi = [pt for rec in slow for pt in identify.quasi_static_points(rec, every=0.5)]
    nsm = identify.identify_nsm(points + quasi, records + ramps + slow, vehicle)
    log(
        f"NSM: h_rc = {nsm.params.h_rc:.4f} m, h = {nsm.params.h:.4f} m, k_r = {nsm.params.k_r:.1f} N m/rad, "
        f"b_r = {nsm.params.b_r:.1f} N m s/rad, phi_lift = {nsm.params.phi_lift:.5f} rad, "
        f"k_lift = {nsm.params.k_lift:.4f}; RMS {', '.join(f'{k} {v:.4f}' for k, v in nsm.rms.items())}"
    )
    classes, fits = [], {}
    for name, (mu, runs) in CLASSES.items():
        _, points = steady_records(base, runs, log)
        fit = identify.fit_class(points, nsm.params, mu, loads=LOADS, name=name)
        if fit.rms["steady_llt"] > FALLBACK_RMS or len(points) < 3:
            # too few steady points (the runs rolled over or diverged) or a failed fit:
            # the Coulomb limit of this grip, F = mu m g / 2 per axle, at the stiffness bound
            C = 1e5
            fit = identify.Fit(
                replace(nsm.params, C=C, S=mu * nsm.params.m_yaw * wsm.G / 2 / C),
                {**fit.rms, "fallback": 1.0},
                fit.success,
                "fallback to the Coulomb limit",
            )
            log(f"  class '{name}': fit unusable, the Coulomb limit is used instead")
        network = fit.ground.network if fit.ground else ()
        points_text = "; ".join(
            f"LLT {llt:g}: C = {C:.0f} N/rad, S = {S:.5f} rad (C S = {C * S:.0f} N)"
            for llt, C, S in ((0.0, fit.params.C, fit.params.S), *network)
        )
        log(
            f"class '{name}' (mu = {mu}): {points_text}; RMS "
            f"{', '.join(f'{k} {v:.4f}' for k, v in fit.rms.items())}"
        )
        entry = {"name": name, "C": round(fit.params.C, 3), "S": round(fit.params.S, 8), "mu": mu}
        if network:
            entry["network"] = [[llt, round(C, 3), round(S, 8)] for llt, C, S in network]
        classes.append(entry)
        fits[name] = fit.rms
    v = nsm.params
    return {
        "format": "atvsim-wsm-parameters",
        "version": 2,
        "source": "learnt on the Exudyn plant (default ISM, no pilot) by atvsim/learn.py",
        # every WsmParams field but the class's (C, S), which the classes carry
        "vehicle": {f.name: round(getattr(v, f.name), 6) for f in fields(v) if f.name not in ("C", "S")},
        "classes": classes,
        "indicator": json.loads(DEFAULT_PARAMETERS.read_text())["indicator"],
        "fit": {"nsm": nsm.rms, "classes": fits, "seconds": round(time.monotonic() - t0, 1)},
    }


def plot_network(parameters: Path | str, path: Path | str) -> Path:
    """A PNG of the ground classes network of a parameter file (paper Fig. 11): each
    class's axle force limit C·S and cornering stiffness C against the NSM's LLT."""
    from atvsim.plotting import pyplot, save_png
    from controllers.indicator import load_params

    params = load_params(parameters)
    plt = pyplot()
    fig, (ax_f, ax_c) = plt.subplots(1, 2, figsize=(10, 4))
    llt = np.linspace(0.0, 1.0, 101)
    for cls in params.classes:
        C, S = np.array([cls.at(x) for x in llt]).T
        (line,) = ax_f.plot(llt, C * S, label=cls.name)
        ax_c.plot(llt, C / 1e3, color=line.get_color())
        knots = [(0.0, cls.C, cls.S), *cls.network]
        ax_f.plot([k[0] for k in knots], [k[1] * k[2] for k in knots], "o", color=line.get_color())
    ax_f.set(xlabel="NSM |LLT| [1]", ylabel="axle force limit C·S [N]", title="ground classes network")
    ax_c.set(xlabel="NSM |LLT| [1]", ylabel="cornering stiffness C [kN/rad]")
    ax_f.legend(loc="center right")
    for ax in (ax_f, ax_c):
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    return save_png(fig, path)


def configured(morphology: str, pilot: bool) -> QuadBikeParams:
    from plant_exudyn.params import Morphology

    p = default_params(Morphology(morphology))
    return replace(p, pilot=replace(p.pilot, enabled=pilot))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "-o",
        "--output",
        help="output file (default: fmus/wsm/wsm_parameters.json, or the "
        "vehicle's file in fmus/wsm/vehicles/ with --all)",
    )
    ap.add_argument("--all", action="store_true", help="learn every configuration (ISM/SISM x pilot)")
    ap.add_argument("--plot", metavar="PNG", help="also plot the learnt ground classes network (Fig. 11)")
    args = ap.parse_args()
    if args.all:
        VEHICLE_DIR.mkdir(exist_ok=True)
        for morphology in ("ISM", "SISM"):
            for pilot in (False, True):
                doc = learn(configured(morphology, pilot))
                doc["source"] = (
                    f"learnt on the Exudyn plant ({morphology}, {'pilot' if pilot else 'no pilot'})"
                )
                vehicle_file(morphology, pilot).write_text(json.dumps(doc, indent=2) + "\n")
                print(f"wrote {vehicle_file(morphology, pilot)} in {doc['fit']['seconds']} s")
        return
    out = Path(args.output or DEFAULT_PARAMETERS)
    doc = learn(default_params())
    out.write_text(json.dumps(doc, indent=2) + "\n")
    print(f"wrote {out} in {doc['fit']['seconds']} s")
    if args.plot:
        print(f"wrote {plot_network(out, args.plot)}")


if __name__ == "__main__":
    main()
