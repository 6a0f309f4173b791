"""Offline identification of the WSM's parameters from plant records (paper §4, §4.3).

1. **NSM** (non-sliding model): the yaw frame without sideslip (r = v tan δ / L, the
   kinematic yaw rate) drives the roll frame of eqs. 8–10. Least squares on the plant's
   LLT and roll angle identify the effective roll-centre-to-CG distance h, roll
   stiffness k_r and roll damping b_r (``identify_nsm``). Everything else (masses,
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
    """(LLT, roll) of the NSM driven by the record's v and δ (RK4 on the roll frame)."""
    L = p.a + p.b
    r = rec.v * np.tan(rec.delta) / L
    a_y = rec.v * r  # no sideslip: the lateral acceleration of a kinematic turn
    phi = phi_dot = 0.0
    llt, roll = np.empty(len(rec.v)), np.empty(len(rec.v))

    def f(phi_: float, phi_dot_: float, k: int) -> tuple[float, float]:
        return phi_dot_, wsm.roll_acceleration(phi_, phi_dot_, r[k], a_y[k], p)

    for k in range(len(rec.v)):
        if k > 0:  # hold the inputs of sample k over the step to it, as the plant did
            h = rec.dt
            k1 = f(phi, phi_dot, k)
            k2 = f(phi + h / 2 * k1[0], phi_dot + h / 2 * k1[1], k)
            k3 = f(phi + h / 2 * k2[0], phi_dot + h / 2 * k2[1], k)
            k4 = f(phi + h * k3[0], phi_dot + h * k3[1], k)
            phi += h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            phi_dot += h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
            phi = max(min(phi, wsm.PHI_MAX), -wsm.PHI_MAX)
        phi_ddot = wsm.roll_acceleration(phi, phi_dot, r[k], a_y[k], p)
        fn1, fn2 = wsm.normal_forces(phi, phi_dot, phi_ddot, r[k], p)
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


#: Upper bound of the identified h [m]. A vehicle that barely rolls (the SISM's rigid rear
#: axle) otherwise drives h, which the roll angle pins, to tens of metres.
H_MAX = 5.0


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
    points: list[SteadyPoint], records: list[PlantRecord], vehicle: wsm.WsmParams, roll_weight: float = 5.0
) -> Fit:
    """Identify the NSM: (h, k_r) on steady points, then b_r on the records' dynamics.

    Steady residuals: LLT error and ``roll_weight`` × roll error [rad]. The roll angle
    fixes h (the LLT alone fixes only h²/k_r at small angles). Then, with h and k_r
    held, b_r minimises the LLT error of the NSM driven by the records.
    """

    def steady_residuals(x: np.ndarray) -> np.ndarray:
        p = replace(vehicle, h=float(x[0]), k_r=float(x[1]) * 1e4)
        out = []
        for pt in points:
            llt, roll = nsm_steady(pt.v, pt.delta, p)
            out += [llt - pt.llt, roll_weight * (roll - pt.roll)]
        return np.array(out)

    x0 = np.array([max(vehicle.h, 0.3), max(vehicle.k_r, 1e3) / 1e4])
    sol = least_squares(steady_residuals, x0, bounds=([0.05, 0.01], [H_MAX, 500.0]), x_scale="jac")
    p = replace(vehicle, h=float(sol.x[0]), k_r=float(sol.x[1]) * 1e4)

    def dyn_residuals(x: np.ndarray) -> np.ndarray:
        q = replace(p, b_r=float(x[0]) * 1e3)
        return np.concatenate([nsm_simulate(rec, q)[0] - rec.llt for rec in records])

    zeta = 2.0 * math.sqrt(p.k_r * p.m * p.h**2)  # critical damping of the linearised roll frame
    dyn = least_squares(dyn_residuals, np.array([0.7 * zeta / 1e3]), bounds=([0.0], [10 * zeta / 1e3]))
    p = replace(p, b_r=float(dyn.x[0]) * 1e3)
    steady = steady_residuals(np.array([p.h, p.k_r / 1e4]))
    rms = {
        "steady_llt": float(np.sqrt(np.mean(steady[0::2] ** 2))),
        "steady_roll": float(np.sqrt(np.mean((steady[1::2] / roll_weight) ** 2))),
        "dynamic_llt": float(np.sqrt(np.mean(dyn_residuals(dyn.x) ** 2))),
    }
    return Fit(p, rms, bool(sol.success and dyn.success), f"{sol.message}; {dyn.message}")


def fit_class(
    points: list[SteadyPoint],
    vehicle: wsm.WsmParams,
    mu: float,
    yaw_weight: float = 2.0,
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
