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


def test_the_nsm_parameters_are_recovered_from_their_own_steady_states():
    truth = replace(P, h=0.9, k_r=15000.0)
    points = []
    for v in (3.0, 4.0, 5.0):
        for delta in np.radians((3.0, 6.0, 9.0)):
            llt, roll = identify.nsm_steady(v, float(delta), truth)
            r = v * math.tan(float(delta)) / (P.a + P.b)
            points.append(identify.SteadyPoint(v, float(delta), r, roll, llt))
    dt = 0.01
    t = np.arange(0.0, 4.0, dt)
    v, delta = np.full_like(t, 4.0), np.radians(6.0) * np.minimum(1.0, t / 0.5)
    llt, roll = identify.nsm_simulate(identify.PlantRecord("step", dt, v, delta, 0 * t, 0 * t, 0 * t), truth)
    record = identify.PlantRecord("step", dt, v, delta, v * np.tan(delta) / (P.a + P.b), roll, llt)
    fit = identify.identify_nsm(points, [record], replace(P, h=0.5, k_r=5000.0, b_r=100.0), roll_weight=1.0)
    assert fit.params.h == pytest.approx(0.9, rel=1e-3)
    assert fit.params.k_r == pytest.approx(15000.0, rel=1e-3)
    assert fit.params.b_r == pytest.approx(P.b_r, rel=0.02)
