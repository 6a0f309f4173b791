"""Design checks of the speed limiter with python-control (issue 6 §1).

The controller commands a speed; the plant's own PI driver turns it into wheel torque:

    limiter: v_ref trajectory ─▶ v_cmd ─▶ [PI driver + vehicle: T_in(s)] ─▶ v

Once engaged, the PFC reference trajectory runs from the speed measured at the start of
the intervention and does not feed back the measured speed, so the speed loop's
stability is the PI driver's on the vehicle. (``outer_loop`` analyses the alternative,
a trajectory restarted from the measured speed every sample: v_cmd = (1 − λ) v_max + λ v.)

1. ``identify_longitudinal``: the vehicle's longitudinal response to wheel torque,
   m_eff v̇ = T / r − c v, identified by least squares from a torque-step record of the
   plant FMU (``atvsim/design.py`` makes the record).
2. ``inner_loop``: the PI driver C(s) = k_p + k_i/s on P(s) = (1/r)/(m_eff s + c); its
   margins, and the closed loop T_in(s).
3. ``outer_loop``: T_in discretised for the limiter's sample time Ts (zero-order hold,
   ``control.sample_system``), in series with the PFC feedback gain λ = exp(−3 Ts /
   T_close): its loop gain L(z) = λ T_in(z) and margins. The PFC reference itself,
   v_ref ← v_max + λ (v_ref − v_max), is the exact ZOH discretisation of a first-order
   lag of time constant T_close/3 (checked here against ``control.sample_system``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import control


@dataclass(frozen=True)
class Longitudinal:
    """m_eff v̇ = T / r − c v: effective mass [kg], resistance [N s/m], wheel radius [m]."""

    m_eff: float
    c: float
    r: float
    rms: float  #: RMS of the fit's acceleration residual [m/s²]


def identify_longitudinal(time: np.ndarray, speed: np.ndarray, torque: np.ndarray, r: float) -> Longitudinal:
    """Least squares of v̇ = T/(r m) − (c/m) v on a record (central differences)."""
    time, speed, torque = (np.asarray(a, float) for a in (time, speed, torque))
    v_dot = np.gradient(speed, time)
    A = np.column_stack([torque / r, -speed])
    (inv_m, c_over_m), *_ = np.linalg.lstsq(A, v_dot, rcond=None)
    m_eff = 1.0 / inv_m
    res = v_dot - A @ np.array([inv_m, c_over_m])
    # A resistance below zero is noise around none (the plant models no rolling drag).
    return Longitudinal(float(m_eff), max(0.0, float(c_over_m * m_eff)), r, float(np.sqrt(np.mean(res**2))))


@dataclass(frozen=True)
class Margins:
    gain_margin: float  #: [1] (inf: none)
    phase_margin: float  #: [deg]
    gain_crossover: float  #: [rad/s]
    phase_crossover: float  #: [rad/s] (nan: none)


def _margins(loop) -> Margins:
    import control  # here, not at import: python-control takes 1.8 s to import

    gm, pm, wpc, wgc = control.margin(loop)
    return Margins(float(gm), float(pm), float(wgc), float(wpc))


def inner_loop(veh: Longitudinal, kp: float, ki: float) -> tuple[control.TransferFunction, Margins]:
    """(T_in(s) = CP/(1 + CP), margins of CP) of the plant's PI driver on the vehicle."""
    import control  # here, not at import: python-control takes 1.8 s to import

    s = control.tf("s")
    P = (1.0 / veh.r) / (veh.m_eff * s + veh.c)
    C = kp + ki / s
    L = C * P
    return control.feedback(L, 1), _margins(L)


def pfc_lambda(ts: float, closing_time: float) -> float:
    """λ of the PFC reference trajectory (95 % of the way in the closing time)."""
    return math.exp(-3.0 * ts / closing_time)


def outer_loop(
    t_in: control.TransferFunction, ts: float, closing_time: float
) -> tuple[control.TransferFunction, Margins]:
    """(L(z) = λ T_in(z), its margins) of the limiter's feedback through v_measured."""
    import control  # here, not at import: python-control takes 1.8 s to import

    t_in_z = control.sample_system(t_in, ts, method="zoh")
    L = pfc_lambda(ts, closing_time) * t_in_z
    return L, _margins(L)


def peak_gain(loop, n: int = 2000) -> float:
    """max |L(e^{jωTs})| over (0, π/Ts) for a discrete loop (or over 1e-3..1e3 rad/s)."""
    dt = loop.dt if loop.dt else None
    w = np.linspace(1e-4, math.pi / dt, n) if dt else np.logspace(-3, 3, n)
    return float(np.max(np.abs(loop(np.exp(1j * w * dt) if dt else 1j * w))))


def pfc_matches_zoh_lag(ts: float, closing_time: float) -> float:
    """|λ − pole of the ZOH-sampled lag 1/((T_close/3) s + 1)|: 0 when they are the same."""
    import control  # here, not at import: python-control takes 1.8 s to import

    lag = control.tf([1.0], [closing_time / 3.0, 1.0])
    pole = control.sample_system(lag, ts, method="zoh").poles()[0]
    return abs(pfc_lambda(ts, closing_time) - float(np.real(pole)))
