"""The strut geometry's roll centre and travel direction (plant_exudyn.kinematics).

Checked against an independent computation: the McPherson loop itself, moved by a small
rotation of the lower arm and closed by a scalar root solve, gives the contact point's
velocity; its pole with the ball joint's is the instant centre.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from plant_exudyn.kinematics import swing_kinematics
from plant_exudyn.params import VERTICAL_STRUTS, StrutGeometry, default_params

HALF_TRACK = 0.475


def _rot(a: float) -> np.ndarray:
    return np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])


def _moved(strut: StrutGeometry, eps: float) -> tuple[np.ndarray, np.ndarray]:
    """Ball joint and contact point after turning the lower arm by ``eps`` [rad]: the
    knuckle (ball joint, strut axis, contact point) turns by the angle that keeps the
    chassis's top mount on the strut axis."""
    inner, ball, top = (np.array(x) for x in (strut.arm_inner, strut.arm_outer, strut.strut_top))
    bottom, contact = np.array(strut.strut_bottom), np.array([HALF_TRACK, 0.0])
    axis = top - bottom
    ball_new = inner + _rot(eps) @ (ball - inner)

    def off_axis(theta: float) -> float:
        r = _rot(theta)
        s, u = ball_new + r @ (bottom - ball), r @ axis
        d = top - s
        return d[0] * u[1] - d[1] * u[0]

    theta = brentq(off_axis, -0.2, 0.2, xtol=1e-15)
    return ball_new, ball_new + _rot(theta) @ (contact - ball)


def _loop_kinematics(strut: StrutGeometry) -> tuple[float, float]:
    """(travel angle from the vertical [rad], roll centre height [m]) from the loop."""
    eps = 1e-6
    ball0, c0 = _moved(strut, 0.0)
    ball1, c1 = _moved(strut, eps)
    vb, vc = (ball1 - ball0) / eps, (c1 - c0) / eps
    if vc[1] < 0.0:
        vb, vc = -vb, -vc
    # instant centre: where the normals to both velocities meet
    a = np.array([[vb[0], vb[1]], [vc[0], vc[1]]])
    ic = np.linalg.solve(a, [vb @ ball0, vc @ c0])
    rc = ic[1] * (0.0 - HALF_TRACK) / (ic[0] - HALF_TRACK)
    return math.atan2(vc[0], vc[1]), rc


def test_the_papers_strut_has_its_roll_centre_at_0_17_m() -> None:
    k = swing_kinematics(StrutGeometry(), HALF_TRACK)
    angle, rc = _loop_kinematics(StrutGeometry())
    assert k.roll_centre_height == pytest.approx(rc, abs=1e-6)
    assert k.travel_angle == pytest.approx(angle, abs=1e-6)
    assert 0.16 < k.roll_centre_height < 0.18  # docs/plant.md: 0.17 m
    assert math.degrees(k.travel_angle) == pytest.approx(19.7, abs=0.1)  # outward in bump
    assert k.swing_arm_length == pytest.approx(1.27, abs=0.01)


def test_the_plant_uses_that_strut_at_all_four_corners_of_the_ism() -> None:
    s = default_params().suspension
    assert s.front_struts == s.rear_struts == StrutGeometry()


@pytest.mark.parametrize(
    "strut",
    [
        StrutGeometry(arm_inner=(0.15, 0.30)),  # arm sloping down outward more: a higher centre
        StrutGeometry(strut_top=(0.25, 0.72)),  # more strut inclination
        StrutGeometry(arm_inner=(0.12, 0.18)),  # arm rising outward: a centre below ground
    ],
)
def test_other_struts_agree_with_their_loop(strut: StrutGeometry) -> None:
    k = swing_kinematics(strut, HALF_TRACK)
    angle, rc = _loop_kinematics(strut)
    assert k.roll_centre_height == pytest.approx(rc, abs=1e-6)
    assert k.travel_angle == pytest.approx(angle, abs=1e-6)


def test_a_level_arm_and_vertical_strut_travel_vertically_with_the_centre_on_the_ground() -> None:
    k = swing_kinematics(VERTICAL_STRUTS, HALF_TRACK)
    assert k.instant_centre is None and k.swing_arm_length == math.inf
    assert k.roll_centre_height == 0.0 and k.travel_angle == 0.0


def test_a_degenerate_geometry_is_a_clear_error() -> None:
    with pytest.raises(ValueError, match="lower arm"):
        swing_kinematics(StrutGeometry(arm_inner=(0.40, 0.20)), HALF_TRACK)
