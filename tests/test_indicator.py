"""The indicator (controllers/indicator.py) on synthetic data from a known WSM."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from controllers import indicator as ind
from controllers import wsm

from .test_wsm import P

HIGH = ind.GroundClass("high grip", C=20000.0, S=0.15)
SLIPPERY = ind.GroundClass("slippery", C=9000.0, S=0.06)
PARAMS = ind.IndicatorParams(vehicle=P, classes=(HIGH, SLIPPERY))
DT = 0.01


def measured_yaw_rate(cls: ind.GroundClass, v: float, delta: np.ndarray) -> np.ndarray:
    """The yaw rate of a WSM on ground ``cls``: the 'gyro' of a synthetic vehicle."""
    p = replace(P, C=cls.C, S=cls.S)
    x, out = np.zeros(4), []
    for k, d in enumerate(delta):
        x = wsm.rk4_step(k * DT, x, np.array([v, 0.0, d]), DT, p)
        out.append(x[1])
    return np.array(out)


def run(v, delta, yaw, params=PARAMS):
    state, outs = ind.initial_state(params), []
    for d, r in zip(delta, yaw, strict=True):
        state, out = ind.step(state, v, d, r, DT, params)
        outs.append(out)
    return outs


def test_the_slippery_class_is_found_within_a_second_of_the_turn():
    t = np.arange(0, 6, DT)
    delta = np.where(t < 2.0, 0.0, np.minimum((t - 2.0) * 0.15, 0.25))  # turn starts at 2 s
    outs = run(6.0, delta, measured_yaw_rate(SLIPPERY, 6.0, delta))
    selected = np.array([o.selected for o in outs])
    assert np.all(selected[t < 2.0] == 0)  # straight: nothing to tell, stays on high grip
    switch = t[np.argmax(selected == 1)]
    assert 2.0 < switch <= 3.0
    assert np.all(selected[t >= switch] == 1), "no chatter once chosen"
    assert outs[-1].C == SLIPPERY.C


def test_high_grip_stays_selected_on_high_grip():
    t = np.arange(0, 6, DT)
    delta = np.minimum(t * 0.1, 0.25)
    outs = run(6.0, delta, measured_yaw_rate(HIGH, 6.0, delta))
    assert {o.selected for o in outs} == {0}


def test_noise_on_a_straight_run_does_not_make_the_class_chatter():
    rng = np.random.default_rng(1)
    n = 800
    outs = run(5.0, np.zeros(n), rng.normal(0.0, 0.02, n))
    assert {o.selected for o in outs} == {0} and not any(o.alarm for o in outs)


def test_prediction_is_the_steady_state_at_the_extrapolated_ramp():
    rate, v = 0.02, 6.0  # steering ramp [rad/s]
    t = np.arange(0, 5, DT)
    delta = rate * t
    outs = run(v, delta, measured_yaw_rate(HIGH, v, delta))
    last = outs[-1]
    assert last.delta_dot == pytest.approx(rate, rel=1e-6)  # exact on a ramp once the transient is gone
    expected = wsm.steady_state(v, delta[-1] + PARAMS.horizon * last.delta_dot, PARAMS.class_params(0)).LLT
    assert last.llt_predicted == pytest.approx(expected, rel=1e-9)
    assert last.llt_predicted > last.llt > 0  # the ramp goes on: the future is worse


def test_alarm_is_raised_by_the_prediction_before_the_llt_reaches_the_threshold():
    v = 7.0
    t = np.arange(0, 12, DT)
    delta = 0.03 * t
    outs = run(v, delta, measured_yaw_rate(HIGH, v, delta))
    alarm = np.array([o.alarm for o in outs])
    llt = np.array([o.llt for o in outs])
    assert alarm.any()
    t_alarm = t[np.argmax(alarm)]
    reached = llt >= PARAMS.threshold
    t_reach = t[np.argmax(reached)] if reached.any() else np.inf
    assert t_alarm < t_reach - 1.0


def test_invalid_indicator_parameters_are_all_named():
    bad = replace(PARAMS, classes=(), threshold=1.5, substeps=0)
    msgs = bad.problems()
    assert any("ground-class table is empty" in m for m in msgs)
    assert any(m.startswith("threshold") for m in msgs) and any(m.startswith("substeps") for m in msgs)
    assert PARAMS.problems() == []


NETWORK = ind.GroundClass(
    "load-sensitive", C=20000.0, S=0.15, network=((0.5, 16000.0, 0.14), (0.9, 12000.0, 0.12))
)


@pytest.mark.parametrize(
    ("llt", "expected"),
    [
        (0.0, (20000.0, 0.15)),
        (0.25, (18000.0, 0.145)),  # halfway between LLT 0 and 0.5
        (-0.25, (18000.0, 0.145)),  # |LLT|: a right turn reads the same network
        (0.5, (16000.0, 0.14)),
        (0.8, (13000.0, 0.125)),  # three quarters of the way from 0.5 to 0.9
        (0.95, (12000.0, 0.12)),  # held beyond the last point
    ],
)
def test_the_ground_classes_network_interpolates_linearly_in_the_load(llt, expected):
    C, S = NETWORK.at(llt)
    assert pytest.approx(expected[0], rel=1e-12) == C and pytest.approx(expected[1], rel=1e-12) == S
    assert HIGH.at(llt) == (HIGH.C, HIGH.S)  # no network: independent of the load


def test_the_network_is_read_at_the_nsm_llt_of_the_inputs():
    v, delta = 6.0, 0.12
    load = wsm.nsm_steady_llt(v, delta, P)
    assert 0.5 < load < 0.9, load  # this case lies between the second and the last point
    C, S = NETWORK.at(load)
    expected = wsm.steady_state(v, delta, replace(P, C=C, S=S))
    assert ind.class_steady_state(P, NETWORK, v, delta) == expected
    # and the network changes the answer against a class at its LLT-0 values
    assert ind.class_steady_state(P, NETWORK, v, delta) != wsm.steady_state(
        v, delta, replace(P, C=20000.0, S=0.15)
    )


def test_the_nsm_llt_is_the_kinematic_turn_at_rest_in_roll():
    """Small-angle check: LLT ≈ 2 h sinφ / c with k_r φ ≈ m h a_y (notes, steady state)."""
    v, delta = 3.0, 0.02
    r = v * np.tan(delta) / (P.a + P.b)
    phi = P.m * P.h * v * r / P.k_r
    assert wsm.nsm_steady_llt(v, delta, P) == pytest.approx(2 * P.h * np.sin(phi) / P.c, rel=0.02)
    assert wsm.nsm_steady_llt(0.5 * P.u_min, delta, P) == 0.0


@pytest.mark.parametrize(
    ("network", "needle"),
    [
        (((0.5, 1.0, 0.1), (0.4, 1.0, 0.1)), "the LLTs must ascend in (0, 1]"),
        (((1.2, 1.0, 0.1),), "the LLTs must ascend in (0, 1]"),
        (((0.5, -1.0, 0.1),), "network point 0: C and S must be > 0"),
        (tuple((0.1 * (j + 1), 1.0, 0.1) for j in range(4)), "at most 3 beyond LLT 0"),
    ],
)
def test_an_invalid_network_is_named(network, needle):
    params = replace(PARAMS, classes=(HIGH, replace(SLIPPERY, network=network)))
    assert any(needle in problem and "'slippery'" in problem for problem in params.problems()), (
        params.problems()
    )


def _staircase_ages(rate_deg: float, hold: float, seconds: float = 10.0) -> list[float]:
    """The steering rate's age on a ramp of ``rate_deg`` [deg/s] read by a 0.1 deg sensor,
    through the indicator's derivative filter (0.3 s) at 20 ms."""
    import math

    dt, lsb, age, prev, yf, out = 0.02, math.radians(0.1), ind.RateAge(), 0.0, 0.0, []
    for k in range(1, int(seconds / dt)):
        x = lsb * math.floor(math.radians(rate_deg) * k * dt / lsb + 1e-9)
        yf, rate = ind._filter(yf, x, dt, 0.3)
        age = ind._rate_age(True, age, prev, rate, dt, 0.0035, hold)
        prev = rate
        out.append(age.age)
    return out


