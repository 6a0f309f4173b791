"""The WSM reference (controllers/wsm.py) against analytic results (tier 2)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from controllers import wsm

P = wsm.WsmParams(
    m=250.0,
    I_x=17.0,
    I_y=43.0,
    I_z=49.0,
    m_yaw=330.0,
    I_z_yaw=60.0,
    a=0.6,
    b=0.65,
    c=0.95,
    h=3.0,
    k_r=31500.0,
    b_r=11800.0,
    C=20000.0,
    S=0.15,
)


def test_tire_force_opposes_slip_and_saturates():
    assert wsm.tire_force(0.01, 1000.0, 0.1) == pytest.approx(-10.0)
    assert wsm.tire_force(-0.01, 1000.0, 0.1) == pytest.approx(10.0)
    assert wsm.tire_force(0.5, 1000.0, 0.1) == pytest.approx(-100.0)
    assert wsm.tire_force(0.0, 1000.0, 0.1) == 0.0


@pytest.mark.parametrize("v", [2.0, 5.0, 8.0])
def test_linear_steady_yaw_rate_matches_the_bicycle_model(v):
    # Small steering, no saturation: r = U δ / (L + K U²), with the understeer gradient
    # K = m (b/C_f − a/C_r)/L; C_f = 2Cb/L and C_r = 2Ca/L make the WSM neutral (K = 0).
    delta = 0.004
    p = replace(P, S=10.0)
    ss = wsm.steady_state(v, delta, p)
    L = p.a + p.b
    C_f, C_r = 2 * p.C * p.b / L, 2 * p.C * p.a / L
    K = p.m_yaw * (p.b / C_f - p.a / C_r) / L
    U = wsm.speed_at_roll_centre(v, ss.beta, ss.yaw_rate, p.b)
    expected = U * delta / (L + K * U**2)
    assert abs(K) < 1e-12
    assert ss.converged
    assert ss.yaw_rate == pytest.approx(expected, rel=2e-4)
    assert ss.yaw_rate > 0 and ss.a_y > 0 and ss.roll > 0 and ss.LLT > 0  # left turn conventions


def test_stiff_tires_give_the_kinematic_yaw_rate():
    v, delta = 3.0, 0.1
    ss = wsm.steady_state(v, delta, replace(P, C=1e9, S=10.0))
    assert ss.yaw_rate == pytest.approx(v * math.tan(delta) / (P.a + P.b), rel=1e-4)


def test_steady_llt_matches_the_closed_form():
    # physics-notes: LLT = 2h sinφ/c − 2(Iz − Iy) r² sinφ cosφ/(c ΣFn), ΣFn = m(g − k_r φ sinφ/(m h))
    ss = wsm.steady_state(6.0, 0.12, P)
    phi, r = ss.roll, ss.yaw_rate
    total = P.m * (wsm.G - P.k_r * phi * math.sin(phi) / (P.m * P.h))
    closed = 2 * P.h * math.sin(phi) / P.c - 2 * (P.I_z - P.I_y) * r**2 * math.sin(phi) * math.cos(phi) / (
        P.c * total
    )
    assert pytest.approx(closed, rel=1e-12) == ss.LLT
    # and the roll angle balances eq. 8 at rest in roll
    assert P.k_r * phi * math.cos(phi) == pytest.approx(
        P.m * P.h * (ss.a_y + P.h * r**2 * math.sin(phi)), rel=1e-10
    )


@pytest.mark.parametrize(("v", "delta"), [(4.0, 0.1), (7.0, 0.15), (6.0, -0.2)])
def test_the_dynamics_settle_on_the_steady_state(v, delta):
    x = np.zeros(4)
    u = np.array([v, 0.0, delta])
    for k in range(1000):
        x = wsm.rk4_step(k * 0.01, x, u, 0.01, P)
    ss = wsm.steady_state(v, delta, P)
    out = wsm.outputs(10.0, x, u, P)
    assert out["yaw_rate"] == pytest.approx(ss.yaw_rate, abs=1e-8)
    assert out["beta"] == pytest.approx(ss.beta, abs=1e-8)
    assert out["LLT"] == pytest.approx(ss.LLT, abs=1e-7)
    assert math.copysign(1, out["LLT"]) == math.copysign(1, delta)


def test_lateral_acceleration_is_bounded_by_the_saturated_tires():
    p = replace(P, C=10000.0, S=0.05)  # at most 500 N per axle
    bound = 2 * p.C * p.S / p.m_yaw
    for v in (3.0, 6.0, 9.0):
        for delta in (0.1, 0.2, 0.35):
            ss = wsm.steady_state(v, delta, p)
            assert abs(ss.a_y) <= bound * (1 + 1e-6), (v, delta, ss)


def test_sliding_lowers_the_llt_at_equal_inputs():
    high, low = wsm.steady_state(7.0, 0.17, P), wsm.steady_state(7.0, 0.17, replace(P, S=0.04))
    assert 0 < low.LLT < high.LLT


def test_below_the_minimum_speed_the_yaw_frame_is_held():
    xdot, a_y = wsm.derivatives(0.0, np.array([0.1, 0.2, 0.0, 0.0]), np.array([0.1, 0.0, 0.3]), P)
    assert xdot[0] == xdot[1] == 0.0 and a_y == 0.0


def test_invalid_parameters_are_all_named():
    bad = replace(P, m=-1.0, C=0.0, a=float("nan"))
    msgs = bad.problems()
    assert len(msgs) == 3 and any(m.startswith("m = -1.0") for m in msgs)
    assert P.problems() == []


def test_past_the_roll_equilibrium_the_model_predicts_rollover():
    soft = replace(P, k_r=3000.0)  # the roll frame cannot balance 0.6 g any more
    ss = wsm.steady_state(7.0, 0.2, soft)
    assert ss.roll == pytest.approx(wsm.PHI_MAX) and ss.LLT == 1.0
    x = np.zeros(4)
    for k in range(600):
        x = wsm.rk4_step(k * 0.01, x, np.array([7.0, 0.0, 0.2]), 0.01, soft)
    assert np.all(np.isfinite(x)) and x[2] == pytest.approx(wsm.PHI_MAX, abs=0.05)
    assert wsm.outputs(6.0, x, np.array([7.0, 0.0, 0.2]), soft)["LLT"] == 1.0


# ------------------------------------------------------------ banked ground (φ_r)


def test_on_a_bank_at_rest_the_lean_solves_the_roll_balance():
    """At rest on a slope the body leans under g sin φ_r and presses with g cos φ_r:
    k_r φ cos φ = m h g sin φ_r (eq. 8), then eqs. 9–10 give LLT = 2 h sin φ / c."""
    from scipy.optimize import brentq

    bank = 0.1
    phi = brentq(lambda f: P.k_r * f * math.cos(f) - P.m * P.h * wsm.G * math.sin(bank), 0.0, 1.0)
    ss = wsm.steady_state(0.0, 0.0, P, bank=bank)
    assert ss.roll == pytest.approx(phi, rel=1e-9)
    assert pytest.approx(2 * P.h * math.sin(phi) / P.c, rel=1e-9) == ss.LLT
    assert ss.LLT > 0  # the left side is higher: the right wheels carry more
    assert wsm.nsm_steady_llt(0.0, 0.0, P, bank) == pytest.approx(ss.LLT, rel=1e-12)


def test_going_straight_on_a_bank_the_tires_hold_the_slope():
    """r = 0 and F_f + F_r = m g sin φ_r: with linear tires β = −m g sin φ_r / (2C)."""
    bank = 0.05
    ss = wsm.steady_state(5.0, 0.0, P, bank=bank)
    assert ss.converged and abs(ss.yaw_rate) < 1e-9
    assert ss.beta == pytest.approx(-P.m_yaw * wsm.G * math.sin(bank) / (2 * P.C), rel=1e-6)


@pytest.mark.parametrize("bank", [0.06, -0.06])
def test_a_right_turn_on_a_bank_mirrors_a_left_turn_on_the_opposite_bank(bank):
    left = wsm.steady_state(5.0, 0.1, P, bank=bank)
    right = wsm.steady_state(5.0, -0.1, P, bank=-bank)
    assert pytest.approx(-left.LLT, rel=1e-9) == right.LLT
    assert right.roll == pytest.approx(-left.roll, rel=1e-9)


def test_a_bank_toward_the_outside_adds_to_the_turn():
    flat = wsm.steady_state(5.0, 0.1, P).LLT
    assert flat + 0.05 < wsm.steady_state(5.0, 0.1, P, bank=0.06).LLT  # left side up: loads the right
    assert flat - 0.05 > wsm.steady_state(5.0, 0.1, P, bank=-0.06).LLT


def test_on_a_bank_the_dynamics_settle_on_the_steady_state():
    bank, u = 0.06, np.array([5.0, 0.0, 0.1, 0.06])
    x = np.zeros(4)
    for k in range(1500):
        x = wsm.rk4_step(k * 0.01, x, u, 0.01, P)
    ss = wsm.steady_state(5.0, 0.1, P, bank=bank)
    assert x[1] == pytest.approx(ss.yaw_rate, rel=1e-6) and x[2] == pytest.approx(ss.roll, rel=1e-5)
    assert wsm.outputs(0.0, x, u, P)["LLT"] == pytest.approx(ss.LLT, rel=1e-5)
