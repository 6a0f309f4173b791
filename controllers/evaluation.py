"""Measures of an indicator run, on recorded arrays (pure functions).

``indicator_metrics`` gives the numbers of the paper's Fig. 15 experiment: when the
plant's LLT first reaches the threshold (t1), how well the instantaneous WSM LLT tracks
it before, when the alarm fires and how far ahead, and when the ground class changed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def first_time(time: np.ndarray, mask: np.ndarray) -> float:
    """The first time at which ``mask`` holds; NaN if never."""
    mask = np.asarray(mask, dtype=bool)
    return float(time[np.argmax(mask)]) if mask.any() else math.nan


@dataclass(frozen=True)
class IndicatorMetrics:
    """Times [s] are NaN where the event never happens."""

    t1: float  #: the plant's |LLT| first reaches the threshold
    rms_until_t1: float  #: RMS of (WSM LLT − plant LLT) from the start to t1 (the whole run if no t1)
    t_alarm: float  #: the indicator's alarm first fires
    lead: float  #: t1 − t_alarm
    t_sliding: float  #: the plant's yaw rate first falls 10 % below the kinematic one (turning)
    t_class: float  #: the expected class is first selected (NaN if no class given)
    max_plant_llt: float


def indicator_metrics(
    time,
    plant_llt,
    wsm_llt,
    alarm,
    threshold: float = 0.8,
    *,
    speed=None,
    steering=None,
    yaw_rate=None,
    wheelbase: float = 1.25,
    selected=None,
    expected_class=None,
) -> IndicatorMetrics:
    """Fig. 15 measures from aligned arrays (one row per recorded time)."""
    time = np.asarray(time, dtype=float)
    plant_llt, wsm_llt = np.asarray(plant_llt, float), np.asarray(wsm_llt, float)
    t1 = first_time(time, np.abs(plant_llt) >= threshold)
    upto = time <= t1 if not math.isnan(t1) else np.ones_like(time, dtype=bool)
    rms = float(np.sqrt(np.mean((wsm_llt[upto] - plant_llt[upto]) ** 2)))
    t_alarm = first_time(time, np.asarray(alarm, dtype=bool))
    t_sliding = math.nan
    if speed is not None and steering is not None and yaw_rate is not None:
        steering = np.asarray(steering, float)
        kinematic = np.asarray(speed, float) * np.tan(steering) / wheelbase
        turning = np.abs(steering) > 0.02
        t_sliding = first_time(
            time, turning & (np.abs(np.asarray(yaw_rate, float)) < 0.9 * np.abs(kinematic))
        )
    t_class = math.nan
    if selected is not None and expected_class is not None:
        t_class = first_time(time, np.asarray(selected) == expected_class)
    return IndicatorMetrics(
        t1, rms, t_alarm, t1 - t_alarm, t_sliding, t_class, float(np.max(np.abs(plant_llt)))
    )