def test_a_slow_ramp_read_by_a_quantised_sensor_keeps_its_rates_age():
    """The staircase of a 0.3 deg/s ramp read at 0.1 deg: its filtered rate falls below
    rate_floor (0.2 deg/s) for 0.06 s before each step. With rate_hold (0.5 s: one LSB at
    the floor's rate) the age counts on through those spells, so the ramp is extrapolated;
    with rate_hold 0 (the rule before) it ends at each, and never reaches 0.3 s."""
    assert max(_staircase_ages(0.3, 0.0)) < 0.3
    held = _staircase_ages(0.3, ind.RATE_HOLD)
    assert held[-1] > 9.0 and min(held[100:]) > 1.5
    assert max(_staircase_ages(1.0, 0.0)) > 9.0  # a fast ramp's steps overlap: no spell
    # a ramp slower than one LSB per rate_hold (0.1 deg/s: 1 s a step) is no rate
    assert max(_staircase_ages(0.1, ind.RATE_HOLD)) < 1.0


def test_the_rates_age_ends_when_it_turns_or_stays_quiet_past_the_hold():
    floor, hold, dt = 0.0035, 0.5, 0.02
    a = ind._rate_age(True, ind.RateAge(), 0.0, 0.01, dt, floor, hold)
    a = ind._rate_age(True, a, 0.01, 0.01, dt, floor, hold)
    assert a.age == pytest.approx(dt) and a.sign == 1.0
    quiet = ind._rate_age(True, a, 0.01, 0.001, dt, floor, hold)  # below the floor: held
    assert quiet.age == pytest.approx(2 * dt) and quiet.quiet == pytest.approx(dt)
    assert ind._rate_age(True, quiet, 0.001, -0.01, dt, floor, hold).age == 0.0  # turned
    turned = ind._rate_age(True, quiet, 0.001, -0.001, dt, floor, hold)  # turned within the spell
    assert turned.age == 0.0 and ind._rate_age(True, turned, -0.001, -0.01, dt, floor, hold).age == dt
    assert ind._rate_age(True, quiet, 0.001, 0.01, dt, floor, hold).age == pytest.approx(3 * dt)
    long = replace(quiet, quiet=hold)
    assert ind._rate_age(True, long, 0.001, 0.001, dt, floor, hold).age == 0.0  # past the hold
    assert ind._rate_age(True, quiet, 0.001, 0.001, dt, floor, 0.0).age == 0.0  # hold 0: the rule before
    assert ind._rate_age(False, a, 0.01, 0.01, dt, floor, hold) == ind.RateAge()
