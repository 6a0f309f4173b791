"""Offline identification (controllers/identify.py) on data from known models: the NSM's
(h, k_r) and a ground class of the network must come back from their own steady states."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from controllers import identify, wsm
from controllers import indicator as ind

from .test_wsm import P

#: A load-sensitive slippery ground: the axle force limit C·S falls from 450 N to 250 N
#: as the load transfer grows (a degressive tire), at a constant cornering stiffness.
TRUE = ind.GroundClass("truth", 20000.0, 0.0225, ((0.5, 20000.0, 0.0175), (1.0, 20000.0, 0.0125)))


def steady_points(ground: ind.GroundClass) -> tuple[list[identify.SteadyPoint], list[float]]:
    """The WSM's own steady states on ``ground`` over speed x steering, into sliding, and
    the NSM loads of the points where an axle is saturated (there the force limit shows)."""
    points, sliding = [], []
    for v in (3.0, 4.0, 5.0, 6.0, 7.0, 8.0):
        for delta in np.radians((2.0, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0, 13.0)):
            delta = float(delta)
            ss = ind.class_steady_state(P, ground, v, delta)
            if abs(ss.LLT) >= 0.99:
                continue
            points.append(identify.SteadyPoint(v, delta, ss.yaw_rate, ss.roll, ss.LLT))
            load = wsm.nsm_steady_llt(v, delta, P)
            S = ground.at(load)[1]
            U = wsm.speed_at_roll_centre(v, ss.beta, ss.yaw_rate, P.b)
            slip = max(abs(a) for a in wsm.slip_angles(ss.beta, ss.yaw_rate, U, delta, P.a, P.b))
            if not ss.converged or slip >= S:  # no equilibrium: both axles slide
                sliding.append(load)
    return points, sliding


@pytest.mark.heavy
def test_a_known_ground_classes_network_is_recovered_where_the_data_slide():
    points, sliding = steady_points(TRUE)
    assert len(points) >= 20 and len(sliding) >= 5 and max(sliding) - min(sliding) > 0.2, sliding
    fit = identify.fit_class(points, P, mu=0.3, loads=(0.5, 1.0), name="fitted")
    for load in sliding:  # the force limit is what sliding identifies
        C, S = fit.ground.at(load)
        C_true, S_true = TRUE.at(load)
        assert pytest.approx(C_true * S_true, rel=0.01) == C * S, (load, C * S, C_true * S_true)
    assert fit.rms["steady_llt"] < 0.005 and fit.rms["steady_yaw_rate"] < 0.005, fit.rms
    # a load-independent class cannot fit this ground as well
    flat = identify.fit_class(points, P, mu=0.3, name="flat")
    assert flat.rms["steady_llt"] > 2 * fit.rms["steady_llt"], (flat.rms, fit.rms)


@pytest.mark.heavy
def test_the_nsm_parameters_are_recovered_from_their_own_runs():
    """A roll frame above a roll centre whose stiffness falls beyond a wheel's lift
    (h_rc, h, k_r, b_r, phi_lift, k_lift known) comes back from its own steady states,
    one step's transient and a slow ramp through the lift."""
    truth = replace(P, h_rc=0.45, h=0.5, k_r=15000.0, b_r=400.0, phi_lift=0.02, k_lift=0.3)
    points = []
    for v in (3.0, 4.0, 5.0):
        for delta in np.radians((3.0, 6.0, 9.0)):
            llt, roll = identify.nsm_steady(v, float(delta), truth)
            r = v * math.tan(float(delta)) / (P.a + P.b)
            points.append(identify.SteadyPoint(v, float(delta), r, roll, llt))
    dt = 0.01
    t = np.arange(0.0, 4.0, dt)

    def record(label, v, delta):
        blank = identify.PlantRecord(label, dt, v, delta, 0 * t, 0 * t, 0 * t)
        llt, roll = identify.nsm_simulate(blank, truth)
        return identify.PlantRecord(label, dt, v, delta, v * np.tan(delta) / (P.a + P.b), roll, llt)

    step = record("step", np.full_like(t, 4.0), np.radians(6.0) * np.minimum(1.0, t / 0.3))
    ramp = record("ramp", np.full_like(t, 6.0), np.radians(2.0) * t)
    assert max(abs(step.roll)) < truth.phi_lift < max(abs(ramp.roll)) / 2 and max(abs(ramp.llt)) < 1.0
    fit = identify.identify_nsm(points, [step, ramp], replace(P, h=0.5, k_r=5000.0, b_r=100.0))
    for name in ("h_rc", "h", "k_r", "b_r", "phi_lift", "k_lift"):
        assert getattr(fit.params, name) == pytest.approx(getattr(truth, name), rel=1e-2), name
    assert fit.rms["dynamic_llt"] < 1e-4, fit.rms


def test_the_roll_torque_is_continuous_and_odd_through_the_lift():
    p = replace(P, phi_lift=0.03, k_lift=0.2)
    for phi in (0.01, 0.03, 0.05, 0.3):
        assert wsm.roll_torque(-phi, p) == -wsm.roll_torque(phi, p)
    eps = 1e-9
    assert wsm.roll_torque(0.03 + eps, p) == pytest.approx(wsm.roll_torque(0.03 - eps, p), abs=1e-4)
    assert wsm.roll_torque(0.05, p) - wsm.roll_torque(0.04, p) == pytest.approx(0.2 * p.k_r * 0.01, rel=1e-9)
    assert wsm.roll_torque(0.02, p) == pytest.approx(p.k_r * 0.02, rel=1e-12)


def test_beyond_the_lift_the_steady_roll_solves_eq_8_at_rest():
    """solve_roll through the stiffness's kink: the root of T(φ) cos φ = m h (s + h r² sin φ)
    that SciPy's brentq finds, and the smallest one."""
    from scipy.optimize import brentq

    p = replace(P, h=0.5, k_r=15000.0, phi_lift=0.02, k_lift=0.3)
    r = 0.6
    for s in (1.0, 4.0, 8.0):

        def f(phi: float, s: float = s) -> float:
            return wsm.roll_torque(phi, p) * math.cos(phi) - p.m * p.h * (s + p.h * r**2 * math.sin(phi))

        phi = wsm.solve_roll(s, r, p)
        grid = np.linspace(1e-6, phi, 200)[:-1]
        assert all(f(x) < 0 for x in grid)
        assert phi == pytest.approx(brentq(f, 1e-9, phi + 0.05), abs=1e-10), s
    assert wsm.solve_roll(4.0, r, p) > p.phi_lift > wsm.solve_roll(1.0, r, p) * 0.5


def test_the_roll_centre_carries_load_without_roll():
    """Eq. 10 with the roll centre at h_rc: at rest in roll with k_r very stiff, the LLT
    is the lateral force's moment m s h_rc over the track's half, m g c / 2 (statics)."""
    p = replace(P, h_rc=0.5, k_r=1e9)
    s = 3.0
    phi = wsm.solve_roll(s, 0.0, p)
    Fn1, Fn2 = wsm.normal_forces(phi, 0.0, 0.0, 0.0, s, p)
    assert abs(phi) < 1e-5
    assert (Fn2 - Fn1) / (Fn1 + Fn2) == pytest.approx(2 * 0.5 * 3.0 / (p.c * wsm.G), rel=1e-4)
