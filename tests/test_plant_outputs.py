"""Unit tests of the plant's pure output functions and parameter records (no Exudyn run)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from plant_exudyn.outputs import (
    OUTPUT_UNITS,
    PlantOutputs,
    ackermann_angles,
    bump_height,
    heading_frame,
    lateral_load_transfer,
    side_lifted,
    slip_angle,
    slip_ratio,
    tait_bryan_zyx,
    wheels_lifted,
)
from plant_exudyn.params import Bump, Morphology, default_params


def test_llt_sign_and_clamping() -> None:
    # FL, FR, RL, RR: right wheels loaded more -> positive (left turn)
    assert lateral_load_transfer((100.0, 300.0, 100.0, 300.0)) == pytest.approx(0.5)
    assert lateral_load_transfer((500.0, 500.0, 600.0, 600.0)) == 0.0
    # negative (damping pull at lift-off) is clamped to 0: LLT exactly 1
    assert lateral_load_transfer((-5.0, 800.0, -3.0, 900.0)) == 1.0
    assert lateral_load_transfer((0.0, 0.0, 0.0, 0.0)) == 0.0


def test_lift_flags_and_side() -> None:
    lifted = wheels_lifted((-2.0, 500.0, 0.5, 600.0), threshold=1.0)
    assert lifted == (True, False, True, False)
    assert side_lifted(lifted)
    assert not side_lifted((True, False, False, True))


def test_slip_ratio_convention() -> None:
    # driven wheel spinning up from rest: g = +1; locked sliding wheel: g = -1
    assert slip_ratio(0.0, 10.0, 0.33) == 1.0
    assert slip_ratio(5.0, 0.0, 0.33) == -1.0
    assert slip_ratio(3.3, 10.0, 0.33) == pytest.approx(0.0, abs=1e-12)
    assert slip_ratio(0.0, 0.0, 0.33) == 0.0
    # rolling backward while spinning forward: eq. 3 then exceeds 1 (up to 2)
    assert slip_ratio(-4.0, 30.0, 0.33) == pytest.approx((9.9 + 4.0) / 9.9)


def test_slip_angle_sign() -> None:
    # wheel centre moving to its left while going forward: alpha > 0 (force to the right)
    assert slip_angle(5.0, 0.5) == pytest.approx(math.atan(0.1))
    assert slip_angle(5.0, -0.5) < 0.0
    assert slip_angle(0.01, 0.5) == 0.0


def test_ackermann_geometry() -> None:
    length, track = 1.25, 0.95
    left, right = ackermann_angles(math.radians(10.0), length, track)
    assert left > math.radians(10.0) > right > 0.0  # left turn: left wheel is inner
    # both axes meet on the rear-axle line
    assert length / math.tan(left) + track / 2 == pytest.approx(length / math.tan(right) - track / 2)
    r_left, r_right = ackermann_angles(-math.radians(10.0), length, track)
    assert (r_left, r_right) == pytest.approx((-right, -left))
    assert ackermann_angles(0.0, length, track) == (0.0, 0.0)


def test_tait_bryan_roundtrip() -> None:
    roll, pitch, yaw = 0.1, -0.2, 2.5

    def rx(a: float) -> np.ndarray:
        return np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])

    def ry(a: float) -> np.ndarray:
        return np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])

    def rz(a: float) -> np.ndarray:
        return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])

    rot = rz(yaw) @ ry(pitch) @ rx(roll)
    assert tait_bryan_zyx(rot) == pytest.approx((roll, pitch, yaw))
    # positive roll is toward the right: the body z axis tips to -y
    assert (rx(0.1) @ np.array([0.0, 0.0, 1.0]))[1] < 0.0
    fwd, left = heading_frame(rot)
    assert fwd @ left == pytest.approx(0.0)
    assert np.cross(fwd, left)[2] == pytest.approx(1.0)


def test_params_are_frozen_and_replaceable() -> None:
    p = default_params(Morphology.SISM)
    assert p.geometry.wheel_radius_front == 0.254 and p.geometry.wheel_radius_rear == 0.230
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.tire.mu = 0.3  # type: ignore[misc]
    q = dataclasses.replace(p, tire=dataclasses.replace(p.tire, mu=0.3))
    assert q.tire.mu == 0.3 and p.tire.mu == 1.0
    ism = default_params()
    assert (ism.masses.vehicle_mass, ism.geometry.wheelbase, ism.geometry.track) == (250.0, 1.25, 0.95)
    assert ism.geometry.cg_height == 0.70 and ism.geometry.wheel_radius_front == 0.33


def test_flat_outputs_have_units() -> None:
    o = PlantOutputs(
        time=1.0,
        normal_forces=(1.0, 2.0, 3.0, 4.0),
        llt=0.2,
        yaw_rate=0.1,
        roll=0.01,
        pitch=0.0,
        yaw=0.5,
        speed=3.0,
        forward_speed=3.0,
        lateral_acceleration=0.3,
        lateral_acceleration_cg=0.31,
        position=(1.0, 2.0, 0.3),
        slip_angles=(0.0, 0.0, -0.01, -0.01),
        slip_ratios=(0.0, 0.0, 0.02, 0.02),
        wheel_lifted=(False, False, False, True),
        rollover=False,
        drive_torque=12.0,
    )
    flat = o.flat()
    assert set(flat) == set(OUTPUT_UNITS)
    assert flat["Fn_RL"] == 3.0 and flat["lifted_RR"] is True and flat["g_RL"] == 0.02


def test_bump_height_profile() -> None:
    bump = Bump(x_start=1.0, length=2.0, height=0.1, y_min=0.0, y_max=1.0)
    assert bump_height((bump,), 2.0, 0.5) == pytest.approx((0.1, 0.0), abs=1e-12)
    h, slope = bump_height((bump,), 1.5, 0.5)
    assert h == pytest.approx(0.05) and slope == pytest.approx(0.05 * math.pi)
    assert bump_height((bump,), 2.0, -0.5) == (0.0, 0.0)
    assert bump_height((bump, bump), 2.0, 0.5)[0] == pytest.approx(0.2)
