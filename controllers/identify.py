"""Offline identification of the WSM's parameters from plant records (paper §4, §4.3).

1. **NSM** (non-sliding model): the yaw frame without sideslip (r = v tan δ / L, the
   kinematic yaw rate) drives the roll frame of eqs. 8–10. Least squares on the plant's
   LLT and roll angle identify the roll centre's height h_rc, the roll-centre-to-CG
   distance h, roll stiffness k_r and roll damping b_r, and the roll angle beyond
   which the stiffness falls, where an inner wheel lifts (``identify_nsm``). Everything else (masses,
   inertias, track, wheelbase) is measured from the plant's parameters.
2. **Ground classes**: for each grip condition, least squares of the full WSM (with
   sliding), driven by the plant's measured speed and steering, on the plant's LLT and
   yaw rate give the class's cornering stiffness C and slip threshold S (``fit_class``).

Pure functions on recorded arrays: the plant runs that produce the records are made by
``atvsim/learn.py``. ``scipy.optimize.least_squares`` does the fitting (a trust-region
Gauss-Newton: the paper's Newton-Raphson identification with bounds).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import least_squares

from . import wsm
from .indicator import GroundClass, class_steady_state


@dataclass(frozen=True)
class PlantRecord:
    """A plant run sampled every ``dt`` [s]: inputs and the measured outputs.

    Arrays of equal length: speed v [m/s] at the rear axle, steering δ [rad], yaw rate
    [rad/s], roll angle [rad] (> 0 toward the right), LLT [1]. ``label`` names the run.
    """

    label: str
    dt: float
    v: np.ndarray
    delta: np.ndarray
    yaw_rate: np.ndarray
    roll: np.ndarray
    llt: np.ndarray


def nsm_simulate(rec: PlantRecord, p: wsm.WsmParams) -> tuple[np.ndarray, np.ndarray]:
    """(LLT, roll) of the NSM driven by the record's v and δ (RK4 on the roll frame); the
    lateral specific force at O' is the kinematic turn's, v r.

    The RK4 substeps keep the roll frame's fastest rate (its linearised frequency
    sqrt(k_r / (m h²)) plus its damping rate b_r / (m h²)) within RK4's stability: a fit
    may try a stiff, light frame. Past PHI_MAX the frame is held (``wsm.hold_at_stop``).
    """
    L = p.a + p.b
    r = rec.v * np.tan(rec.delta) / L
    a_y = rec.v * r  # no sideslip: the lateral acceleration of a kinematic turn
    phi = phi_dot = 0.0
    llt, roll = np.empty(len(rec.v)), np.empty(len(rec.v))
    inertia = p.m * p.h**2
    rate = math.sqrt(max(p.k_r, p.k_r * p.k_lift) / inertia) + p.b_r / inertia
    n = min(1000, max(1, math.ceil(rec.dt * rate / 2.0)))
    h = rec.dt / n

    def f(phi_: float, phi_dot_: float, k: int) -> tuple[float, float]:
        return wsm.roll_rates(phi_, phi_dot_, r[k], a_y[k], p)

    for k in range(len(rec.v)):
        for _ in range(n if k > 0 else 0):  # the inputs of sample k held over the step to it
            try:
                k1 = f(phi, phi_dot, k)
                k2 = f(phi + h / 2 * k1[0], phi_dot + h / 2 * k1[1], k)
                k3 = f(phi + h / 2 * k2[0], phi_dot + h / 2 * k2[1], k)
                k4 = f(phi + h * k3[0], phi_dot + h * k3[1], k)
                phi += h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
                phi_dot += h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
            except (ValueError, OverflowError):  # the frame ran away within a step
                phi_dot = math.nan
            if not (math.isfinite(phi) and math.isfinite(phi_dot)):  # it tips over, to the turn's side
                phi, phi_dot = math.copysign(wsm.PHI_MAX, a_y[k]), 0.0
            phi, phi_dot = wsm.hold_at_stop(phi, phi_dot)
        phi_ddot = wsm.roll_acceleration(phi, phi_dot, r[k], a_y[k], p)
        fn1, fn2 = wsm.normal_forces(phi, phi_dot, phi_ddot, r[k], a_y[k], p)
        llt[k], roll[k] = wsm.roll_load_transfer(phi, fn1, fn2), phi
    return llt, roll


@dataclass(frozen=True)
class Fit:
    """The result of a fit: the parameters, the RMS of each residual, the cost; for a
    ground class, its load-dependent ``ground`` (``params`` then holds its values at
    LLT 0)."""

    params: wsm.WsmParams
    rms: dict[str, float]
    success: bool
    message: str
    ground: GroundClass | None = None


#: Upper bound of the identified h [m]: far beyond any quad bike's (its CG is under 1 m
#: above the ground); the bound only keeps a degenerate fit finite.
H_MAX = 5.0
#: Upper bound of the identified roll-centre height h_rc [m].
H_RC_MAX = 2.0


@dataclass(frozen=True)
class SteadyPoint:
    """The plant's steady state at constant speed v [m/s] and steering δ [rad]: the
    means of its yaw rate [rad/s], roll [rad] and LLT over the end of a run."""

    v: float
    delta: float
    yaw_rate: float
    roll: float
    llt: float


def steady_point(rec: PlantRecord, window: float = 1.5) -> SteadyPoint:
    """Average the last ``window`` seconds of a run whose inputs end constant."""
    n = max(1, round(window / rec.dt))
    return SteadyPoint(*(float(np.mean(a[-n:])) for a in (rec.v, rec.delta, rec.yaw_rate, rec.roll, rec.llt)))


nsm_steady = wsm.nsm_steady  #: (LLT, roll) of the NSM at steady state


def identify_nsm(
    points: list[SteadyPoint],
    records: list[PlantRecord],
    vehicle: wsm.WsmParams,
    roll_weight: float = 1.0,
    steady_weight: float = 3.0,
    lift: bool = True,
) -> Fit:
    """Identify the NSM's roll frame: the roll centre's height h_rc, the O'–G distance h,
    the roll stiffness k_r and damping b_r, and (``lift``) the roll angle phi_lift beyond
    which the stiffness falls to k_lift × k_r.

    Residuals: each record's LLT error and ``roll_weight`` × its roll error [rad], sample
    by sample, and ``steady_weight`` × the same at each steady point (the roll frame at
    rest at the point's inputs, :func:`nsm_steady`). The steady gains fix two
    combinations (the roll angle per lateral acceleration, and the LLT per lateral
    acceleration, shared between the roll and the roll centre); the roll frame's
    frequency and damping in the records' transients fix the rest; steady points up to
    a wheel's lift and beyond fix (phi_lift, k_lift). With h_rc held at 0 (the paper's
    O' on the ground) every load transfer has to go through the roll angle, and a
    vehicle that rolls little for its load transfer (a quad bike: stiff suspensions, a
    high roll centre) drives h to its bound and the roll frame's frequency far below
    the vehicle's.

    Two starts (phi_lift 0.01 and 0.03 rad) guard the kink of the stiffness against a
    local minimum; the better fit is kept.
    """
    names = ("h_rc", "h", "k_r", "b_r", "phi_lift", "k_lift") if lift else ("h_rc", "h", "k_r", "b_r")
    scale = np.array([1.0, 1.0, 1e4, 1e3, 0.01, 0.1])[: len(names)]

    def params(x: np.ndarray) -> wsm.WsmParams:
        return replace(vehicle, **{n: float(v) for n, v in zip(names, x * scale, strict=True)})

    def steady_residuals(p: wsm.WsmParams) -> np.ndarray:
        out = []
        for pt in points:
            llt, roll = nsm_steady(pt.v, pt.delta, p)
            out += [llt - pt.llt, roll_weight * (roll - pt.roll)]
        return np.array(out)

    def dynamic_residuals(p: wsm.WsmParams) -> list[np.ndarray]:
        out = []
        for rec in records:
            llt, roll = nsm_simulate(rec, p)
            out += [llt - rec.llt, roll_weight * (roll - rec.roll)]
        return out

    def residuals(x: np.ndarray) -> np.ndarray:
        p = params(x)
        return np.concatenate([*dynamic_residuals(p), steady_weight * steady_residuals(p)])

    lower = np.array([0.0, 0.02, 100.0, 0.0, 0.001, 0.001])[: len(names)] / scale
    upper = np.array([H_RC_MAX, H_MAX, 5e6, 5e5, wsm.PHI_MAX, 1.0])[: len(names)] / scale
    best = None
    for phi_lift in (0.01, 0.03) if lift else (None,):
        x0 = np.array([0.3, 0.3, 1e4, 500.0, phi_lift or 0.0, 0.5])[: len(names)] / scale
        sol = least_squares(residuals, x0, bounds=(lower, upper), x_scale="jac")
        if best is None or sol.cost < best.cost:
            best = sol
    p = params(best.x)
    steady, dynamic = steady_residuals(p), dynamic_residuals(p)
    rms = {
        "steady_llt": float(np.sqrt(np.mean(steady[0::2] ** 2))),
        "steady_roll": float(np.sqrt(np.mean((steady[1::2] / roll_weight) ** 2))),
        "dynamic_llt": float(np.sqrt(np.mean(np.concatenate(dynamic[0::2]) ** 2))),
        "dynamic_roll": float(np.sqrt(np.mean((np.concatenate(dynamic[1::2]) / roll_weight) ** 2))),
    }
    return Fit(p, rms, bool(best.success), str(best.message))


def quasi_static_points(rec: PlantRecord, every: float = 0.2, llt_max: float = 0.97) -> list[SteadyPoint]:
    """Samples of a slow steering ramp taken as steady points, every ``every`` seconds
    while the steering is not zero and |LLT| < ``llt_max``: the plant's roll settles
    within a few tenths of a second, so a ramp of a few degrees per second passes
    through its steady states, up to a wheel's lift and beyond it."""
    step = max(1, round(every / rec.dt))
    return [
        SteadyPoint(
            float(rec.v[k]),
            float(rec.delta[k]),
            float(rec.yaw_rate[k]),
            float(rec.roll[k]),
            float(rec.llt[k]),
        )
        for k in range(0, len(rec.v), step)
        if rec.delta[k] != 0.0 and abs(rec.llt[k]) < llt_max
    ]


def fit_class(
    points: list[SteadyPoint],
    vehicle: wsm.WsmParams,
    mu: float,
    yaw_weight: float = 20.0,
    C_max: float = 1e5,
    loads: tuple[float, ...] = (),
    smoothing: float = 0.05,
    name: str = "",
) -> Fit:
    """Fit a ground class of the network on the plant's steady points of one grip
    condition: (C, S) at LLT 0 and at each NSM load transfer of ``loads`` (ascending in
    (0, 1]; empty: one (C, S) for every load).

    C is bounded by ``C_max`` [N/rad]: the yaw frame's fastest pole is about
    2C/(m_yaw u), and the indicator's RK4 substeps must stay stable at u_min. A
    Coulomb-like plant (force saturating at tiny slip) otherwise drives C to infinity.

    The unknowns are C and the axle force limit F = C·S at each point, better
    conditioned than S (started from F = μ m g / 2). Residuals: steady LLT error and
    ``yaw_weight`` × yaw-rate error [rad/s] of the WSM's steady state
    (``indicator.class_steady_state``, the network read at each point's NSM LLT); and
    ``smoothing`` × the differences of the scaled unknowns between neighbouring load
    points, so that a load the data do not inform keeps its neighbour's values.

    The yaw rate is weighted high: it is what the indicator selects a class by, and the
    LLT is the roll frame's to get right. With a weight of 2, a softer C (11 kN/rad)
    traded a yaw error of 0.0015 rad/s for 0.0013 less steady LLT error; its slow yaw
    response then matched the plant's fast transients worse than the Coulomb-limit
    class did, and the indicator selected that one at the start of every brisk manoeuvre.
    """
    n = 1 + len(loads)

    def ground(x: np.ndarray) -> GroundClass:
        C = [float(c) * 1e4 for c in x[:n]]
        S = [float(f) * 1e3 / c for f, c in zip(x[n:], C, strict=True)]
        return GroundClass(name, C[0], S[0], tuple(zip(loads, C[1:], S[1:], strict=True)))

    def data_residuals(x: np.ndarray) -> np.ndarray:
        g, out = ground(x), []
        for pt in points:
            ss = class_steady_state(vehicle, g, pt.v, pt.delta)
            out += [ss.LLT - pt.llt, yaw_weight * (ss.yaw_rate - pt.yaw_rate)]
        return np.array(out)

    def residuals(x: np.ndarray) -> np.ndarray:
        return np.concatenate([data_residuals(x), smoothing * np.diff(x[:n]), smoothing * np.diff(x[n:])])

    f0 = mu * vehicle.m_yaw * wsm.G / 2
    c0 = min(5e4, C_max) / 1e4
    sol = least_squares(
        residuals,
        np.array([c0] * n + [f0 / 1e3] * n),
        bounds=([0.1] * n + [0.01] * n, [C_max / 1e4] * n + [20.0] * n),
        x_scale="jac",
        diff_step=1e-4,
    )
    res = data_residuals(sol.x)
    rms = {
        "steady_llt": float(np.sqrt(np.mean(res[0::2] ** 2))),
        "steady_yaw_rate": float(np.sqrt(np.mean((res[1::2] / yaw_weight) ** 2))),
    }
    g = ground(sol.x)
    return Fit(replace(vehicle, C=g.C, S=g.S), rms, bool(sol.success), str(sol.message), g)


def rms(a: np.ndarray, b: np.ndarray) -> float:
    """Root mean square of a − b."""
    return float(math.sqrt(np.mean((np.asarray(a) - np.asarray(b)) ** 2)))
