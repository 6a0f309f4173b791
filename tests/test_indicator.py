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
